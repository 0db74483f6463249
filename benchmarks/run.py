"""Throughput of every task: env control steps/s, raw physics, the DPPO and PA-RL loops, pre-training; one JSON + a table.

    python benchmarks/run.py --out runs/bench.json                 # GPU: 1k / 4k / 16k envs, every task (+ bench.png)
    python benchmarks/run.py --tasks lift --envs 4096 --denoisers unet
    python benchmarks/run.py --envs 64 --denoisers mlp --out runs/bench_cpu.json   # CPU-sized
    python benchmarks/run.py --tasks square --skip dppo pretrain --max-contact-points 32   # capped contacts
    python benchmarks/run.py --tasks square --skip raw dppo pretrain --timestep 0.005     # coarser physics preset
    python benchmarks/run.py --tasks square --skip dppo pretrain --impl warp              # MuJoCo Warp's physics
    python benchmarks/run.py --tasks square --skip pretrain --impl warp --warp-graph-mode WARP_STAGED
    python benchmarks/run.py --tasks lift --envs 1024 4096 --skip env pretrain --parl   # PA-RL's iteration beside DPPO's
    python benchmarks/run.py --tasks kitchen --envs 1024 4096 --denoisers mlp   # Franka Kitchen (not in the default set)

Each task's policy, DPPO and PA-RL settings are those of its experiment file (experiments/<task>_dppo.py); only
the env count changes, and the minibatch grows with it (to a tenth of an iteration's pairs) so that an
iteration does at most 100 updates at any env count (both reported); at CPU sizes it shrinks to an
iteration. The DPPO row also times the rollout alone (physics and the denoising passes), so that the rest
of the iteration (GAE, log-probs and the updates) is its difference. Compile time is measured apart from
run time (first call vs warm calls). Robot tasks also report the raw MJX physics of the same scene
(``Panda.raw_physics_step``: ``mjx.step`` x substeps, the arm held up by its bias forces; the kitchen's
``Kitchen.raw_physics_step``: ``mjx.step`` x substeps at the current controls): the ceiling their env step
can approach. On MuJoCo Warp (``--impl warp``) each row also says how many CUDA graphs Warp
captured per warm call (``warp_graphs_per_call``): 0 where every call replays a graph captured before.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import sys
import tempfile
import time
from typing import Callable, Literal, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import tyro

import sajax  # noqa: F401  (first: the CPU XLA flag)
from envs import rotations
from sajax import data, dppo, experiment, parl, platform, pretrain, report
from sajax.checkpoint import Checkpointer
from sajax.io import write_json
from sajax.policy import PolicySpec
from sajax.rollout import collect


def maze_action(env, state, key):
    """A random absolute target anywhere in the maze."""
    return jax.random.uniform(key, (env.action_size,), minval=0.0, maxval=env.cfg.width)


def robot_action(env, state, key):
    """A random target within 5 cm of the eef, gripper pointing down, random gripper command."""
    pos_key, grip_key = jax.random.split(key)
    eef = env.robot.eef_pos(state.physics)
    down = rotations.quat_to_axis_angle(jnp.asarray(env.robot.home_quat))
    grip = jnp.where(jax.random.bernoulli(grip_key), 1.0, -1.0)[None]
    return jnp.concatenate([eef + jax.random.uniform(pos_key, (3,), minval=-0.05, maxval=0.05), down, grip])


def kitchen_action(env, state, key):
    """Random joint targets within 0.1 rad (arm) and 1 cm (fingers) of where the robot's joints are."""
    qpos = state.physics.data.qpos[: env.action_size]
    reach = jnp.concatenate([jnp.full(7, 0.1), jnp.full(env.action_size - 7, 0.01)])
    return qpos + jax.random.uniform(key, qpos.shape, minval=-reach, maxval=reach)


# env steps per jitted call (a lax.scan), and how to draw actions that keep the env busy
BENCH = {"maze": {"steps": 100, "action": maze_action}, "kitchen": {"steps": 10, "action": kitchen_action},
         **{task: {"steps": 10, "action": robot_action} for task in ("lift", "can", "square")}}


def physics_owner(env):
    """What steps a task's physics: the Panda tasks' robot, the kitchen itself (the maze: itself, with none)."""
    return getattr(env, "robot", env)


def raw_physics(env) -> Callable | None:
    """The physics under a robot task's env step (the Panda tasks' robot's, the kitchen's own); None for the maze."""
    return getattr(physics_owner(env), "raw_physics_step", None)


def warp_graphs() -> tuple[int, bool] | None:
    """(CUDA graphs MuJoCo Warp's JAX calls hold, whether a call's cache of them is full), None before any Warp call.

    Under MJX's default graph mode Warp captures a graph for each set of buffer addresses a call meets and replays
    it when they recur (at most 32 per call, least recently used dropped); where XLA hands a call new addresses
    every time, it captures every time (NVIDIA/warp issue 1039), which a count that grows over warm calls shows.
    """
    registry = getattr(sys.modules.get("warp._src.jax.ffi"), "_FFI_CALLABLE_REGISTRY", None)
    if not registry:
        return None
    calls = list(registry.values())
    return (sum(call.graph_cache_size for call in calls),
            any(call.graph_cache_max is not None and call.graph_cache_size >= call.graph_cache_max for call in calls))


def on_warp(env) -> bool:
    backend = getattr(physics_owner(env), "backend", None)
    return backend is not None and backend.impl == "warp"


def timed(fn, *args, repeats: int, warp: bool = False):
    """(compile + first call seconds, mean warm seconds per call, last output, Warp's graph captures in them).

    The last is {} unless ``warp`` (``fn`` steps MuJoCo Warp), else the graphs captured per warm call (a lower
    bound where a cache is full: ``warp_graph_cache_full``)."""
    start = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - start
    graphs_before = warp_graphs() if warp else None
    start = time.perf_counter()
    for _ in range(repeats):
        out = fn(*args) if not isinstance(out, tuple) else fn(out[0])
    jax.block_until_ready(out)
    warm = (time.perf_counter() - start) / repeats
    if graphs_before is None:
        return first, warm, out, {}
    graphs_after, cache_full = warp_graphs()
    return first, warm, out, {"warp_graphs_per_call": (graphs_after - graphs_before[0]) / repeats,
                              "warp_graph_cache_full": cache_full}


def env_steps_per_second(env, num_envs: int, steps: int, action_fn, repeats: int = 3, raw: bool = True) -> dict:
    """Control steps/s of the env, and (``raw``) of the raw physics under it where it has a robot."""
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), num_envs))

    def scan(step):
        @jax.jit
        def run(state):
            def one(state, key):
                keys = jax.random.split(key, num_envs)
                return jax.vmap(step)(state, keys), None

            state, _ = jax.lax.scan(one, state, jax.random.split(state.key[0], steps))
            return (state,)

        first, warm, _, graphs = timed(run, state, repeats=repeats, warp=on_warp(env))
        return first - warm, num_envs * steps / warm, graphs

    compile_s, rate, graphs = scan(lambda s, k: env.step(s, action_fn(env, s, k)))
    row = {"envs": num_envs, "compile_s": compile_s, "steps_per_s": rate, **graphs}
    raw_step = raw_physics(env)
    if raw and raw_step is not None:
        raw_compile, raw_rate, raw_graphs = scan(lambda s, k: s.replace(physics=raw_step(s.physics)))
        row.update(raw_compile_s=raw_compile, raw_steps_per_s=raw_rate, env_over_raw=rate / raw_rate,
                   **{f"raw_{key}": value for key, value in raw_graphs.items()})
    return row


def dppo_loop(task: experiment.Experiment, spec, env, norms, num_envs: int, repeats: int = 2) -> dict:
    cfg = dataclasses.replace(task.dppo, num_envs=num_envs)
    pairs = num_envs * cfg.steps_per_iter * spec.finetuned_steps
    # at most 100 updates per iteration at any size, and no minibatch larger than an iteration (CPU sizes)
    cfg = dataclasses.replace(cfg, minibatch_size=min(max(cfg.minibatch_size, pairs // 10), pairs))
    init, iterate = dppo.make_finetune(cfg, spec, env, norms)
    state = jax.jit(init)(jax.random.key(0), spec.init(jax.random.key(1)))
    first, warm, _, graphs = timed(jax.jit(iterate), state, repeats=repeats, warp=on_warp(env))

    def rollout(state):  # the iteration's first part alone (physics + denoising), to split its time
        env_state, traj = collect(spec, env, norms, state.frozen, state.params["actor"], state.env_state, state.key,
                                  cfg.steps_per_iter)
        return state.replace(env_state=env_state, key=jax.random.fold_in(state.key, 1)), traj

    _, rollout_s, _, _ = timed(jax.jit(rollout), state, repeats=repeats)
    env_steps = num_envs * cfg.steps_per_iter * spec.exec_horizon
    return {"envs": num_envs, "compile_s": first - warm, "iteration_s": warm, "env_steps_per_s": env_steps / warm,
            "rollout_s": rollout_s, "update_s": warm - rollout_s,
            "updates_per_iteration": cfg.epochs * cfg.minibatches(spec.finetuned_steps),
            "minibatch_size": cfg.minibatch_size, **graphs}


def parl_loop(task: experiment.Experiment, spec, env, norms, num_envs: int, repeats: int = 2) -> dict:
    """A PA-RL iteration (``parl.make_parl``) at the experiment's PA-RL settings: its critic and distillation
    steps grow with the transitions collected (UTD), so at large env counts the updates dominate."""
    cfg = dataclasses.replace(task.parl, num_envs=num_envs)
    transitions = num_envs * cfg.steps_per_iter
    cfg = dataclasses.replace(cfg, capacity=max(cfg.capacity, transitions))  # an iteration must fit the buffer
    init, iterate = parl.make_parl(cfg, spec, env, norms)
    state = jax.jit(init)(jax.random.key(0), spec.init(jax.random.key(1)))
    first, warm, _, graphs = timed(jax.jit(iterate), state, repeats=repeats, warp=on_warp(env))
    return {"envs": num_envs, "compile_s": first - warm, "iteration_s": warm,
            "env_steps_per_s": transitions * spec.exec_horizon / warm,
            "critic_steps_per_iteration": cfg.critic_utd * transitions,
            "policy_steps_per_iteration": cfg.policy_utd * transitions, **graphs}


def synthetic_dataset(env, num_demos: int = 20, length: int = 50) -> data.ChunkDataset:
    """Random demos of the env's sizes: pre-training speed does not depend on what the numbers are."""
    rng = np.random.default_rng(0)
    demos = [{"obs": rng.uniform(-1, 1, (length, env.observation_size)).astype(np.float32),
              "actions": rng.uniform(-1, 1, (length, env.action_size)).astype(np.float32)} for _ in range(num_demos)]
    return data.ChunkDataset.from_demos(demos)


def pretrain_rate(spec: PolicySpec, dataset, seeds: int, repeats: int = 2) -> dict:
    cfg = pretrain.PretrainConfig(steps=10_000, steps_per_call=100)
    init, run = pretrain.make_pretrain(cfg, spec, dataset, 3.0)
    keys = jax.random.split(jax.random.key(0), seeds)
    ones = jnp.ones(seeds)
    state = jax.jit(jax.vmap(init))(keys, ones, 3.0 * ones, jnp.ones((seeds, dataset.size)))
    first, warm, (state, _), _ = timed(jax.jit(jax.vmap(run)), state, repeats=repeats)
    with tempfile.TemporaryDirectory() as directory:  # what one of pre-training's checkpoints costs
        checkpointer = Checkpointer(directory)
        checkpointer.save(0, state, {})  # the first save also sets orbax up
        start = time.perf_counter()
        for step in range(1, 4):  # one save's time varies by 2x on a CPU's disk
            checkpointer.save(step, state, {})
        save_s = (time.perf_counter() - start) / 3
        checkpointer.close()
    state_mb = sum(x.nbytes for x in jax.tree.leaves(state) if not jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)) / 1e6
    return {"seeds": seeds, "compile_s": first - warm, "grad_steps_per_s_per_seed": cfg.steps_per_call / warm,
            "save_s": save_s, "state_mb": state_mb}


def parts(name: str, task: experiment.Experiment, skip, denoisers, envs, max_contact_points: int | None = None,
          timestep: float | None = None, impl: str = "jax", warp_graph_mode: str | None = None,
          with_parl: bool = False) -> list[tuple[str, Callable[[int], dict], Sequence[int]]]:
    """(row key, measure(size) -> row, sizes) for every part of one task's benchmark, in the order they run."""
    if name != "maze":  # the physics options change robot scenes (the maze has none; the kitchen takes impl only)
        task = experiment.with_physics(task, timestep, max_contact_points, impl, max(envs), warp_graph_mode)
    env = task.make_env()
    dataset = synthetic_dataset(env)
    norms = dataset.normalisers
    todo = []
    if "env" not in skip:
        todo.append(("env", functools.partial(env_steps_per_second, env, steps=BENCH[name]["steps"],
                                              action_fn=BENCH[name]["action"], raw="raw" not in skip), envs))
    for denoiser in denoisers:
        spec = dataclasses.replace(task.policy, denoiser=denoiser)
        if "dppo" not in skip:
            todo.append((f"dppo_{denoiser}", functools.partial(dppo_loop, task, spec, env, norms), envs))
        if with_parl:
            todo.append((f"parl_{denoiser}", functools.partial(parl_loop, task, spec, env, norms), envs))
        if "pretrain" not in skip:
            todo.append((f"pretrain_{denoiser}", functools.partial(pretrain_rate, spec, dataset), (1, 4)))
    return todo


HEADERS = {"env": "env control steps/s (compile s), robot scenes also | raw physics control steps/s, env / raw",
           "dppo": "DPPO loop, {denoiser} denoiser: env steps/s (iteration s = rollout s + update s, compile s, "
                   "updates / iteration)",
           "parl": "PA-RL loop, {denoiser} denoiser: env steps/s (iteration s, compile s, critic + distillation "
                   "steps / iteration)",
           "pretrain": "pre-training, {denoiser} denoiser: grad steps/s per seed (compile s, one checkpoint's save s "
                       "and MB)"}


def captures(r: dict, **prefixes: str) -> str:
    """Warp's graph captures per warm call of each program (label=field prefix), where the row ran on Warp."""
    counts = [f"{label} {r[prefix + 'warp_graphs_per_call']:.1f}" + " (a cache full)" * r[prefix + "warp_graph_cache_full"]
              for label, prefix in prefixes.items() if prefix + "warp_graphs_per_call" in r]
    return f"  [Warp graphs captured per call: {', '.join(counts)}]" if counts else ""


def format_row(key: str, r: dict) -> str:
    """One measured row of part ``key`` (env, dppo_<denoiser>, pretrain_<denoiser>) as a line of the table."""
    if key == "env":
        raw = f"  | {r['raw_steps_per_s']:>12,.0f}  {r['env_over_raw']:.0%}" if "raw_steps_per_s" in r else ""
        return f"  {r['envs']:>6} envs  {r['steps_per_s']:>12,.0f}  ({r['compile_s']:.1f}){raw}" + captures(r, env="", raw="raw_")
    if key.startswith("dppo_"):
        return (f"  {r['envs']:>6} envs  {r['env_steps_per_s']:>12,.0f}  ({r['iteration_s']:.3f} = {r['rollout_s']:.3f}"
                f" + {r['update_s']:.3f}, {r['compile_s']:.1f}, {r['updates_per_iteration']})") + captures(r, iteration="")
    if key.startswith("parl_"):
        return (f"  {r['envs']:>6} envs  {r['env_steps_per_s']:>12,.0f}  ({r['iteration_s']:.3f}, {r['compile_s']:.1f}, "
                f"{r['critic_steps_per_iteration']:,} + {r['policy_steps_per_iteration']:,})") + captures(r, iteration="")
    return (f"  x{r['seeds']} seeds  {r['grad_steps_per_s_per_seed']:>12,.0f}  ({r['compile_s']:.1f}, "
            f"{r['save_s']:.2f} s {r['state_mb']:.0f} MB)")


@dataclasses.dataclass(frozen=True)
class Args:
    tasks: tuple[Literal["maze", "lift", "can", "square", "kitchen"], ...] = ("maze", "lift", "can", "square")
    """the tasks to measure (the kitchen on request: its 40 substeps a control step make it the slowest)"""
    envs: tuple[int, ...] = (1024, 4096, 16384)
    """env counts"""
    denoisers: tuple[Literal["mlp", "unet"], ...] = ("mlp", "unet")
    """the denoisers of the DPPO, PA-RL and pre-training rows"""
    skip: tuple[Literal["env", "raw", "dppo", "pretrain"], ...] = ()
    """parts not to run (raw: the raw physics beside the env step)"""
    parl: bool = False
    """also time a PA-RL iteration per denoiser: its updates grow with the transitions (Square's UTD 8 at 4096
    envs: 295K critic steps an iteration), so it is asked for, not run by default"""
    max_contact_points: int | None = None
    """robot scenes: cap MJX's contacts per condim group (envs.panda.PandaConfig)"""
    timestep: float | None = None
    """robot scenes: physics timestep in s, control still at 20 Hz (PandaConfig.at_timestep)"""
    impl: Literal["jax", "warp"] = "jax"
    """robot scenes: the MJX implementation that steps the physics (warp: MuJoCo Warp, needs warp-lang; env
    step and raw physics both through it)"""
    warp_graph_mode: str | None = None
    """with --impl warp: how Warp's calls are CUDA-graphed (warp.JaxCallableGraphMode; default: MJX's, WARP on
    a GPU)"""
    out: str = "runs/bench.json"
    """the JSON; the plot goes beside it (.png)"""


def main(argv: list[str] | None = None) -> dict:
    platform.enable_compilation_cache()
    args = tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])
    device = jax.devices()[0]
    results = {"device": getattr(device, "device_kind", str(device)), "platform": device.platform,
               "jax": jax.__version__, "max_contact_points": args.max_contact_points, "timestep": args.timestep,
               "impl": args.impl, "warp_graph_mode": args.warp_graph_mode, "tasks": {}}
    print(f"device: {results['device']} ({results['platform']}), jax {results['jax']}", flush=True)
    for name in args.tasks:
        task = experiment.load(name)
        row = results["tasks"][name] = {}
        for key, measure, sizes in parts(name, task, args.skip, args.denoisers, args.envs, args.max_contact_points,
                                            args.timestep, args.impl, args.warp_graph_mode, args.parl):
            row[key] = []
            print(f"\n{name}, {HEADERS[key.split('_')[0]].format(denoiser=key.partition('_')[2])}", flush=True)
            for size in sizes:
                row[key].append(measure(size))
                # what is measured so far survives a later crash or time cap, in the JSON and on screen
                write_json(args.out, results)
                print(format_row(key, row[key][-1]), flush=True)
        plot(os.path.splitext(args.out)[0] + ".png", results)
    return results


def plot(path: str, results: dict) -> None:
    """Control steps/s against env count, one panel per task: env, raw physics and each DPPO and PA-RL loop."""
    tasks = results["tasks"]
    fig, axes = report.subplots(1, len(tasks), figsize=(4.5 * len(tasks), 3.8), squeeze=False)
    for ax, (name, row) in zip(axes[0], tasks.items()):
        lines = {"env step": ("env", "steps_per_s"), "raw MJX physics": ("env", "raw_steps_per_s"),
                 **{f"{algo} loop ({key.split('_')[1]})": (key, "env_steps_per_s")
                    for prefix, algo in (("dppo_", "DPPO"), ("parl_", "PA-RL")) for key in row if key.startswith(prefix)}}
        for label, (part, field) in lines.items():
            points = [(r["envs"], r[field]) for r in row.get(part, []) if field in r]
            if points:
                ax.plot(*zip(*points), marker="o", label=label)
        ax.set(xscale="log", yscale="log", xlabel="parallel envs", title=name)
        ax.grid(alpha=0.3, which="both")
        if ax.lines:  # a run of pre-training rows alone has nothing to plot
            ax.legend(fontsize=8)
    axes[0][0].set_ylabel("control steps / s")
    fig.suptitle(f"sajax throughput\n{results['device']}, jax {results['jax']}, MJX impl {results.get('impl', 'jax')}",
                 fontsize=10)  # 2 lines: one panel is narrow
    report.save_figure(fig, path)


if __name__ == "__main__":
    main()

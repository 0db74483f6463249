"""One experiment end to end: demos -> tempo-enriched pre-training -> DPPO -> evaluation -> results.

Shapes:
    S   lanes = methods x seeds, all vmapped in one process (each lane has its own tempo range and key)
    N   envs per lane;  E evaluation episodes per lane

Each task's experiment file supplies a ``Task`` (env, demonstrator, default sizes); this module is the
shared driver. Every phase is one jitted program over the S lanes; the host loop only logs, evaluates and
writes results between them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
import threading
import time
import warnings
from typing import Any, Callable, Literal, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from envs.core import Env
from sajax import data, dppo, evaluate, platform, pretrain, report, sharding
from sajax.baselines import speedtuning
from sajax.baselines.demospeedup import DemoSpeedupConfig, frame_tempos
from sajax.baselines.speedtuning import SpeedTuningConfig
from sajax.checkpoint import Checkpointer
from sajax.errors import InputError
from sajax.io import write_json
from sajax.policy import PolicySpec

Method = Literal["speedaug", "noaccel", "accel", "demospeedup", "speedtuning"]


@dataclasses.dataclass(frozen=True)
class Task:
    name: str
    make_env: Callable[[], Env]
    make_demos: Callable[[Env, int, int], list]  # (env, num_demos, seed) -> [{"obs": (T, Do), "actions": (T, A)}]
    obs_keys: tuple[str, ...]
    obs_splits: tuple[int, ...]
    policy: PolicySpec
    pretrain: pretrain.PretrainConfig
    dppo: dppo.DPPOConfig
    goals: tuple[tuple[float, float], ...] = ()  # (success, speed-up) goals for the steps-to-goal table
    demospeedup: DemoSpeedupConfig = DemoSpeedupConfig()
    speedtuning: SpeedTuningConfig = SpeedTuningConfig()
    speedtuning_horizon: int = 32  # SpeedTuning's prediction horizon (paper: 6 for the maze, 32 otherwise)
    demo_path_length: Callable[[dict], float] | None = None  # the reference of path efficiency, per demo
    num_demos: int = 200  # demos generated when the demo file is missing (robomimic's 200 per task)
    iterations: int = 60  # DPPO iterations when --iterations is unset


EVAL_EVERY = 10  # iterations between evaluations where --eval-every is not given


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line arguments shared by every experiment file (defaults come from the task)."""

    method: tuple[Method, ...] = ("speedaug", "noaccel")
    """methods to run (vmapped side by side; speedtuning after the others): speedaug, noaccel, accel, demospeedup,
    speedtuning"""
    vmax: float = 3.0
    """SpeedAug's maximum tempo: v ~ U(1, vmax)"""
    v: float = 2.0
    """Accel's constant tempo"""
    seeds: int = 3
    """seeds per method, vmapped in one process"""
    num_envs: int | None = None
    """parallel envs per seed during fine-tuning (task default if unset)"""
    iterations: int | None = None
    """DPPO iterations (task default if unset: enough env steps for the paper's No-Accel to reach the task's goal)"""
    eval_every: int | None = None
    """iterations between evaluations (10 if unset; a resumed run keeps its own)"""
    eval_episodes: int = 400
    """rollouts per evaluation"""
    pretrain_steps: int | None = None
    """gradient steps of pre-training (task default if unset)"""
    denoiser: Literal["unet", "mlp"] | None = None
    """noise predictor: the paper's ConditionalUnet1D or an MLP (task default if unset)"""
    demos: int | None = None
    """demonstrations to generate when the demo file is missing (task default if unset)"""
    demo_file: str | None = None
    """your robomimic-layout HDF5 file; by default runs/demos/<task>_<fingerprint of the env config>.hdf5,
    generated when missing"""
    timestep: float | None = None
    """robot tasks: the physics timestep in s (default robosuite's 0.002; it must divide the 0.05 s control
    step, which stays); a coarser one is faster; its demos are made under it (their own demo file)"""
    max_contact_points: int | None = None
    """robot tasks: cap MJX-JAX's contacts per condim group (exact while no more touch at once; Square: 32; Warp
    keeps every contact, so not with --impl warp)"""
    impl: Literal["auto", "jax", "warp"] = "auto"
    """robot tasks: the MJX implementation that steps the physics; warp: MuJoCo Warp (NVIDIA GPUs, one device;
    pip install -e ".[warp]"), the same physics as jax to float precision; auto: warp where it imports on an
    NVIDIA GPU (and no --max-contact-points asks for MJX-JAX's cap), jax otherwise"""
    out: str = "runs/experiment"
    """output directory: results.json, log.csv, curves.png, summary.md, config.json"""
    progress: bool = True
    """progress bars"""
    devices: int | None = None
    """devices to spread lanes and envs over (all visible devices by default)"""
    seed_shards: int = 1
    """how many of those devices split the lanes (the rest split the envs of each lane)"""
    smoke: bool = False
    """a CPU-sized run that checks the pipeline end to end: tiny MLP, 100 pre-training steps, 4 envs, 40-step
    episodes, 4 demos, 2 iterations, 4 rollouts per evaluation (overrides those flags)"""
    resume: str | None = None
    """continue the run in this directory from its latest checkpoint, with its saved settings
    (only --iterations, --eval-every and --no-progress may change)"""
    demos_only: bool = False
    """make the demo file this run would read (if missing) and stop: e.g. on a CPU, to carry it to a GPU host"""

    def validate(self) -> None:
        """Raises InputError on values no run can use (called by ``run``, so the CLI reports one line)."""
        checks = [(self.vmax >= 1.0, f"--vmax must be >= 1 (1 = no acceleration), got {self.vmax}"),
                  (self.v >= 1.0, f"--v must be >= 1, got {self.v}"),
                  (self.seeds >= 1, f"--seeds must be >= 1, got {self.seeds}"),
                  (all(n is None or n >= 1 for n in (self.iterations, self.eval_every)),
                   "--iterations and --eval-every must be >= 1"),
                  (self.eval_episodes >= 1, "--eval-episodes must be >= 1"),
                  (self.timestep is None or self.timestep > 0, f"--timestep must be > 0, got {self.timestep}"),
                  (len(set(self.method)) == len(self.method) and self.method, "--method: give each method once")]
        for ok, message in checks:
            if not ok:
                raise InputError(message)


def has_robot(env: Env) -> bool:
    """Whether ``env`` is a robot task, whose physics options (timestep, contact cap, impl) can change."""
    return hasattr(env, "with_panda")


def with_physics(task: Task, timestep: float | None = None, max_contact_points: int | None = None,
                 impl: str = "jax", worlds: int | None = None, warp_graph_mode: str | None = None) -> Task:
    """``task`` with its robot's physics changed (``--timestep``, ``--max-contact-points``, ``--impl``, the last
    for up to ``worlds`` envs per vmapped call, and on Warp ``warp_graph_mode``: PandaConfig's fields of those
    names); unchanged if none is given. Its demos are made in the changed env too, so that they are what that
    physics does."""
    if timestep is None and max_contact_points is None and impl == "jax" and warp_graph_mode is None:
        return task

    def make_env() -> Env:
        env = task.make_env()
        if not has_robot(env):
            raise InputError(f"--timestep, --max-contact-points and --impl change a robot's physics; {task.name} "
                             "has none")
        robot = env.cfg.panda if timestep is None else env.cfg.panda.at_timestep(timestep)
        robot = dataclasses.replace(robot, impl=impl, worlds=worlds, warp_graph_mode=warp_graph_mode)
        if max_contact_points is not None:
            robot = dataclasses.replace(robot, max_contact_points=max_contact_points)
        return env.with_panda(robot)

    try:
        make_env()  # no robot, a timestep that does not divide the control step, a cap below 1: one line, first
    except (ValueError, ImportError) as err:
        raise InputError(str(err)) from None
    return dataclasses.replace(task, make_env=make_env)


def most_envs_per_call(task: Task, args: Args) -> int:
    """An upper bound on the envs one vmapped call steps (MuJoCo Warp allocates contact slots for all of them
    at once): every lane's training envs or evaluation rollouts, or the demonstrator's batch."""
    return max(lane_count(args) * max(args.num_envs or task.dppo.num_envs, args.eval_episodes), 2 * (args.demos or task.num_demos))


def smoke_sized(task: Task) -> Task:
    """A CPU-sized copy of ``task`` (``--smoke``): what runs is the same code, only smaller."""

    def make_env() -> Env:  # a new env from a changed config: the task's own env is never modified
        env = task.make_env()
        return type(env)(dataclasses.replace(env.cfg, time_limit=min(env.cfg.time_limit, 40)))

    return dataclasses.replace(
        task, make_env=make_env, num_demos=4,
        policy=dataclasses.replace(task.policy, denoiser="mlp", mlp_hidden=(32, 32)),
        pretrain=dataclasses.replace(task.pretrain, steps=100, steps_per_call=50, batch_size=32),
        dppo=dataclasses.replace(task.dppo, num_envs=4, steps_per_iter=2, minibatch_size=32, epochs=1))


CPU_SIZED_ENV_STEPS = 1_000_000  # robot env steps a CPU run may take before the run says it is sized for a GPU


def gpu_sized_notice(env: Env, args: Args, ft_cfg: dppo.DPPOConfig, policy: PolicySpec, lanes: int) -> str | None:
    """What a robot run sized for a GPU says at once when it starts on a CPU (None where it fits a CPU): on two
    CPU cores the robot scenes step a few hundred control steps per second, on a GPU hundreds of thousands."""
    if jax.default_backend() != "cpu" or args.smoke or not has_robot(env):
        return None
    env_steps = lanes * args.iterations * ft_cfg.num_envs * ft_cfg.steps_per_iter * policy.exec_horizon
    if env_steps < CPU_SIZED_ENV_STEPS:
        return None
    return (f"note: this run is sized for a GPU ({lanes} lanes x {ft_cfg.num_envs} envs x {args.iterations} "
            f"iterations, {env_steps / 1e6:.0f}M env steps): on this CPU it would take days, on one H100 / H200 "
            f"minutes to an hour (the 4-seed Square run: 18 min, docs/PERFORMANCE.md). --smoke runs the same "
            f"pipeline at a CPU size in minutes.")


def resolved_impl(task: Task, args: Args) -> str:
    """``--impl auto``: MuJoCo Warp for a robot task on an NVIDIA GPU where warp-lang imports (the fastest
    physics there) unless ``--max-contact-points`` asks for MJX-JAX's cap; MJX-JAX otherwise."""
    import importlib.util

    if not on_nvidia_gpu() or args.max_contact_points is not None or importlib.util.find_spec("warp") is None:
        return "jax"
    return "warp" if has_robot(task.make_env()) else "jax"


def on_nvidia_gpu() -> bool:
    return jax.default_backend() == "gpu" and "nvidia" in jax.devices()[0].device_kind.lower()


def sized(task: Task, args: Args) -> tuple[Task, Args]:
    """``task`` with ``args``' physics, and both at the CPU sizes of ``--smoke`` where it is set."""
    args.validate()
    if args.impl == "auto":  # config.json records what it resolved to, so that a resumed run keeps it
        args = dataclasses.replace(args, impl=resolved_impl(task, args))
    task = with_physics(task, args.timestep, args.max_contact_points, args.impl, most_envs_per_call(task, args))
    if args.smoke:
        # the sizes come from smoke_sized(task): unset the flags that would override them
        task, args = smoke_sized(task), dataclasses.replace(args, iterations=2, eval_every=1, eval_episodes=4,
                                                            demos=None, pretrain_steps=None, num_envs=None, denoiser=None)
    return task, args


# PandaConfig fields that change how the physics is stepped, not what it does (the contact cap: while exact)
_STEPPING_FIELDS = ("impl", "worlds", "warp_graph_mode", "max_contact_points")


def demo_fingerprint(env: Env) -> str:
    """8 hex digits of what makes an env's demos: its config (scene, physics, object ranges, time limit) less
    the fields that only change how the physics is stepped."""

    def settings(cfg: Any) -> Any:
        if not dataclasses.is_dataclass(cfg):
            return cfg
        return {f.name: settings(getattr(cfg, f.name)) for f in dataclasses.fields(cfg) if f.name not in _STEPPING_FIELDS}

    text = json.dumps({"env": type(env).__name__, "config": settings(getattr(env, "cfg", None))}, sort_keys=True,
                      default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:8]


def default_demo_file(task: Task, args: Args, env: Env) -> str:
    """runs/demos/<task>_<demo_fingerprint>.hdf5, so that demos made by another scene, physics (``--timestep``)
    or demonstrator setting are never picked up; a --smoke run's few demos go to ..._smoke.hdf5, where no full
    run picks them up."""
    suffix = "_smoke" if args.smoke else ""
    return os.path.join("runs", "demos", f"{task.name}_{demo_fingerprint(env)}{suffix}.hdf5")


def demo_file(task: Task, args: Args, env: Env) -> str:
    """The demo file a run reads: ``--demo-file``, else ``default_demo_file``."""
    return args.demo_file or default_demo_file(task, args, env)


def load_or_make_demos(task: Task, args: Args, env: Env | None = None) -> list:
    """``task`` must have ``args``' physics already (``with_physics``): missing demos are made in its env
    (``env``, where the caller has built it already)."""
    env = env or task.make_env()
    path = demo_file(task, args, env)
    if not os.path.exists(path) and args.demo_file is None:
        demos = task.make_demos(env, args.demos or task.num_demos, 0)
        data.save_demos(path, demos, task.obs_keys, task.obs_splits,
                        {"env_name": task.name, "fingerprint": demo_fingerprint(env)})
    demos = data.load_demos(path, task.obs_keys)
    obs_dim, action_dim = demos[0]["obs"].shape[1], demos[0]["actions"].shape[1]
    if (obs_dim, action_dim) != (env.observation_size, env.action_size):
        raise data.DemoFileError(f"{path}: demos have obs dim {obs_dim} / action dim {action_dim}, but the "
                                 f"{task.name} env has {env.observation_size} / {env.action_size}")
    return demos


def make_demo_file(task: Task, args: Args) -> dict:
    """``--demos-only``: the demo file ``args``' run would read, made if missing; its path and number of demos."""
    task, args = sized(task, args)
    env = task.make_env()
    return {"demo_file": demo_file(task, args, env), "demos": len(load_or_make_demos(task, args, env))}


LOG_FIELDS = ("method", "seed", "iteration", "env_steps", "failed_episodes", "diverged_chunks", "success_rate",
              "execution_time", "path_length", "train/success_rate", "train/episode_length", "losses/pg", "losses/v",
              "diag/approx_kl", "diag/clipfrac", "diag/explained_variance", "train/updates_per_env_step",
              "losses/q", "train/epsilon", "train/mean_tempo", "finetune_s")


def run(task: Task, args: Args, resume: bool = False) -> dict:
    """Runs every (method, seed) lane of ``args`` and writes the outputs under ``args.out``.

    Checkpoints go to ``args.out/checkpoints``: pre-training every 30 s and after its last call, fine-tuning
    at every evaluation point. ``resume`` continues from the latest of them (the CLI's ``--resume DIR``).
    """
    started = time.perf_counter()
    task, args = sized(task, args)
    if args.iterations is None or args.eval_every is None:  # config.json saves the numbers a resume keeps
        args = dataclasses.replace(args, iterations=task.iterations if args.iterations is None else args.iterations,
                                   eval_every=EVAL_EVERY if args.eval_every is None else args.eval_every)
    checkpoints = os.path.join(args.out, "checkpoints")
    if os.path.isdir(checkpoints) and os.listdir(checkpoints) and not resume:
        raise InputError(f"{args.out} holds checkpoints of an earlier run: continue it with --resume {args.out} "
                              "or choose another --out")
    os.makedirs(args.out, exist_ok=True)
    pre_cfg = dataclasses.replace(task.pretrain, steps=args.pretrain_steps or task.pretrain.steps)
    ft_cfg = dataclasses.replace(task.dppo, num_envs=args.num_envs or task.dppo.num_envs)
    ft_cfg.minibatches(task.policy.finetuned_steps)  # validates sizes before any work
    policy = dataclasses.replace(task.policy, denoiser=args.denoiser or task.policy.denoiser)
    env = task.make_env()
    if notice := gpu_sized_notice(env, args, ft_cfg, policy, lane_count(args)):
        print(notice, file=sys.stderr, flush=True)
    write_json(os.path.join(args.out, "config.json"), {"task": task.name, "args": dataclasses.asdict(args),
                                                       "policy": dataclasses.asdict(policy),
                                                       "pretrain": dataclasses.asdict(pre_cfg),
                                                       "dppo": dataclasses.asdict(ft_cfg),
                                                       "demospeedup": dataclasses.asdict(task.demospeedup),
                                                       "speedtuning": dataclasses.asdict(task.speedtuning),
                                                       "speedtuning_horizon": task.speedtuning_horizon,
                                                       "device": str(jax.devices()[0])})
    demos_started = time.perf_counter()
    demos = load_or_make_demos(task, args, env)
    timings = {"demos_s": time.perf_counter() - demos_started}
    dataset = data.ChunkDataset.from_demos(demos)
    norms = dataset.normalisers

    mesh = sharding.make_mesh(args.devices, args.seed_shards)
    ctx = _Context(task, args, policy, env, norms, dataset, demos, pre_cfg, checkpoints, mesh)
    phases = []
    if dppo_phase_lanes := dppo_lanes(args):
        phases.append(_dppo_phase(ctx, dppo_phase_lanes, ft_cfg))
    if "speedtuning" in args.method:
        phases.append(_speedtuning_phase(ctx, [("speedtuning", s) for s in range(args.seeds)]))
    lanes, curves = [], []
    for phase in phases:
        phase_curves, phase_timings = _fine_tune(ctx, phase)
        lanes += phase.lanes
        curves += phase_curves
        timings.update({f"{phase.name}/{k}": v for k, v in phase_timings.items()})

    timings["total_s"] = time.perf_counter() - started  # this call's: a resumed run's starts at its resume
    runs = {m: [] for m in args.method}
    reference = _reference_time(lanes, curves)
    for (method, seed), curve in zip(lanes, curves):
        goals = [evaluate.steps_to_goal(curve, s, x, reference) for s, x in task.goals]
        runs[method].append(report.seed_record(seed, curve, goals=goals))
    results = {"task": task.name, "methods": list(args.method), "seeds": args.seeds, "eval_episodes": args.eval_episodes,
               "reference_time": reference, "goals": [list(g) for g in task.goals], "runs": runs,
               "demospeedup": timings.get("dppo/demospeedup", {}),
               "reference_path_length": (float(np.mean([task.demo_path_length(d) for d in demos]))
                                         if task.demo_path_length else None),
               "timings": {k: v for k, v in timings.items() if k.endswith("_s")}, "device": str(jax.devices()[0])}
    write_json(os.path.join(args.out, "results.json"), results)
    report.plot_curves(os.path.join(args.out, "curves.png"), {m: [r["curve"] for r in runs[m]] for m in runs},
                       task.name)
    report.write_summary(os.path.join(args.out, "summary.md"), results, task.goals)
    return results


@dataclasses.dataclass(frozen=True)
class _Context:
    task: Task
    args: Args
    policy: PolicySpec
    env: Env
    norms: data.Normalisers
    dataset: data.ChunkDataset
    demos: list
    pre_cfg: pretrain.PretrainConfig
    checkpoints: str
    mesh: Any


@dataclasses.dataclass(frozen=True)
class _Phase:
    """One fine-tuning algorithm over its lanes: how to start it, step it and evaluate it (all vmapped)."""

    name: str
    lanes: list[tuple[str, int]]
    keys: jax.Array  # (S,) one per lane
    start: Callable[[], tuple[Any, dict]]  # pre-trains, returns (state, timings)
    like: Callable[[], Any]  # a state of the right structure to restore into
    iterate: Callable  # vmapped, unjitted: state -> (state, metrics)
    evaluate: Callable  # vmapped, jitted: (state, keys) -> results
    shardings: Callable[[Any], Any]


def lane_count(args: Args) -> int:
    """Every lane of the run: the DPPO phase's and SpeedTuning's."""
    return len(dppo_lanes(args)) + ("speedtuning" in args.method) * args.seeds


def dppo_lanes(args: Args) -> list[tuple[str, int]]:
    """The (method, seed) lanes of the DPPO phase, in the order they are vmapped (SpeedTuning runs apart)."""
    return [(m, s) for m in args.method if m != "speedtuning" for s in range(args.seeds)]


def _lane_keys(lanes, salt: int) -> jax.Array:
    keys = jax.vmap(jax.random.key)(jnp.asarray([s for _, s in lanes]))
    return jax.vmap(lambda k: jax.random.fold_in(k, salt))(keys)


def dppo_lane_keys(lanes: list[tuple[str, int]]) -> jax.Array:
    """The DPPO phase's (S,) lane keys: pre-training, fine-tuning and DemoSpeedup's tempos all fold from them."""
    return _lane_keys(lanes, 0)


def pretrain_dppo_lanes(args: Args, lanes: list[tuple[str, int]], policy: PolicySpec, cfg: pretrain.PretrainConfig,
                        dataset: data.ChunkDataset, checkpointer: Checkpointer, row_tempo: np.ndarray | None = None,
                        mesh: Any = None) -> tuple[pretrain.PretrainState, dict]:
    """Pre-trains the DPPO phase's lanes side by side (each method's tempo range, each seed's key), or continues
    the pre-training in ``checkpointer``; returns ``pretrain.pretrain``'s (state, log)."""
    tempos = np.asarray([pretrain.tempo_range(m, args.vmax, args.v) for m, _ in lanes], np.float32)
    return pretrain.pretrain(cfg, policy, dataset, dppo_lane_keys(lanes), jnp.asarray(tempos[:, 0]),
                             jnp.asarray(tempos[:, 1]), row_tempo=None if row_tempo is None else jnp.asarray(row_tempo),
                             progress=args.progress, checkpointer=checkpointer, mesh=mesh)


def _dppo_phase(ctx: _Context, lanes: list[tuple[str, int]], ft_cfg: dppo.DPPOConfig) -> _Phase:
    sharding.check_divisible(ctx.mesh, len(lanes), ft_cfg.num_envs)
    keys = dppo_lane_keys(lanes)
    init, iterate = dppo.make_finetune(ft_cfg, ctx.policy, ctx.env, ctx.norms)
    init = jax.jit(jax.vmap(init))
    ft_keys = jax.vmap(lambda k: jax.random.fold_in(k, 1))(keys)

    def start():
        timings = {}
        row_tempo, timings["demospeedup"] = _demospeedup_tempos(ctx, lanes, keys)
        begin = time.perf_counter()
        pre, timings["pretrain_log"] = pretrain_dppo_lanes(
            ctx.args, lanes, ctx.policy, ctx.pre_cfg, ctx.dataset,
            Checkpointer(os.path.join(ctx.checkpoints, "pretrain")), row_tempo=row_tempo, mesh=ctx.mesh)
        timings["pretrain_s"] = time.perf_counter() - begin
        return init(ft_keys, pre.ema_params), timings

    evaluate_lanes = jax.jit(jax.vmap(lambda state, key: evaluate.evaluate(
        ctx.policy, ctx.env, ctx.norms, state.frozen, state.params["actor"], key, ctx.args.eval_episodes)))
    return _Phase("dppo", lanes, keys, start, lambda: init(ft_keys, jax.jit(jax.vmap(ctx.policy.init))(keys)),
                  jax.vmap(iterate), evaluate_lanes, lambda state: sharding.finetune_shardings(state, ctx.mesh))


def _speedtuning_phase(ctx: _Context, lanes: list[tuple[str, int]]) -> _Phase:
    """A No-Accel policy with SpeedTuning's longer prediction horizon, frozen, and a tempo DQN per lane."""
    policy = dataclasses.replace(ctx.policy, horizon=ctx.task.speedtuning_horizon)
    cfg = ctx.task.speedtuning
    sharding.check_divisible(ctx.mesh, len(lanes), cfg.num_envs)
    keys = _lane_keys(lanes, 4)
    init, iterate, greedy_tempo = speedtuning.make_speedtuning(cfg, policy, ctx.env, ctx.norms)
    init = jax.jit(jax.vmap(init))
    dqn_keys = jax.vmap(lambda k: jax.random.fold_in(k, 1))(keys)

    def start():
        begin = time.perf_counter()
        ones = jnp.ones(len(lanes))
        pre, log = pretrain.pretrain(ctx.pre_cfg, policy, ctx.dataset, keys, ones, ones, progress=ctx.args.progress,
                                     checkpointer=Checkpointer(os.path.join(ctx.checkpoints, "speedtuning_pretrain")),
                                     mesh=ctx.mesh)
        return init(dqn_keys, pre.ema_params), {"pretrain_log": log, "pretrain_s": time.perf_counter() - begin}

    evaluate_lanes = jax.jit(jax.vmap(lambda state, key: evaluate.evaluate(
        policy, ctx.env, ctx.norms, state.policy_params, state.policy_params, key, ctx.args.eval_episodes,
        tempo_fn=greedy_tempo(state.params))))
    return _Phase("speedtuning", lanes, keys, start, lambda: init(dqn_keys, jax.jit(jax.vmap(policy.init))(keys)),
                  jax.vmap(iterate), evaluate_lanes, lambda state: sharding.finetune_shardings(state, ctx.mesh))


def compiles_ahead() -> bool:
    """Whether fine-tuning's programs compile while pre-training runs: not on a CPU, where the compiling would
    take the cores that pre-training runs on (CPU-sized Lift runs took as long or 9 % longer with it)."""
    return jax.default_backend() != "cpu"


def compile_ahead(programs: Sequence[tuple[Any, tuple]]) -> list[threading.Thread]:
    """Compiles each (jitted function, arguments or their ``jax.ShapeDtypeStruct``) in a background thread of
    its own and returns the threads. JAX keeps what ``lower(...).compile()`` made, so a later call with arguments
    of those shapes and shardings runs it without compiling again. On a GPU a robot task's evaluation and DPPO
    iteration take about a minute each to compile, about as long as its pre-training, which runs meanwhile."""

    def compile_one(function, arguments):
        try:
            function.lower(*arguments).compile()
        except Exception as error:  # noqa: BLE001 - the first real call compiles it again and raises what is wrong
            warnings.warn(f"compiling ahead failed, the first call compiles instead: {error!r}", RuntimeWarning,
                          stacklevel=2)

    threads = [threading.Thread(target=compile_one, args=program, name="sajax-compile-ahead", daemon=True)
               for program in programs]
    for thread in threads:
        thread.start()
    return threads


def _fine_tune(ctx: _Context, phase: _Phase) -> tuple[list[list[dict]], dict]:
    """The host loop of one phase: start or resume, iterate, evaluate and checkpoint; returns (curves, timings)."""
    from tqdm.auto import tqdm

    args = ctx.args
    checkpointer = Checkpointer(os.path.join(ctx.checkpoints, phase.name))
    curves: list[list[dict]] = [[] for _ in phase.lanes]
    rows: list[dict] = []
    fresh = checkpointer.latest_step() is None
    # the programs are built from the state's shape, so that they can compile while pre-training makes the state
    like = jax.eval_shape(phase.like)
    shardings = phase.shardings(like)
    iterate = jax.jit(phase.iterate, in_shardings=(shardings,), out_shardings=(shardings, sharding.lane_sharding(ctx.mesh)),
                      donate_argnums=0)

    def evaluation_keys(iteration: int) -> jax.Array:
        return jax.vmap(lambda k: jax.random.fold_in(k, 1000 + iteration))(phase.keys)

    if fresh:
        compiling = []
        if compiles_ahead():
            placed = jax.tree.map(lambda x, s: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=s, weak_type=x.weak_type),
                                  like, shardings)
            compiling = compile_ahead([(phase.evaluate, (placed, evaluation_keys(0))), (iterate, (placed,))])
        state, timings = phase.start()
        waiting = time.perf_counter()
        for thread in compiling:
            thread.join()
        if compiling:  # > 0 where the compiles, not pre-training, were the wait: what starting them sooner would save
            timings["compile_wait_s"] = time.perf_counter() - waiting
        first = 1
    else:  # resume: the state holds the frozen pre-trained params; the normalisers come saved
        done, saved, meta = checkpointer.restore({"state": phase.like(), "normalisers": ctx.norms})
        state, curves, rows, timings, first = saved["state"], meta["curves"], meta["rows"], meta["timings"], done + 1
        if not all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(saved["normalisers"]),
                                                         jax.tree.leaves(ctx.norms))):
            raise data.DemoFileError("the demo file changed since this run started (its normalisers differ); "
                                     "restore the original file to resume")
    log_path = os.path.join(args.out, f"log_{phase.name}.csv" if phase.name != "dppo" else "log.csv")

    bar = tqdm(range(first, args.iterations + 1), desc=f"{phase.name} x{len(phase.lanes)}", disable=not args.progress,
               initial=first - 1, total=args.iterations)
    methods = sorted({m for m, _ in phase.lanes})

    clock = time.perf_counter()

    def record(iteration: int, metrics: dict | None):
        nonlocal clock
        # one jitted call with no progress of its own (on CPU a Square evaluation takes minutes): say so
        bar.set_postfix_str(f"evaluating {args.eval_episodes} rollouts x {len(phase.lanes)}", refresh=True)
        result = jax.device_get(phase.evaluate(state, evaluation_keys(iteration)))
        steps, failed, diverged = jax.device_get((state.env_steps, state.failed_episodes, state.diverged_chunks))
        # the wall clock goes into the checkpoint too, so that a run killed and resumed still adds up
        now = time.perf_counter()
        timings["finetune_s"] = timings.get("finetune_s", 0.0) + now - clock
        clock = now
        for i, (method, seed) in enumerate(phase.lanes):
            point = {"iteration": iteration, "env_steps": int(steps[i]), "failed_episodes": int(failed[i]),
                     "diverged_chunks": int(diverged[i]), "success_rate": float(result["success_rate"][i]),
                     "execution_time": float(result["execution_time"][i])}
            if "path_length" in result:
                point["path_length"] = float(result["path_length"][i])
            curves[i].append(point)
            rows.append({"method": method, "seed": seed, **point, "finetune_s": round(timings["finetune_s"], 1),
                         **{k: float(v[i]) for k, v in (metrics or {}).items()}})
        report.write_csv(log_path, rows, LOG_FIELDS)
        checkpointer.save(iteration, {"state": state, "normalisers": ctx.norms},
                          {"curves": curves, "rows": rows, "timings": timings})
        bar.set_postfix({m: f"{np.mean([result['success_rate'][i] for i, lane in enumerate(phase.lanes) if lane[0] == m]):.2f}"
                         for m in methods})

    state = jax.device_put(state, shardings)
    if fresh:  # the pre-trained policies' point (a run resumed from its iteration-0 checkpoint has it)
        record(0, None)
    for iteration in bar:
        state, metrics = iterate(state)
        # wait for it, so that the bar counts finished iterations rather than dispatched ones
        jax.block_until_ready(metrics)
        if iteration % args.eval_every == 0 or iteration == args.iterations:
            record(iteration, jax.device_get(metrics))
    checkpointer.close()
    return curves, timings


def _demospeedup_tempos(ctx: _Context, lanes: list[tuple[str, int]], keys: jax.Array) -> tuple[np.ndarray, dict]:
    """Per-frame tempos (S, N) of every lane: ones, except DemoSpeedup lanes, whose come from a proxy policy.

    The proxy of each DemoSpeedup seed is a No-Accel policy pre-trained first (vmapped over those seeds).
    """
    task, policy, dataset = ctx.task, ctx.policy, ctx.dataset
    row_tempo = np.ones((len(lanes), dataset.size), np.float32)
    seeds = sorted({s for m, s in lanes if m == "demospeedup"})
    if not seeds:
        return row_tempo, {}
    proxy_keys = _lane_keys([("proxy", s) for s in seeds], 2)
    ones = jnp.ones(len(seeds))
    proxy, _ = pretrain.pretrain(ctx.pre_cfg, policy, dataset, proxy_keys, ones, ones, progress=ctx.args.progress,
                                 checkpointer=Checkpointer(os.path.join(ctx.checkpoints, "proxy")))
    lengths = [len(d["actions"]) for d in ctx.demos]
    stats = {}
    for i, (method, seed) in enumerate(lanes):
        if method == "demospeedup":
            index = seeds.index(seed)
            params = jax.tree.map(lambda x, index=index: x[index], proxy.ema_params)
            row_tempo[i], entropy = frame_tempos(policy, params, dataset, lengths, jax.random.fold_in(keys[i], 3),
                                                 task.demospeedup)
            stats[str(seed)] = {"precise_fraction": float(np.mean(row_tempo[i] == task.demospeedup.v_low)),
                                "entropy_mean": float(entropy.mean()), "entropy_min": float(entropy.min()),
                                "entropy_max": float(entropy.max())}
    return row_tempo, stats


def _reference_time(lanes: Sequence[tuple[str, int]], curves: list[list[dict]]) -> float:
    """The pre-trained No-Accel policy's execution time (mean over seeds), else the mean over every pre-trained lane."""
    noaccel = [c[0]["execution_time"] for (m, _), c in zip(lanes, curves) if m == "noaccel"]
    times = [t for t in (noaccel or [c[0]["execution_time"] for c in curves]) if t == t]
    return float(np.mean(times)) if times else float("nan")


def saved_run(run_dir: str) -> tuple[dict, Args]:
    """A run directory's config.json (every resolved setting) and the ``Args`` the run was started with."""
    path = os.path.join(run_dir, "config.json")
    if not os.path.exists(path):
        raise InputError(f"{run_dir}: no config.json there (not a sajax run directory)")
    with open(path) as f:
        config = json.load(f)
    return config, Args(**{**config["args"], "method": tuple(config["args"]["method"])})  # JSON made it a list


def resumed_args(args: Args) -> Args:
    """The saved ``Args`` of the run in ``args.resume``, with the loop lengths and progress of ``args`` where
    given (--iterations, --eval-every; the saved run's otherwise)."""
    saved = saved_run(args.resume)[1]
    def given_or_saved(name: str):
        return getattr(saved if getattr(args, name) is None else args, name)

    return dataclasses.replace(saved, out=args.resume, resume=None, iterations=given_or_saved("iterations"),
                               eval_every=given_or_saved("eval_every"), progress=args.progress)


def load_script(path: str):
    """A script of the repository (experiments/, benchmarks/: not an installed package) as a module."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(os.path.splitext(os.path.basename(path))[0], path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def load_task(path: str) -> Task:
    """The ``TASK`` of an experiment file (e.g. experiments/lift_dppo.py), for tests, benchmarks and notebooks."""
    return load_script(path).TASK


def main(task: Task, argv: Sequence[str] | None = None) -> dict:
    """The command line of an experiment file: parses ``Args`` with tyro and runs the task; returns the run's
    results (``--demos-only``: the demo file's path and its number of demos)."""
    import tyro

    platform.enable_compilation_cache()
    try:
        args = tyro.cli(Args, args=argv, description=f"SpeedAug / DPPO on {task.name}")
        if args.demos_only:
            made = make_demo_file(task, args)
            print(f"{made['demos']} demos in {made['demo_file']}")
            return made
        resume = bool(args.resume)
        if resume:
            args = resumed_args(args)
        results = run(task, args, resume=resume)
    except InputError as err:  # bad input: one line, no traceback
        raise SystemExit(f"error: {err}") from None
    print(open(os.path.join(args.out, "summary.md")).read())
    print(f"outputs in {args.out}: results.json log.csv curves.png summary.md config.json")
    return results

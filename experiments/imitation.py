"""How well pre-trained policies imitate their demos: success, execution time, the phase where rollouts fail,
and success by the object's initial yaw, for each (method, seed) lane pre-trained side by side.

    python experiments/imitation.py --task square --seeds 4 --out runs/imitation/square.json
    python experiments/imitation.py --task square --obs-history 2 --out runs/imitation/square_hist2.json
    python experiments/imitation.py --task can --eval-at 50000 100000 --out runs/imitation/can.json

One variant per call: the options below change the policy's input (``--obs-history``, ``--obs-normaliser``),
its network (``--denoiser``) or its training (``--pretrain-steps``, ``--lr``), the rest is the experiment
file's. Every lane is evaluated on the same initial states, deterministically (as the experiments
evaluate), one episode per env; the JSON is rewritten after each evaluation point, so a killed run keeps
what it measured. ``--legacy-nut``: Square with the nut of sajax's earlier scene (density 1000, MuJoCo's
default contact, dropped from 2 cm), for comparison with robosuite's (the default).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

import sajax  # noqa: F401  (first: applies the CPU XLA fix before JAX starts)
from envs import can, core, rotations, square
from sajax import data, experiment, pipeline, platform, pretrain, report
from sajax.errors import InputError
from sajax.io import write_json
from sajax.rollout import act_and_step

PHASED = {"square": square, "can": can}  # tasks whose rollouts are also tallied by phase
YAW_BINS = 12


@dataclasses.dataclass(frozen=True)
class Args:
    task: Literal["lift", "can", "square"] = "square"
    """the experiment whose env, demos and policy are used (experiments/<task>_dppo.py)"""
    method: tuple[Literal["speedaug", "noaccel", "accel"], ...] = ("speedaug", "noaccel")
    """pre-training methods, vmapped side by side"""
    vmax: float = 3.0
    """SpeedAug's maximum tempo"""
    v: float = 2.0
    """Accel's constant tempo"""
    seeds: int = 2
    """seeds per method"""
    episodes: int = 400
    """evaluation rollouts per lane"""
    pretrain_steps: int | None = None
    """gradient steps (the experiment's if unset)"""
    eval_at: tuple[int, ...] = ()
    """evaluate after these gradient steps too (the last step always)"""
    lr: float | None = None
    """peak learning rate of the cosine schedule (the experiment's if unset)"""
    denoiser: Literal["unet", "mlp"] | None = None
    """noise predictor (the experiment's if unset)"""
    obs_history: int = 1
    """observations the policy conditions on: the current one and obs_history - 1 before it"""
    obs_normaliser: Literal["minmax", "std"] = "minmax"
    """how observations are scaled (data.Normaliser); actions are always min-max"""
    legacy_nut: bool = False
    """Square only: the nut of sajax's earlier scene instead of robosuite's"""
    demos: int | None = None
    """demos to generate when the demo file is missing (the experiment's if unset)"""
    demo_file: str | None = None
    """a robomimic-layout HDF5 file instead of the generated runs/demos/<task>_<fingerprint>.hdf5"""
    out: str = "runs/imitation.json"
    """the JSON written after each evaluation point"""
    progress: bool = True


LEGACY_NUT = dict(nut_material=(("density", "1000"),), drop_height=0.02)


def chosen_experiment(args: Args) -> experiment.Experiment:
    task = experiment.load(args.task)
    if args.legacy_nut:
        if args.task != "square":
            raise InputError("--legacy-nut is for --task square")
        task = dataclasses.replace(task, make_env=lambda: square.Square(square.SquareConfig(**LEGACY_NUT)))
    return task


def rollouts(env, policy, norms, params, key, episodes: int, phased):
    """Deterministic first episodes of ``episodes`` envs: success (E,), length (E,), initial yaw (E,) and, for a
    task module with ``phases`` (``phased``), which of its PHASES each reached (E, P)."""
    num_chunks = math.ceil(env.time_limit / policy.exec_horizon)
    start = jax.vmap(env.reset)(jax.random.split(key, episodes))

    def chunk(carry, key):
        state, ended, success, length, reached = carry
        pos = jax.vmap(lambda p: env.object_pose(p)[0])(state.physics)
        if phased is not None:
            reached = reached | (phased.phases(env, pos) & ~ended[:, None])
        state, step = act_and_step(policy, env, norms, params, params, state, key, deterministic=True)
        newly = (step.done | step.truncated) & ~ended
        success = jnp.where(newly, step.done, success)
        length = jnp.where(newly, step.episode_length, length)
        return (state, ended | newly, success, length, reached), None

    no = jnp.zeros(episodes, bool)
    width = 0 if phased is None else len(phased.PHASES)
    carry = (start, no, no, jnp.zeros(episodes, jnp.int32), jnp.zeros((episodes, width), bool))
    (_, _, success, length, reached), _ = jax.lax.scan(chunk, carry, jax.random.split(jax.random.fold_in(key, 1),
                                                                                       num_chunks))
    yaw = jax.vmap(lambda p: rotations.yaw_of(env.object_pose(p)[1]))(start.physics)
    # phases are read at chunk starts, and a success ends the episode inside a chunk, before the next read:
    # a success has passed every phase (the object cannot reach the goal region without being lifted over it)
    return success, length, jnp.mod(yaw, 2 * jnp.pi), reached | success[:, None]


def summarise(success, length, yaw, reached, phase_names) -> dict:
    """One lane's numbers from its rollouts (NumPy arrays)."""
    bins = np.minimum((yaw / (2 * np.pi) * YAW_BINS).astype(int), YAW_BINS - 1)
    out = {"success_rate": float(success.mean()),
           "execution_time": float(length[success].mean()) if success.any() else float("nan"),
           "success_by_yaw": [float(success[bins == b].mean()) if (bins == b).any() else float("nan")
                              for b in range(YAW_BINS)]}
    if phase_names:
        out["phases"] = {name: float(reached[:, i].mean()) for i, name in enumerate(phase_names)}
    return out


def main(args: Args) -> dict:
    platform.enable_compilation_cache()
    task = chosen_experiment(args)
    lanes = [(m, s) for m in args.method for s in range(args.seeds)]
    single_frame_env = task.make_env()
    env = core.with_frames(single_frame_env, args.obs_history)
    demos = experiment.load_or_make_demos(task, single_frame_env, args.demo_file, args.demos)
    dataset = data.ChunkDataset.from_demos(data.stack_frames(demos, args.obs_history), args.obs_normaliser)
    norms = dataset.normalisers
    policy = dataclasses.replace(task.policy, obs_dim=env.observation_size,
                                 denoiser=args.denoiser or task.policy.denoiser)
    cfg = dataclasses.replace(task.pretrain, steps=args.pretrain_steps or task.pretrain.steps,
                              lr=args.lr or task.pretrain.lr)
    if cfg.lr_final > cfg.lr:
        cfg = dataclasses.replace(cfg, lr_final=cfg.lr)
    tempos = np.asarray([pretrain.tempo_range(m, args.vmax, args.v) for m, _ in lanes], np.float32)
    init, run = pretrain.make_pretrain(cfg, policy, dataset, float(tempos.max()))
    keys = pipeline.dppo_lane_keys(lanes)
    state = jax.jit(jax.vmap(init, in_axes=(0, 0, 0, None)))(keys, jnp.asarray(tempos[:, 0]), jnp.asarray(tempos[:, 1]),
                                                             jnp.ones(dataset.size))
    run = jax.jit(jax.vmap(run), donate_argnums=0)
    phased = PHASED.get(args.task)
    # every lane on the same initial states: the key is shared, only the params are vmapped
    evaluate = jax.jit(jax.vmap(lambda p, k: rollouts(env, policy, norms, p, k, args.episodes, phased), in_axes=(0, None)))
    eval_key = jax.random.key(12345)
    if pipeline.compiles_ahead():  # on a GPU the evaluation compiles (about as long as pre-training) meanwhile
        pipeline.compile_ahead([(evaluate, (jax.eval_shape(lambda s: s.ema_params, state), eval_key))])
    calls = -(-cfg.steps // cfg.steps_per_call)
    points = sorted({min(-(-s // cfg.steps_per_call), calls) for s in args.eval_at} | {calls})
    result = {"task": args.task, "args": dataclasses.asdict(args), "pretrain": dataclasses.asdict(cfg),
              "policy": dataclasses.asdict(policy), "demos": len(demos), "device": str(jax.devices()[0]),
              "lanes": [list(lane) for lane in lanes], "points": []}
    from tqdm.auto import tqdm

    started, losses = time.perf_counter(), []
    for call in tqdm(range(calls), desc=f"pre-train x{len(lanes)}", disable=not args.progress):
        state, metrics = run(state)
        losses.append(np.asarray(metrics["losses/eps"]))
        if call + 1 in points:
            train_s = time.perf_counter() - started
            begin = time.perf_counter()
            out = [np.asarray(x) for x in evaluate(state.ema_params, eval_key)]
            point = {"step": (call + 1) * cfg.steps_per_call, "loss": np.mean(losses[-10:], axis=0).tolist(),
                     "pretrain_s": train_s, "eval_s": time.perf_counter() - begin,
                     "lanes": [summarise(*(x[i] for x in out), phased.PHASES if phased else ())
                               for i in range(len(lanes))]}
            result["points"].append(point)
            write_json(args.out, result)
            print(table(result, point), flush=True)
            started = time.perf_counter()
    return result


def table(result: dict, point: dict) -> str:
    """The point's lanes as a markdown table, and each method's mean with its 95 % interval over seeds."""
    phase_names = list(point["lanes"][0].get("phases", {}))
    lines = [f"{result['task']} after {point['step']} steps, {result['args']['episodes']} rollouts per lane",
             "| lane | success | execution time |" + "".join(f" {n} |" for n in phase_names),
             "|---|---|---|" + "---|" * len(phase_names)]
    for (method, seed), lane in zip(result["lanes"], point["lanes"]):
        lines.append(f"| {method} {seed} | {lane['success_rate']:.3f} | {lane['execution_time']:.1f} |"
                     + "".join(f" {lane['phases'][n]:.2f} |" for n in phase_names))
    for method in dict.fromkeys(m for m, _ in result["lanes"]):
        rates = [lane["success_rate"] for (m, _), lane in zip(result["lanes"], point["lanes"]) if m == method]
        mean, half = report.mean_ci(rates)
        lines.append(f"{method}: success {mean:.3f} ± {half:.3f} (95 % over {len(rates)} seeds)")
    return "\n".join(lines)


if __name__ == "__main__":
    import tyro

    try:
        main(tyro.cli(Args, description=__doc__.splitlines()[0]))
    except InputError as err:
        raise SystemExit(f"error: {err}") from None

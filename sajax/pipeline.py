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
import json
import os
import time
from typing import Callable, Literal, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from envs.core import Env
from sajax import data, dppo, evaluate, pretrain, report
from sajax.checkpoint import Checkpointer
from sajax.errors import InputError
from sajax.io import write_json
from sajax.policy import PolicySpec
from sajax.rollout import Normalisers

Method = Literal["speedaug", "noaccel", "accel"]


@dataclasses.dataclass(frozen=True)
class Task:
    name: str
    make_env: Callable[[], Env]
    make_demos: Callable[[int, int], list]  # (num_demos, seed) -> [{"obs": (T, Do), "actions": (T, A)}]
    obs_keys: tuple[str, ...]
    obs_splits: tuple[int, ...]
    policy: PolicySpec
    pretrain: pretrain.PretrainConfig
    dppo: dppo.DPPOConfig
    goals: tuple[tuple[float, float], ...] = ()  # (success, speed-up) goals for the steps-to-goal table


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line arguments shared by every experiment file (defaults come from the task)."""

    method: tuple[Method, ...] = ("speedaug", "noaccel")
    """methods to run side by side (vmapped): speedaug, noaccel, accel"""
    vmax: float = 3.0
    """SpeedAug's maximum tempo: v ~ U(1, vmax)"""
    v: float = 2.0
    """Accel's constant tempo"""
    seeds: int = 3
    """seeds per method, vmapped in one process"""
    num_envs: int | None = None
    """parallel envs per seed during fine-tuning (task default if unset)"""
    iterations: int = 60
    """DPPO iterations"""
    eval_every: int = 10
    """iterations between evaluations"""
    eval_episodes: int = 400
    """rollouts per evaluation"""
    pretrain_steps: int | None = None
    """gradient steps of pre-training (task default if unset)"""
    denoiser: Literal["unet", "mlp"] | None = None
    """noise predictor: the paper's ConditionalUnet1D or an MLP (task default if unset)"""
    demos: int = 100
    """demonstrations to generate when the demo file is missing"""
    demo_file: str | None = None
    """your robomimic-layout HDF5 file; by default runs/demos/<task>.hdf5, generated when missing"""
    out: str = "runs/experiment"
    """output directory: results.json, log.csv, curves.png, summary.md, config.json"""
    progress: bool = True
    """progress bars"""
    resume: str | None = None
    """continue the run in this directory from its latest checkpoint, with its saved settings
    (only --iterations, --eval-every and --no-progress may change)"""

    def validate(self) -> None:
        """Raises InputError on values no run can use (called by ``run``, so the CLI reports one line)."""
        checks = [(self.vmax >= 1.0, f"--vmax must be >= 1 (1 = no acceleration), got {self.vmax}"),
                  (self.v >= 1.0, f"--v must be >= 1, got {self.v}"),
                  (self.seeds >= 1, f"--seeds must be >= 1, got {self.seeds}"),
                  (self.iterations >= 1 and self.eval_every >= 1, "--iterations and --eval-every must be >= 1"),
                  (self.eval_episodes >= 1, "--eval-episodes must be >= 1"),
                  (len(set(self.method)) == len(self.method) and self.method, "--method: give each method once")]
        for ok, message in checks:
            if not ok:
                raise InputError(message)


def load_or_make_demos(task: Task, args: Args) -> list:
    path = args.demo_file or os.path.join("runs", "demos", f"{task.name}.hdf5")
    if not os.path.exists(path) and args.demo_file is None:
        demos = task.make_demos(args.demos, 0)
        data.save_demos(path, demos, task.obs_keys, task.obs_splits, {"env_name": task.name})
    demos = data.load_demos(path, task.obs_keys)
    env = task.make_env()
    obs_dim, action_dim = demos[0]["obs"].shape[1], demos[0]["actions"].shape[1]
    if (obs_dim, action_dim) != (env.observation_size, env.action_size):
        raise data.DemoFileError(f"{path}: demos have obs dim {obs_dim} / action dim {action_dim}, but the "
                                 f"{task.name} env has {env.observation_size} / {env.action_size}")
    return demos


LOG_FIELDS = ("method", "seed", "iteration", "env_steps", "failed_episodes", "diverged_chunks", "success_rate",
              "execution_time", "train/success_rate", "train/episode_length", "losses/pg", "losses/v",
              "diag/approx_kl", "diag/clipfrac", "diag/explained_variance", "train/updates_per_env_step")


def run(task: Task, args: Args, resume: bool = False) -> dict:
    """Runs every (method, seed) lane of ``args`` and writes the outputs under ``args.out``.

    Checkpoints go to ``args.out/checkpoints``: pre-training after every jitted call, fine-tuning at every
    evaluation point. ``resume`` continues from the latest of them (the CLI's ``--resume DIR``).
    """
    args.validate()
    checkpoints = os.path.join(args.out, "checkpoints")
    if os.path.isdir(checkpoints) and os.listdir(checkpoints) and not resume:
        raise InputError(f"{args.out} holds checkpoints of an earlier run: continue it with --resume {args.out} "
                              "or choose another --out")
    os.makedirs(args.out, exist_ok=True)
    pre_cfg = dataclasses.replace(task.pretrain, steps=args.pretrain_steps or task.pretrain.steps)
    ft_cfg = dataclasses.replace(task.dppo, num_envs=args.num_envs or task.dppo.num_envs)
    ft_cfg.minibatches(task.policy.finetuned_steps)  # validates sizes before any work
    policy = dataclasses.replace(task.policy, denoiser=args.denoiser or task.policy.denoiser)
    write_json(os.path.join(args.out, "config.json"), {"task": task.name, "args": dataclasses.asdict(args),
                                                       "policy": dataclasses.asdict(policy),
                                                       "pretrain": dataclasses.asdict(pre_cfg),
                                                       "dppo": dataclasses.asdict(ft_cfg), "device": str(jax.devices()[0])})
    demos = load_or_make_demos(task, args)
    dataset = data.ChunkDataset.from_demos(demos)
    norms = Normalisers(obs=dataset.obs_norm, action=dataset.action_norm)
    env = task.make_env()

    lanes = [(m, s) for m in args.method for s in range(args.seeds)]
    tempos = np.asarray([pretrain.tempo_range(m, args.vmax, args.v) for m, _ in lanes], np.float32)
    keys = jax.vmap(jax.random.key)(jnp.asarray([s for _, s in lanes]))
    finetune_ckpt = Checkpointer(os.path.join(checkpoints, "finetune"))
    timings = {}

    init, iterate = dppo.make_finetune(ft_cfg, policy, env, norms)
    init = jax.jit(jax.vmap(init))
    ft_keys = jax.vmap(lambda k: jax.random.fold_in(k, 1))(keys)
    eval_fn = jax.jit(jax.vmap(lambda frozen, actor, key: evaluate.evaluate(
        policy, env, norms, frozen, actor, key, args.eval_episodes)))
    curves: list[list[dict]] = [[] for _ in lanes]
    rows: list[dict] = []
    if finetune_ckpt.latest_step() is None:
        start = time.perf_counter()
        pre, timings["pretrain_log"] = pretrain.pretrain(
            pre_cfg, policy, dataset, jax.vmap(lambda k: jax.random.fold_in(k, 0))(keys), jnp.asarray(tempos[:, 0]),
            jnp.asarray(tempos[:, 1]), progress=args.progress,
            checkpointer=Checkpointer(os.path.join(checkpoints, "pretrain")))
        timings["pretrain_s"] = time.perf_counter() - start
        state = init(ft_keys, pre.ema_params)
        first = 1
    else:  # resume: the fine-tuning state holds the frozen pre-trained params; the normalisers come saved
        like = {"finetune": init(ft_keys, jax.jit(jax.vmap(policy.init))(keys)), "normalisers": norms}
        done, saved, meta = finetune_ckpt.restore(like)
        state, curves, rows, timings, first = saved["finetune"], meta["curves"], meta["rows"], meta["timings"], done + 1
        if not all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(saved["normalisers"]), jax.tree.leaves(norms))):
            raise data.DemoFileError("the demo file changed since this run started (its normalisers differ); "
                                     "restore the original file to resume")

    def record(iteration: int, metrics: dict | None):
        key = jax.vmap(lambda k: jax.random.fold_in(k, 1000 + iteration))(keys)
        result = jax.device_get(eval_fn(state.frozen, state.params["actor"], key))
        steps, failed, diverged = jax.device_get((state.env_steps, state.failed_episodes, state.diverged_chunks))
        for i, (method, seed) in enumerate(lanes):
            point = {"iteration": iteration, "env_steps": int(steps[i]), "failed_episodes": int(failed[i]),
                     "diverged_chunks": int(diverged[i]), "success_rate": float(result["success_rate"][i]),
                     "execution_time": float(result["execution_time"][i])}
            curves[i].append(point)
            rows.append({"method": method, "seed": seed, **point,
                         **{k: float(v[i]) for k, v in (metrics or {}).items()}})
        report.write_csv(os.path.join(args.out, "log.csv"), rows, LOG_FIELDS)
        finetune_ckpt.save(iteration, {"finetune": state, "normalisers": norms},
                           {"curves": curves, "rows": rows, "timings": timings})
        return result

    from tqdm.auto import tqdm

    if first == 1:
        record(0, None)
    iterate = jax.jit(jax.vmap(iterate), donate_argnums=0)
    bar = tqdm(range(first, args.iterations + 1), desc=f"DPPO x{len(lanes)}", disable=not args.progress,
               initial=first - 1, total=args.iterations)
    start = time.perf_counter()
    for iteration in bar:
        state, metrics = iterate(state)
        if iteration % args.eval_every == 0 or iteration == args.iterations:
            result = record(iteration, jax.device_get(metrics))
            bar.set_postfix({m: f"{np.mean([result['success_rate'][i] for i, lane in enumerate(lanes) if lane[0] == m]):.2f}"
                             for m in args.method})
    jax.block_until_ready(state)
    timings["finetune_s"] = timings.get("finetune_s", 0.0) + time.perf_counter() - start
    finetune_ckpt.close()

    runs = {m: [] for m in args.method}
    reference = _reference_time(lanes, curves)
    for (method, seed), curve in zip(lanes, curves):
        goals = [evaluate.steps_to_goal(curve, s, x, reference) for s, x in task.goals]
        runs[method].append({"seed": seed, "curve": curve, "goals": goals,
                             "final": curve[-1], "pretrained": curve[0]})
    results = {"task": task.name, "methods": list(args.method), "seeds": args.seeds, "eval_episodes": args.eval_episodes,
               "reference_time": reference, "goals": [list(g) for g in task.goals], "runs": runs,
               "timings": {k: v for k, v in timings.items() if k.endswith("_s")}, "device": str(jax.devices()[0])}
    write_json(os.path.join(args.out, "results.json"), results)
    report.plot_curves(os.path.join(args.out, "curves.png"), {m: [r["curve"] for r in runs[m]] for m in runs},
                       task.name)
    report.write_summary(os.path.join(args.out, "summary.md"), results, task.goals)
    return results


def _reference_time(lanes: Sequence[tuple[str, int]], curves: list[list[dict]]) -> float:
    """The pre-trained No-Accel policy's execution time (mean over seeds), else the slowest pre-trained lane."""
    noaccel = [c[0]["execution_time"] for (m, _), c in zip(lanes, curves) if m == "noaccel"]
    times = [t for t in (noaccel or [c[0]["execution_time"] for c in curves]) if t == t]
    return float(np.mean(times)) if times else float("nan")


def resumed_args(args: Args) -> Args:
    """The saved ``Args`` of the run in ``args.resume``, with the loop lengths and progress of ``args``."""
    path = os.path.join(args.resume, "config.json")
    if not os.path.exists(path):
        raise InputError(f"--resume {args.resume}: no config.json there (not a sajax run directory)")
    with open(path) as f:
        saved = json.load(f)["args"]
    saved.update(out=args.resume, resume=None, iterations=args.iterations, eval_every=args.eval_every,
                 progress=args.progress, method=tuple(saved["method"]))
    return Args(**saved)


def main(task: Task, argv: Sequence[str] | None = None) -> dict:
    """The command line of an experiment file: parses ``Args`` with tyro and runs the task."""
    import tyro

    try:
        args = tyro.cli(Args, args=argv, description=f"SpeedAug / DPPO on {task.name}")
        resume = bool(args.resume)
        if resume:
            args = resumed_args(args)
        results = run(task, args, resume=resume)
    except InputError as err:  # bad input: one line, no traceback
        raise SystemExit(f"error: {err}") from None
    print(open(os.path.join(args.out, "summary.md")).read())
    print(f"outputs in {args.out}: results.json log.csv curves.png summary.md config.json")
    return results

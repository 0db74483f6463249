"""One experiment end to end: demos -> tempo-enriched pre-training -> DPPO or PA-RL -> evaluation -> results.

Shapes:
    S   lanes = methods x seeds, all vmapped in one process (each lane has its own tempo range and key)
    N   envs per lane;  E evaluation episodes per lane

Each experiment file supplies an ``Experiment`` (sajax/experiment.py: env, demonstrator, default sizes), which
with the command line resolves into one frozen ``RunConfig`` (sajax/runconfig.py). This module is the shared
driver: every setting comes from that config, the experiment lends only its code (the demonstrator, the path
length of a demo). Every phase is one jitted program over the S lanes; the host loop only logs, evaluates and
writes results between them.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import threading
import time
import warnings
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from envs.core import Env
from sajax import data, dppo, evaluate, parl, pretrain, report, runconfig, sharding
from sajax.baselines import speedtuning
from sajax.baselines.demospeedup import frame_tempos
from sajax.checkpoint import Checkpointer
from sajax.errors import InputError
from sajax.experiment import Experiment
from sajax.io import write_json
from sajax.policy import PolicySpec
from sajax.runconfig import RunConfig

LOG_FIELDS = ("method", "seed", "iteration", "env_steps", "failed_episodes", "diverged_chunks", "success_rate",
              "execution_time", "path_length", "subtasks", "train/success_rate", "train/episode_length", "losses/pg",
              "losses/v", "diag/approx_kl", "diag/clipfrac", "diag/explained_variance", "train/updates_per_env_step",
              "losses/q", "losses/bc", "train/q", "train/epsilon", "train/mean_tempo", "finetune_s")


def run(experiment: Experiment, config: RunConfig, resume: bool = False) -> dict:
    """Runs every (method, seed) lane of ``config`` and writes the outputs under ``config.out``.

    Checkpoints go to ``config.out/checkpoints``: pre-training every 30 s and after its last call, fine-tuning
    at every evaluation point. ``resume`` continues from the latest of them (the CLI's ``--resume DIR``, whose
    config is the run's config.json).
    """
    started = time.perf_counter()
    checkpoints = os.path.join(config.out, "checkpoints")
    if os.path.isdir(checkpoints) and os.listdir(checkpoints) and not resume:
        raise InputError(f"{config.out} holds checkpoints of an earlier run: continue it with --resume {config.out} "
                              "or choose another --out")
    os.makedirs(config.out, exist_ok=True)
    env = config.make_env()
    if notice := runconfig.gpu_sized_notice(config, env):
        print(notice, file=sys.stderr, flush=True)
    config.save()
    demos_started = time.perf_counter()
    demos = runconfig.demos(experiment, config, env)
    timings = {"demos_s": time.perf_counter() - demos_started}
    dataset = data.ChunkDataset.from_demos(demos)
    norms = dataset.normalisers

    mesh = sharding.make_mesh(config.devices, config.seed_shards)
    ctx = _Context(config, env, norms, dataset, demos, checkpoints, mesh)
    # the fine-tuning programs of each algorithm: DPPO or PA-RL over its (method, seed) lanes, SpeedTuning over its own
    phases = []
    if config.rl_lanes:
        phases.append(_rl_phase(ctx, config.rl_lanes))
    if "speedtuning" in config.methods:
        phases.append(_speedtuning_phase(ctx, [("speedtuning", s) for s in range(config.seeds)]))
    fresh = [phase for phase in phases if phase.checkpointer.latest_step() is None]  # the rest resume
    # their evaluation and first iteration compile while pre-training runs, where that is faster
    compiling = compile_ahead([program for phase in fresh for program in phase.programs()]) if compiles_ahead() else []

    # pre-training: every lane whose fine-tuning has not started yet
    pretrained = {phase.name: phase.pretrain() for phase in fresh}
    waiting = time.perf_counter()
    for thread in compiling:
        thread.join()
    if compiling:  # > 0 where the compiles, not pre-training, were the wait: what starting them sooner would save
        timings["compile_wait_s"] = time.perf_counter() - waiting

    # fine-tuning: DPPO's lanes, then SpeedTuning's
    lanes, curves = [], []
    for phase in phases:
        phase_curves, phase_timings = _fine_tune(ctx, phase, pretrained.get(phase.name))
        lanes += phase.lanes
        curves += phase_curves
        timings.update({f"{phase.name}/{k}": v for k, v in phase_timings.items()})

    timings["total_s"] = time.perf_counter() - started  # this call's: a resumed run's starts at its resume
    runs = {m: [] for m in config.methods}
    reference = _reference_time(lanes, curves)
    for (method, seed), curve in zip(lanes, curves):
        goals = [evaluate.steps_to_goal(curve, s, x, reference) for s, x in config.goals]
        runs[method].append(report.seed_record(seed, curve, goals=goals))
    results = {"task": config.task, "methods": list(config.methods), "seeds": config.seeds, "v": config.v,
               "eval_episodes": config.eval_episodes, "reference_time": reference,
               "goals": [list(g) for g in config.goals], "runs": runs, "paper": [list(entry) for entry in config.paper],
               "demospeedup": timings.get(f"{config.algo}/demospeedup", {}),
               "reference_path_length": (float(np.mean([experiment.demo_path_length(d) for d in demos]))
                                         if experiment.demo_path_length else None),
               "timings": {k: v for k, v in timings.items() if k.endswith("_s")}, "device": str(jax.devices()[0])}
    write_json(os.path.join(config.out, "results.json"), results)
    report.plot_curves(os.path.join(config.out, "curves.png"), {m: [r["curve"] for r in runs[m]] for m in runs},
                       config.task)
    report.write_summary(os.path.join(config.out, "summary.md"), results, config.goals)
    return results


@dataclasses.dataclass(frozen=True)
class _Context:
    config: RunConfig
    env: Env
    norms: data.Normalisers
    dataset: data.ChunkDataset
    demos: list
    checkpoints: str
    mesh: Any


@dataclasses.dataclass(frozen=True)
class _Phase:
    """One fine-tuning algorithm over its lanes: how to pre-train its policies, start, step and evaluate it (all
    vmapped over the lanes), and where it checkpoints."""

    name: str
    lanes: list[tuple[str, int]]
    keys: jax.Array  # (S,) one per lane
    pretrain: Callable[[], tuple[Any, dict]]  # pre-trains the lanes: (their stacked EMA params, timings)
    init: Callable[[Any], Any]  # jitted: pre-trained params -> fine-tuning state
    like: Callable[[], Any]  # a state of the right structure to restore into
    abstract: Any  # its shapes and dtypes (jax.eval_shape of ``like``)
    iterate: Any  # jitted with the state's shardings and donated: state -> (state, metrics)
    evaluate: Callable  # vmapped, jitted: (state, keys) -> results
    shardings: Any  # of the state
    checkpointer: Checkpointer

    def evaluation_keys(self) -> jax.Array:
        """(S,) one per lane, the same at every evaluation point: execution times before and after fine-tuning
        are compared on the same initial states (and, with the same seed, across methods)."""
        return jax.vmap(lambda k: jax.random.fold_in(k, 1000))(self.keys)

    def programs(self) -> list[tuple[Any, tuple]]:
        """(jitted function, abstract arguments) of its evaluation and iteration, for ``compile_ahead``: built from
        the state's shape, so that they compile while pre-training makes the state."""
        placed = jax.tree.map(lambda x, s: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=s, weak_type=x.weak_type),
                              self.abstract, self.shardings)
        return [(self.evaluate, (placed, self.evaluation_keys())), (self.iterate, (placed,))]


def _phase(ctx: _Context, name: str, lanes: list[tuple[str, int]], keys: jax.Array, policy: PolicySpec,
           pretrain_lanes, init, iterate, evaluate_lanes) -> _Phase:
    """A ``_Phase`` from its pure, unbatched ``init`` and ``iterate``: vmapped over the lanes and jitted, the
    iteration as pre-training's (``sharding.lane_program``)."""
    init = jax.jit(jax.vmap(init))
    ft_keys = jax.vmap(lambda k: jax.random.fold_in(k, 1))(keys)

    def like():
        return init(ft_keys, jax.jit(jax.vmap(policy.init))(keys))

    abstract = jax.eval_shape(like)  # traced once: the shardings and the programs compiled ahead come from it
    shardings = sharding.finetune_shardings(abstract, ctx.mesh)
    return _Phase(name, lanes, keys, pretrain_lanes, lambda params: init(ft_keys, params), like, abstract,
                  sharding.lane_program(iterate, shardings, ctx.mesh),
                  evaluate_lanes, shardings, Checkpointer(os.path.join(ctx.checkpoints, name)))


def _lane_keys(lanes, salt: int) -> jax.Array:
    keys = jax.vmap(jax.random.key)(jnp.asarray([s for _, s in lanes]))
    return jax.vmap(lambda k: jax.random.fold_in(k, salt))(keys)


def rl_lane_keys(lanes: list[tuple[str, int]]) -> jax.Array:
    """The RL phase's (S,) lane keys: pre-training, fine-tuning and DemoSpeedup's tempos all fold from them."""
    return _lane_keys(lanes, 0)


def pretrain_rl_lanes(config: RunConfig, dataset: data.ChunkDataset, checkpointer: Checkpointer,
                      row_tempo: np.ndarray | None = None, mesh: Any = None) -> tuple[pretrain.PretrainState, dict]:
    """Pre-trains the RL phase's lanes side by side (each method's tempo range, each seed's key), or continues
    the pre-training in ``checkpointer``; returns ``pretrain.pretrain``'s (state, log)."""
    lanes = config.rl_lanes
    tempos = np.asarray([pretrain.tempo_range(m, config.vmax, config.v) for m, _ in lanes], np.float32)
    return pretrain.pretrain(config.pretrain, config.policy, dataset, rl_lane_keys(lanes), jnp.asarray(tempos[:, 0]),
                             jnp.asarray(tempos[:, 1]), row_tempo=None if row_tempo is None else jnp.asarray(row_tempo),
                             progress=config.progress, checkpointer=checkpointer, mesh=mesh)


def _rl_phase(ctx: _Context, lanes: list[tuple[str, int]]) -> _Phase:
    """The lanes ``config.algo`` fine-tunes (DPPO or PA-RL): each lane's fine-tuning state holds its ``frozen``
    pre-trained params and its ``params["actor"]``, which evaluation runs."""
    config = ctx.config
    sharding.check_divisible(ctx.mesh, len(lanes), config.rl.num_envs)
    keys = rl_lane_keys(lanes)
    make = parl.make_parl if config.algo == "parl" else dppo.make_finetune
    init, iterate = make(config.rl, config.policy, ctx.env, ctx.norms)

    def pretrain_lanes():
        timings = {}
        row_tempo, timings["demospeedup"] = _demospeedup_tempos(ctx, lanes, keys)
        begin = time.perf_counter()
        pre, timings["pretrain_log"] = pretrain_rl_lanes(
            config, ctx.dataset, Checkpointer(os.path.join(ctx.checkpoints, "pretrain")), row_tempo=row_tempo,
            mesh=ctx.mesh)
        timings["pretrain_s"] = time.perf_counter() - begin
        return pre.ema_params, timings

    evaluate_lanes = jax.jit(jax.vmap(lambda state, key: evaluate.evaluate(
        config.policy, ctx.env, ctx.norms, state.frozen, state.params["actor"], key, config.eval_episodes)))
    return _phase(ctx, config.algo, lanes, keys, config.policy, pretrain_lanes, init, iterate, evaluate_lanes)


def _speedtuning_phase(ctx: _Context, lanes: list[tuple[str, int]]) -> _Phase:
    """A No-Accel policy with SpeedTuning's longer prediction horizon, frozen, and a tempo DQN per lane."""
    config = ctx.config
    policy = dataclasses.replace(config.policy, horizon=config.speedtuning_horizon)
    cfg = config.speedtuning
    sharding.check_divisible(ctx.mesh, len(lanes), cfg.num_envs)
    keys = _lane_keys(lanes, 4)
    init, iterate, greedy_tempo = speedtuning.make_speedtuning(cfg, policy, ctx.env, ctx.norms)

    def pretrain_lanes():
        begin = time.perf_counter()
        ones = jnp.ones(len(lanes))
        pre, log = pretrain.pretrain(config.pretrain, policy, ctx.dataset, keys, ones, ones, progress=config.progress,
                                     checkpointer=Checkpointer(os.path.join(ctx.checkpoints, "speedtuning_pretrain")),
                                     mesh=ctx.mesh)
        return pre.ema_params, {"pretrain_log": log, "pretrain_s": time.perf_counter() - begin}

    evaluate_lanes = jax.jit(jax.vmap(lambda state, key: evaluate.evaluate(
        policy, ctx.env, ctx.norms, state.policy_params, state.policy_params, key, config.eval_episodes,
        tempo_fn=greedy_tempo(state.params))))
    return _phase(ctx, "speedtuning", lanes, keys, policy, pretrain_lanes, init, iterate, evaluate_lanes)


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


def _fine_tune(ctx: _Context, phase: _Phase, pretrained: tuple[Any, dict] | None) -> tuple[list[list[dict]], dict]:
    """The host loop of one phase: start from its ``pretrained`` (EMA params, timings) or resume from its
    latest checkpoint (``pretrained`` None), iterate, evaluate and checkpoint; returns (curves, timings)."""
    from tqdm.auto import tqdm

    config, checkpointer = ctx.config, phase.checkpointer
    curves: list[list[dict]] = [[] for _ in phase.lanes]
    rows: list[dict] = []
    fresh = pretrained is not None
    if fresh:
        params, timings = pretrained
        state, first = phase.init(params), 1
    else:  # resume: the state holds the frozen pre-trained params; the normalisers come saved
        done, saved, meta = checkpointer.restore({"state": phase.like(), "normalisers": ctx.norms})
        state, curves, rows, timings, first = saved["state"], meta["curves"], meta["rows"], meta["timings"], done + 1
        if not all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(saved["normalisers"]),
                                                         jax.tree.leaves(ctx.norms))):
            raise data.DemoFileError("the demo file changed since this run started (its normalisers differ); "
                                     "restore the original file to resume")
    log_path = os.path.join(config.out, "log_speedtuning.csv" if phase.name == "speedtuning" else "log.csv")

    bar = tqdm(range(first, config.iterations + 1), desc=f"{phase.name} x{len(phase.lanes)}",
               disable=not config.progress, initial=first - 1, total=config.iterations)
    methods = sorted({m for m, _ in phase.lanes})

    clock = time.perf_counter()

    def record(iteration: int, metrics: dict | None):
        nonlocal clock
        # one jitted call with no progress of its own (on CPU a Square evaluation takes minutes): say so
        bar.set_postfix_str(f"evaluating {config.eval_episodes} rollouts x {len(phase.lanes)}", refresh=True)
        result = jax.device_get(phase.evaluate(state, phase.evaluation_keys()))
        steps, failed, diverged = jax.device_get((state.env_steps, state.failed_episodes, state.diverged_chunks))
        # the wall clock goes into the checkpoint too, so that a run killed and resumed still adds up
        now = time.perf_counter()
        timings["finetune_s"] = timings.get("finetune_s", 0.0) + now - clock
        clock = now
        for i, (method, seed) in enumerate(phase.lanes):
            point = {"iteration": iteration, "env_steps": int(steps[i]), "failed_episodes": int(failed[i]),
                     "diverged_chunks": int(diverged[i]), "success_rate": float(result["success_rate"][i]),
                     "execution_time": float(result["execution_time"][i])}
            for name in ("path_length", "subtasks"):  # what some envs measure besides success
                if name in result:
                    point[name] = float(result[name][i])
            if "time_to_subtasks" in result:  # (S,) per lane: results.json only, log.csv keeps one value a cell
                point["time_to_subtasks"] = [float(t) for t in result["time_to_subtasks"][i]]
            curves[i].append(point)
            rows.append({"method": method, "seed": seed, **point, "finetune_s": round(timings["finetune_s"], 1),
                         **{k: float(v[i]) for k, v in (metrics or {}).items()}})
        report.write_csv(log_path, rows, LOG_FIELDS)
        checkpointer.save(iteration, {"state": state, "normalisers": ctx.norms},
                          {"curves": curves, "rows": rows, "timings": timings})
        bar.set_postfix({m: f"{np.mean([result['success_rate'][i] for i, lane in enumerate(phase.lanes) if lane[0] == m]):.2f}"
                         for m in methods})

    state = jax.device_put(state, phase.shardings)
    if fresh:  # the pre-trained policies' point (a run resumed from its iteration-0 checkpoint has it)
        record(0, None)
    for iteration in bar:
        state, metrics = phase.iterate(state)
        # wait for it, so that the bar counts finished iterations rather than dispatched ones
        jax.block_until_ready(metrics)
        if iteration % config.eval_every == 0 or iteration == config.iterations:
            record(iteration, jax.device_get(metrics))
    checkpointer.close()
    return curves, timings


def _demospeedup_tempos(ctx: _Context, lanes: list[tuple[str, int]], keys: jax.Array) -> tuple[np.ndarray, dict]:
    """Per-frame tempos (S, N) of every lane: ones, except DemoSpeedup lanes, whose come from a proxy policy.

    The proxy of each DemoSpeedup seed is a No-Accel policy pre-trained first (vmapped over those seeds).
    """
    config, policy, dataset = ctx.config, ctx.config.policy, ctx.dataset
    row_tempo = np.ones((len(lanes), dataset.size), np.float32)
    seeds = sorted({s for m, s in lanes if m == "demospeedup"})
    if not seeds:
        return row_tempo, {}
    proxy_keys = _lane_keys([("proxy", s) for s in seeds], 2)
    ones = jnp.ones(len(seeds))
    proxy, _ = pretrain.pretrain(config.pretrain, policy, dataset, proxy_keys, ones, ones, progress=config.progress,
                                 checkpointer=Checkpointer(os.path.join(ctx.checkpoints, "proxy")))
    lengths = [len(d["actions"]) for d in ctx.demos]
    stats = {}
    for i, (method, seed) in enumerate(lanes):
        if method == "demospeedup":
            index = seeds.index(seed)
            params = jax.tree.map(lambda x, index=index: x[index], proxy.ema_params)
            row_tempo[i], entropy = frame_tempos(policy, params, dataset, lengths, jax.random.fold_in(keys[i], 3),
                                                 config.demospeedup)
            stats[str(seed)] = {"precise_fraction": float(np.mean(row_tempo[i] == config.demospeedup.v_low)),
                                "entropy_mean": float(entropy.mean()), "entropy_min": float(entropy.min()),
                                "entropy_max": float(entropy.max())}
    return row_tempo, stats


def _reference_time(lanes: Sequence[tuple[str, int]], curves: list[list[dict]]) -> float:
    """The pre-trained No-Accel policy's execution time (mean over seeds), else the mean over every pre-trained lane."""
    noaccel = [c[0]["execution_time"] for (m, _), c in zip(lanes, curves) if m == "noaccel"]
    times = [t for t in (noaccel or [c[0]["execution_time"] for c in curves]) if t == t]
    return float(np.mean(times)) if times else float("nan")

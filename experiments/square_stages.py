"""Where a pre-trained Square policy fails: how many rollouts grasp and lift the nut, bring it over the peg,
and finish (robosuite's success: on the peg, released).

    python experiments/square_stages.py runs/square --episodes 64
    python experiments/square_stages.py runs/square --pretrain-steps 30000   # continue pre-training first
    python experiments/square_stages.py --demonstrator 1 3 --episodes 64    # the scripted demos, played x1 and x3
    python experiments/square_stages.py --demonstrator 2 --demo-settle 0 0  # ... without its hold over the peg
    python experiments/square_stages.py --grasp-errors --episodes 32        # the demonstrator's grasp displaced

Reads the run's config.json and its pre-training checkpoint (``RUN/checkpoints/pretrain``). With
``--pretrain-steps`` above the checkpoint's, pre-training continues there to that total (the learning-rate
schedule is re-spread over the new total) and the checkpoint advances, so a later call can go further.
Rollouts are deterministic (as in the pipeline's evaluation), one episode per env, every lane of the run.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import os

import jax
import jax.numpy as jnp
import numpy as np
import tyro

import sajax  # noqa: F401  (the CPU XLA flag, before JAX initialises)
from envs import scripted, square
from experiments import imitation
from sajax import data, experiment, pipeline, platform, runconfig
from sajax.checkpoint import Checkpointer
from sajax.errors import InputError

STAGES = square.PHASES + ("success",)


def pretrained_lanes(run_dir: str, steps: int | None):
    """The run's (method, seed) lanes, its env, policy, the lanes' EMA params (stacked over lanes), the
    normalisers and the pre-training steps done."""
    config = runconfig.RunConfig.load(run_dir)
    if config.task != "square":
        raise InputError(f"{run_dir} is a {config.task} run, not a square one")
    if "demospeedup" in config.methods:
        raise InputError("DemoSpeedup lanes are pre-trained on per-frame tempos; leave them out of this tool")
    config = dataclasses.replace(config, pretrain=dataclasses.replace(
        config.pretrain, steps=max(steps or config.pretrain.steps, config.pretrain.steps)))
    env = config.make_env()  # the run's own physics
    dataset = data.ChunkDataset.from_demos(runconfig.demos(experiment.load("square"), config, env))
    checkpointer = Checkpointer(os.path.join(run_dir, "checkpoints", "pretrain"))
    state, _ = pipeline.pretrain_rl_lanes(config, dataset, checkpointer)
    done = checkpointer.latest_step() * config.pretrain.steps_per_call  # an earlier call may have gone beyond
    return config.rl_lanes, env, config.policy, state.ema_params, dataset.normalisers, done


def reached_stages(env: square.Square, nut: np.ndarray, alive: np.ndarray, success: np.ndarray) -> dict[str, float]:
    """Fraction of episodes that reach each of STAGES, from the nut's positions (T, E, 3) while ``alive`` (T, E)
    and whether each episode succeeded (E,)."""
    inside = np.asarray(square.phases(env, nut)) & alive[..., None]  # (T, E, P)
    reached = list(inside.any(axis=0).T)
    reached[-1] = reached[-1] | success  # a success ends the episode inside the region, maybe between chunks
    return {name: float(r.mean()) for name, r in zip(STAGES, reached + [success])}


def stages(env, policy, params, norms, episodes: int, key: jax.Array) -> dict[str, float]:
    """STAGES reached by the first episode of each of ``episodes`` deterministic policy rollouts
    (``imitation.rollouts``)."""
    out = jax.device_get(jax.jit(lambda key: imitation.rollouts(env, policy, norms, params, key, episodes, square))(key))
    return {name: float(r.mean()) for name, r in zip(STAGES, list(out["reached"].T) + [out["success"]])}


def demonstrator_stages(env: square.Square, speed: float, episodes: int, key: jax.Array) -> dict[str, float]:
    """STAGES reached by the scripted demonstrator's episodes played at ``speed`` (1 = the demos' pace)."""
    return recorded_stages(env, speed, jax.random.split(key, episodes))[0]


def grasp_errors(env: square.Square) -> list[tuple[str, float, float, float, float]]:
    """(name, along the handle m, across it m, up m, wrist turn rad) of each grasp error the demonstrator is
    played with: one kind at a time, and the handle's centre (a grasp 7.5 mm nearer the ring) with errors."""
    centre = float(env.robot.mj_model.geom("nut_handle").pos[0]) - square.grasp_reach(env)
    ten = math.radians(10)
    return [("none", 0.0, 0.0, 0.0, 0.0), ("along +10 mm", 0.01, 0.0, 0.0, 0.0),
            ("along -10 mm (to the ring)", -0.01, 0.0, 0.0, 0.0), ("across 8 mm", 0.0, 0.008, 0.0, 0.0),
            ("up 10 mm", 0.0, 0.0, 0.01, 0.0), ("turned 10 deg", 0.0, 0.0, 0.0, ten),
            ("turned 20 deg", 0.0, 0.0, 0.0, 2 * ten), ("at the handle's centre", centre, 0.0, 0.0, 0.0),
            ("centre, turned 10 deg", centre, 0.0, 0.0, ten), ("centre, -10 mm", centre - 0.01, 0.0, 0.0, 0.0)]


def grasp_error_stages(env: square.Square, episodes: int, key: jax.Array) -> list[dict[str, float]]:
    """STAGES reached by the demonstrator at the demos' pace with each of ``grasp_errors`` (``demo_plan``'s
    ``grasp_error``), all on the same ``episodes`` resets, in one vmapped recording."""
    errors = grasp_errors(env)
    per_episode = np.repeat(np.asarray([e[1:] for e in errors], np.float32), episodes, axis=0)
    keys = jnp.concatenate([jax.random.split(key, episodes)] * len(errors))
    return recorded_stages(env, 1.0, keys, jnp.asarray(per_episode), groups=len(errors))


def recorded_stages(env: square.Square, speed: float, keys: jax.Array, errors: jax.Array | None = None,
                    groups: int = 1) -> list[dict[str, float]]:
    """STAGES reached by the demonstrator's episodes from ``keys`` (N,), with per-episode grasp ``errors``
    (N, 4; ``demo_plan``'s ``grasp_error``) if given, tallied over each of ``groups`` consecutive equal parts."""
    record = scripted.make_recorder(env, functools.partial(square.demo_plan, env), square.DEMO_MAX_STEPS, speed)
    out = record(keys) if errors is None else record(keys, errors)
    obs, _, success, length = (np.asarray(x) for x in out)
    rows = []
    for part in np.split(np.arange(len(success)), groups):
        nut = obs[part, :, :3].swapaxes(0, 1)  # (T, E, 3): robomimic's object key starts with the nut's position
        alive = np.arange(nut.shape[0])[:, None] < length[part][None]
        rows.append(reached_stages(env, nut, alive, success[part]))
    return rows


def print_row(name: str, reached: dict[str, float]) -> None:
    print(f"| {name} | " + " | ".join(f"{reached[s]:.2f}" for s in STAGES) + " |", flush=True)


@dataclasses.dataclass(frozen=True)
class Args:
    run: tyro.conf.Positional[str | None] = None
    """a square_dppo.py run directory (config.json + checkpoints/pretrain)"""
    demonstrator: tuple[float, ...] | None = None
    """instead of a run's policies: the scripted demonstrator played at these speeds"""
    grasp_errors: bool = False
    """instead of a run's policies: the demonstrator at the demos' pace with its grasp displaced in each of
    grasp_errors' ways, uncorrected: how precise a policy's grasp must be"""
    demo_settle: tuple[float, float] | None = None
    """with --demonstrator or --grasp-errors: its hold over the peg before lowering, steps at speed 1
    (SquareConfig.demo_settle, 9 12 by default; 0 0: no hold)"""
    episodes: int = 64
    """rollouts per lane (or per speed)"""
    pretrain_steps: int | None = None
    """continue pre-training to this total first"""


def main(argv: list[str] | None = None) -> None:
    platform.enable_compilation_cache()
    args = tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])
    if (args.run is not None) + (args.demonstrator is not None) + args.grasp_errors != 1:
        raise SystemExit("error: give one of a run directory, --demonstrator SPEED ... or --grasp-errors")
    table = "| {} | " + " | ".join(STAGES) + " |\n|---|" + "---|" * len(STAGES)
    # the demonstrator's own rollouts (--demonstrator, --grasp-errors) in Square's config, but for its hold
    settle = {} if args.demo_settle is None else {"demo_settle": tuple(args.demo_settle)}
    env = square.Square(dataclasses.replace(square.default_config(), **settle))
    if args.grasp_errors:
        print(f"scripted demonstrator with its grasp displaced, {args.episodes} episodes each\n"
              + table.format("grasp error"))
        for (name, *_), reached in zip(grasp_errors(env), grasp_error_stages(env, args.episodes, jax.random.key(0))):
            print_row(name, reached)
        return
    if args.demonstrator:
        print(f"scripted demonstrator, {args.episodes} episodes per speed\n" + table.format("speed"))
        for speed in args.demonstrator:
            # one key for every speed: the same resets, so the speeds are compared on the same episodes
            print_row(f"x{speed:g}", demonstrator_stages(env, speed, args.episodes, jax.random.key(0)))
        return
    try:
        lanes, env, policy, params, norms, steps = pretrained_lanes(args.run, args.pretrain_steps)
    except InputError as err:  # not a run directory: one line, no traceback
        raise SystemExit(f"error: {err}") from None
    print(f"{args.run}: {steps} pre-training steps, {args.episodes} rollouts per lane\n" + table.format("lane"))
    for i, (method, seed) in enumerate(lanes):
        lane_params = jax.tree.map(operator.itemgetter(i), params)
        print_row(f"{method} {seed}", stages(env, policy, lane_params, norms, args.episodes, jax.random.key(100 + i)))


if __name__ == "__main__":
    main()

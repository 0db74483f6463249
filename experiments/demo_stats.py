"""How the scripted demonstrators do: success rate and demo lengths, at the demo pace and faster.

    python experiments/demo_stats.py --task lift --num 200 --speeds 1 3
    python experiments/demo_stats.py --task square can --num 64 --speeds 1 3 --out runs/demo_stats.json
    python experiments/demo_stats.py --task square --num 64 --speeds 1 1.5 --timestep 0.005   # a physics preset
    python experiments/demo_stats.py --task can --num 64 --speeds 1 2 --demo-noise 0 0        # without DART noise
    python experiments/demo_stats.py --task kitchen --num 64 --speeds 1 2   # success: four subtasks done
    python experiments/demo_stats.py --task can --num 64 --speeds 1 --accel 1 2 3   # SpeedAug's training tempos
    python experiments/demo_stats.py --task can --num 64 --speeds 1 --accel 2 3 --demo-drop-margin 0.07
    python experiments/demo_stats.py --task can --num 64 --speeds --accel 2 3 --demo-hover 0 0   # no hold above the can

Speed 3 plays the same motions three times faster (the gripper keeps its physical closing time): it shows
that the demos are slow on purpose and a x3 speed-up is physically possible. ``--accel`` instead downsamples
each recorded demo by a tempo (``tempo.accel`` over the whole demo, what SpeedAug trains on chunk by chunk:
the gripper's closing shrinks too) and plays it open loop from the demo's own start: how many of the motions
a SpeedAug policy is shown at that tempo this physics can carry out, and (Can, Square) how the failed replays
end (never lifted, lost on the way, lost over the goal) and how far off the demonstrator's grasp the hand is
as the gripper closes (it lags its descending target more the faster it goes).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import time
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
import tyro
from flax import struct

import sajax  # noqa: F401  (first: the CPU XLA flag)
from envs import core, scripted
from experiments import imitation
from sajax import experiment, platform, tempo
from sajax.errors import InputError
from sajax.io import write_json

REPLAYABLE = ("lift", "can", "square")  # Panda plans of absolute poses: their recorded actions replay open loop


@dataclasses.dataclass(frozen=True)
class Args(experiment.DemonstratorOptions):
    task: tuple[Literal["lift", "can", "square", "kitchen"], ...] = ("lift",)
    """the tasks whose demonstrator runs"""
    num: int = 200
    """demos per task and speed"""
    speeds: tuple[float, ...] = (1.0, 3.0)
    """speeds to play the demos at (1: the demo pace)"""
    accel: tuple[float, ...] = ()
    """tempos to replay the recorded demos at, downsampled (lift, can, square)"""
    timestep: float | None = None
    """physics timestep in s (PandaConfig.at_timestep; the Panda tasks only)"""
    max_contact_points: int | None = None
    """MJX's contact cap per condim group"""
    out: str | None = None
    """a JSON file for the rows"""


def task_config(task: str, args: Args):
    """The env config the demonstrator of ``task`` runs in: the experiment's, with ``args``' physics options
    (the experiments' own --timestep / --max-contact-points) and demonstrator options (DART noise, holds, drop
    margin, close), refused where the task's config lacks one."""
    physics = experiment.with_physics(experiment.load(task), args.timestep, args.max_contact_points)
    return experiment.with_env_config(physics, **args.demonstrator_fields()).make_env().cfg


REPLAY_CHUNK = 8  # steps between the replay's readings of the hand: a policy's executed chunk (imitation.py's)


@struct.dataclass
class Replays:
    success: jax.Array  # (N,) bool
    grasp: jax.Array  # (N, K) the hand off the demonstrator's grasp as the gripper closes (NaN: never closed)
    reached: jax.Array  # (N, P) bool: the task's phases the object was in at some chunk start


def make_replay(env, steps: int, grasp_offset=None, phases=None):
    """A jitted ``replay(keys (N,), actions (N, T, A), v) -> Replays``: each episode's recorded actions
    downsampled by tempo ``v`` and played open loop, REPLAY_CHUNK steps at a time (``core.step_chunk``: stopped at
    the episode's end, a step whose physics blows up cutting it), from the reset ``scripted.make_recorder`` gave
    it. With a task's ``grasp_offset(env, physics) -> (K,)``, ``grasp`` is the hand's offset from the
    demonstrator's grasp at the first chunk start after the gripper began to close, as imitation.py reads a
    policy's; with ``phases(env, physics) -> (P,)``, ``reached`` which of them some chunk start of the episode
    was in; (N, 0) without either."""
    chunks = -(-steps // REPLAY_CHUNK)
    read = (lambda physics: grasp_offset(env, physics)) if grasp_offset else (lambda physics: jnp.zeros(0))
    phase = (lambda physics: phases(env, physics)) if phases else (lambda physics: jnp.zeros(0, bool))

    def one(key, actions, v):
        start = env.reset(scripted.reset_key(key))

        def chunk(carry, actions):
            state, ended, replay = carry
            closing = (state.physics.grip > imitation.CLOSING) if grasp_offset else jnp.bool_(False)
            first = closing & ~ended & jnp.all(jnp.isnan(replay.grasp))
            replay = replay.replace(grasp=jnp.where(first, read(state.physics), replay.grasp),
                                    reached=replay.reached | (phase(state.physics) & ~ended))
            state, outcome = core.step_chunk(env, state, actions)
            replay = replay.replace(success=replay.success | (outcome.done & ~ended))
            return (state, ended | outcome.done | outcome.truncated, replay), None

        played = tempo.accel(actions, v, chunks * REPLAY_CHUNK).reshape(chunks, REPLAY_CHUNK, -1)
        empty = Replays(success=jnp.bool_(False), grasp=jnp.full_like(read(start.physics), jnp.nan),
                        reached=jnp.zeros_like(phase(start.physics)))
        (_, _, replay), _ = jax.lax.scan(chunk, (start, jnp.bool_(False), empty), played)
        return replay

    return jax.jit(jax.vmap(one, in_axes=(0, 0, None)))


def replay_failures(replay: Replays) -> dict:
    """How the failed replays of a task with PHASES (lifted, over the goal lifted, ...) ended, as shares of all:
    never lifted, lost on the way (lifted, never over the goal while lifted), lost over the goal (there, and
    still no success)."""
    success, reached = np.asarray(replay.success), np.asarray(replay.reached)
    failed = ~success
    return {"never lifted": float((failed & ~reached[:, 0]).mean()),
            "lost on the way": float((failed & reached[:, 0] & ~reached[:, 1]).mean()),
            "lost over the goal": float((failed & reached[:, 1]).mean())}


def accelerated_replays(task: str, env, num: int, tempos: tuple[float, ...]) -> list[dict]:
    """Success of the demonstrator's ``num`` episodes, the successful ones replayed at each tempo, and (Can,
    Square) how the failed replays ended and the median size of the replays' grasp offsets, successes and
    failures apart (mm; a turn in deg)."""
    module = importlib.import_module(f"envs.{task}")
    cfg = env.cfg
    record = scripted.make_recorder(env, functools.partial(module.demo_plan, env), module.DEMO_MAX_STEPS, 1.0,
                                    getattr(cfg, "demo_noise", (0.0, 0.0)), getattr(cfg, "demo_noise_windows", None))
    keys = jax.random.split(jax.random.PRNGKey(0), num)
    _, actions, recorded, _ = record(keys)
    kept = np.flatnonzero(np.asarray(recorded))
    names = getattr(module, "GRASP_OFFSET", ())
    phases = (lambda env, physics: module.phases(env, env.object_pose(physics)[0])) if hasattr(module, "PHASES") else None
    replay = make_replay(env, module.DEMO_MAX_STEPS, getattr(module, "grasp_offset", None), phases)
    rows = []
    for v in tempos:
        start = time.perf_counter()
        played = replay(keys[kept], actions[kept], jnp.float32(v))
        success, grasp = np.asarray(played.success), np.asarray(played.grasp)
        row = {"task": task, "accel": v, "demos": len(kept), "success_rate": float(success.mean())}
        if phases:
            row["failures"] = replay_failures(played)
        if names:
            row["grasp_offset"] = {group: imitation.offset_sizes(grasp, names, members)
                                   for group, members in (("succeeded", success), ("failed", ~success))}
        rows.append({**row, "seconds": time.perf_counter() - start})
    return rows


def main(argv: list[str] | None = None) -> None:
    platform.enable_compilation_cache()
    args = tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])
    if args.accel and (bad := [task for task in args.task if task not in REPLAYABLE]):
        raise SystemExit(f"error: --accel replays {', '.join(REPLAYABLE)}; not {', '.join(bad)}")
    try:
        configs = {task: task_config(task, args) for task in args.task}
    except InputError as err:
        raise SystemExit(f"error: {err}") from None
    rows = []
    print("| task | speed | demos tried | success rate | mean length | min | max | seconds |")
    print("|---|---|---|---|---|---|---|---|")
    for task, cfg in configs.items():
        module = importlib.import_module(f"envs.{task}")
        for speed in args.speeds:
            start = time.perf_counter()
            try:
                _, stats = module.make_demos(args.num, 0, cfg=cfg, speed=speed, progress=False)
            except RuntimeError as err:  # the demonstrator failed in more than half of the episodes
                print(f"| {task} | {speed:g} | {err} |", flush=True)
                continue
            timestep = cfg.panda.timestep if hasattr(cfg, "panda") else None  # the kitchen keeps its model's
            row = {"task": task, "speed": speed, "timestep": timestep,
                   "max_contact_points": args.max_contact_points, **stats, "seconds": time.perf_counter() - start}
            rows.append(row)
            print(f"| {task} | {speed:g} | {row['tried']} | {row['success_rate']:.3f} | {row['mean_length']:.1f} | "
                  f"{row['min_length']} | {row['max_length']} | {row['seconds']:.0f} |", flush=True)
    if args.accel:
        print("\n| task | tempo | demos replayed | success rate | failed: never lifted / lost on the way / lost over "
              "the goal | the hand off the grasp as it closes (median size, mm; a turn in deg): succeeded / failed | "
              "seconds |\n|---|---|---|---|---|---|---|")
        for task, cfg in configs.items():
            env = type(experiment.load(task).make_env())(cfg)
            for row in accelerated_replays(task, env, args.num, args.accel):
                rows.append(row)
                print(f"| {task} | {row['accel']:g} | {row['demos']} | {row['success_rate']:.3f} | "
                      f"{replay_cells(row)} | {row['seconds']:.0f} |", flush=True)
    if args.out:
        write_json(args.out, rows)


def replay_cells(row: dict) -> str:
    """The failures and grasp offsets cells of a replay row ("n/a" where the task has none)."""
    failures = " / ".join(f"{share:.3f}" for share in row["failures"].values()) if "failures" in row else "n/a"
    if "grasp_offset" not in row:
        return f"{failures} | n/a"
    succeeded, failed = row["grasp_offset"]["succeeded"], row["grasp_offset"]["failed"]
    offsets = ", ".join(f"{name.split()[0]} {succeeded[name]:.1f} / {failed[name]:.1f}" for name in succeeded)
    return f"{failures} | {offsets}"


if __name__ == "__main__":
    main()

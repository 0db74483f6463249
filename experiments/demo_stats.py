"""How the scripted demonstrators do: success rate and demo lengths, at the demo pace and faster.

    python experiments/demo_stats.py --task lift --num 200 --speeds 1 3
    python experiments/demo_stats.py --task square can --num 64 --speeds 1 3 --out runs/demo_stats.json
    python experiments/demo_stats.py --task square --num 64 --speeds 1 1.5 --timestep 0.005   # a physics preset
    python experiments/demo_stats.py --task can --num 64 --speeds 1 2 --demo-noise 0 0        # without DART noise
    python experiments/demo_stats.py --task kitchen --num 64 --speeds 1 2   # success: four subtasks done

Speed 3 plays the same motions three times faster (the gripper keeps its physical closing time): it shows
that the demos are slow on purpose and a x3 speed-up is physically possible.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from typing import Literal

import tyro

import sajax  # noqa: F401  (first: the CPU XLA flag)
from sajax import experiment, platform
from sajax.errors import InputError
from sajax.io import write_json


@dataclasses.dataclass(frozen=True)
class Args:
    task: tuple[Literal["lift", "can", "square", "kitchen"], ...] = ("lift",)
    """the tasks whose demonstrator runs"""
    num: int = 200
    """demos per task and speed"""
    speeds: tuple[float, ...] = (1.0, 3.0)
    """speeds to play the demos at (1: the demo pace)"""
    timestep: float | None = None
    """physics timestep in s (PandaConfig.at_timestep; the Panda tasks only)"""
    max_contact_points: int | None = None
    """MJX's contact cap per condim group"""
    demo_noise: tuple[float, float] | None = None
    """Square and Can: the demonstrator's DART noise stds (m, rad) instead of the task config's (0 0: none)"""
    out: str | None = None
    """a JSON file for the rows"""


def task_config(task: str, args: Args):
    """The env config the demonstrator of ``task`` runs in: the experiment's, with ``args``' physics options
    (the experiments' own --timestep / --max-contact-points) and DART noise."""
    cfg = experiment.with_physics(experiment.load(task), args.timestep, args.max_contact_points).make_env().cfg
    if args.demo_noise is not None:
        if not hasattr(cfg, "demo_noise"):
            raise InputError(f"--demo-noise is for the tasks whose demonstrator has DART noise (square, can), not {task}")
        cfg = dataclasses.replace(cfg, demo_noise=tuple(args.demo_noise))
    return cfg


def main(argv: list[str] | None = None) -> None:
    platform.enable_compilation_cache()
    args = tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])
    rows = []
    print("| task | speed | demos tried | success rate | mean length | min | max | seconds |")
    print("|---|---|---|---|---|---|---|---|")
    for task in args.task:
        module = importlib.import_module(f"envs.{task}")
        try:
            cfg = task_config(task, args)
        except InputError as err:
            raise SystemExit(f"error: {err}") from None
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
    if args.out:
        write_json(args.out, rows)


if __name__ == "__main__":
    main()

"""The command line of every experiment file: ``python experiments/square_dppo.py --seeds 4`` is
``cli.main(experiment.load("square"))``."""

from __future__ import annotations

import os
from typing import Sequence

from sajax import pipeline, platform
from sajax.errors import InputError
from sajax.experiment import Experiment
from sajax.runconfig import Args, demo_file, demos, resolve, resumed_args


def make_demo_file(experiment: Experiment, args: Args) -> dict:
    """``--demos-only``: the demo file ``args``' run would read, made if missing; its path and number of demos."""
    experiment, args = resolve(experiment, args)
    env = experiment.make_env()
    return {"demo_file": demo_file(experiment, args, env), "demos": len(demos(experiment, args, env))}


def main(experiment: Experiment, argv: Sequence[str] | None = None) -> dict:
    """Parses ``Args`` with tyro and runs the experiment; returns the run's results (``--demos-only``: the demo
    file's path and its number of demos)."""
    import tyro

    platform.enable_compilation_cache()
    try:
        args = tyro.cli(Args, args=argv, description=f"SpeedAug / DPPO on {experiment.name}")
        if args.demos_only:
            made = make_demo_file(experiment, args)
            print(f"{made['demos']} demos in {made['demo_file']}")
            return made
        resume = bool(args.resume)
        if resume:
            args = resumed_args(args)
        results = pipeline.run(experiment, args, resume=resume)
    except InputError as err:  # bad input: one line, no traceback
        raise SystemExit(f"error: {err}") from None
    print(open(os.path.join(args.out, "summary.md")).read())
    print(f"outputs in {args.out}: results.json log.csv curves.png summary.md config.json")
    return results

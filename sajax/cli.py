"""The command line of every experiment file: ``python experiments/square_dppo.py --seeds 4`` is
``cli.main(experiment.load("square"))``. It parses ``Args``, resolves them with the experiment into one
``RunConfig`` (or reads the run's config.json for ``--resume``) and hands that to the pipeline."""

from __future__ import annotations

import os
from typing import Sequence

from sajax import pipeline, platform, runconfig
from sajax.errors import InputError
from sajax.experiment import Experiment
from sajax.runconfig import Args


def make_demo_file(experiment: Experiment, args: Args) -> dict:
    """``--demos-only``: the demo file ``args``' run would read, made if missing; its path and number of demos."""
    config = runconfig.resolve(experiment, args)
    return {"demo_file": config.demo_file, "demos": len(runconfig.demos(experiment, config, config.make_env()))}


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
        if args.resume:
            config = runconfig.resumed(args)
            if config.task != experiment.name:
                raise InputError(f"{args.resume} is a {config.task} run: resume it with that task's experiment file")
        else:
            config = runconfig.resolve(experiment, args)
        results = pipeline.run(experiment, config, resume=bool(args.resume))
    except InputError as err:  # bad input: one line, no traceback
        raise SystemExit(f"error: {err}") from None
    print(open(os.path.join(config.out, "summary.md")).read())
    print(f"outputs in {config.out}: results.json log.csv curves.png summary.md config.json")
    return results

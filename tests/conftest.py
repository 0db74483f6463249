"""Shared test helpers."""

import os

import sajax  # noqa: F401  (the CPU XLA flag, before anything starts JAX)
from sajax import pipeline

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def experiment_task(name: str) -> pipeline.Task:
    """An experiment's Task, loaded from experiments/<name>_dppo.py (not an installed module)."""
    return pipeline.load_task(os.path.join(ROOT, "experiments", f"{name}_dppo.py"))


def maze_task() -> pipeline.Task:
    return experiment_task("maze")

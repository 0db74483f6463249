"""Shared test helpers."""

import importlib.util
import os

import sajax  # noqa: F401  (the CPU XLA flag, before anything starts JAX)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def maze_task():
    """The maze experiment's Task, loaded from experiments/maze_dppo.py (not an installed module)."""
    spec = importlib.util.spec_from_file_location("maze_dppo", os.path.join(ROOT, "experiments", "maze_dppo.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.TASK

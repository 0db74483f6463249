"""Shared test helpers."""

import os

import sajax  # noqa: F401  (the CPU XLA flag, before anything starts JAX)
from sajax import pipeline

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def script(relative_path: str):
    """A script of the repository as a module, e.g. script("experiments/report.py")."""
    return pipeline.load_script(os.path.join(ROOT, relative_path))


def experiment_task(name: str) -> pipeline.Task:
    """An experiment's Task, loaded from experiments/<name>_dppo.py (not an installed module)."""
    return pipeline.load_task(os.path.join(ROOT, "experiments", f"{name}_dppo.py"))


def maze_task() -> pipeline.Task:
    return experiment_task("maze")


def success_with_object_at(env, states):
    """A jitted ``f(xyz) -> (N,) bool``: a Panda task's success with its object moved (upright) to xyz in every state."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    @jax.jit
    def success(xyz):
        def one(physics):
            physics = env.with_object_pose(physics, jnp.asarray(xyz, jnp.float32), jnp.array([1.0, 0.0, 0.0, 0.0]))
            return env.success(physics.replace(data=mjx.kinematics(env.robot.model, physics.data)))

        return jax.vmap(one)(states.physics)

    return success

"""Shared test helpers."""

import os

# Compiling dominates the suite on the CPU: without LLVM's expensive passes `python experiments/square_dppo.py
# --seeds 1 --smoke` (fresh compilation cache) takes 5 min 10 s instead of 6 min 34 s, its demos included
# (2-core CPU beside another job, 2026-12-21); set before anything starts JAX, so that the tests' subprocesses
# inherit it
os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_llvm_disable_expensive_passes=true".strip()

import jax.numpy as jnp  # noqa: E402

import sajax  # noqa: F401, E402  (the CPU XLA flag, before anything starts JAX)
from envs import maze, rotations, scripted  # noqa: E402
from envs.core import State  # noqa: E402
from sajax import platform  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
platform.enable_compilation_cache()  # the tests' many processes share compiled programs (SAJAX_COMPILE_CACHE)

# The files that take longest on a fresh clone on the 2-core CPU, longest first: Square's pipeline (its three
# 25-substep programs compile for minutes), the rest of Square, the pipeline, the notebook, Can, Lift, ...
# make test's two workers take whole files in collection order (--no-loadscope-reorder), so the long ones
# start early and the short ones fill in at the end; ordered by test count, xdist left Square until late and
# one worker idle meanwhile.
LONGEST_FIRST = ("test_square_pipeline.py", "test_square.py", "test_pipeline.py", "test_notebook.py", "test_can.py",
                 "test_lift.py", "test_backends.py", "test_sharding.py", "test_baselines.py", "test_reliability.py",
                 "test_benchmarks.py")


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file's tests keep their order


class BreaksPastX(maze.Maze):
    """A maze whose physics turns NaN once the robot passes x = 1: an injected divergence."""

    def step(self, state, action):
        stepped = super().step(state, action)
        broken = stepped.physics[0] > 1.0
        return stepped.replace(physics=jnp.where(broken, jnp.nan, stepped.physics),
                               obs=jnp.where(broken, jnp.nan, stepped.obs))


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


class EchoEnv:
    """A stand-in env whose observation is the action it last executed: what make_recorder executes, made visible."""

    observation_size, action_size, time_limit = 7, 7, 50

    def reset(self, key):
        zero = jnp.float32(0.0)
        return State(physics=None, obs=jnp.zeros(7), reward=zero, done=jnp.bool_(False), truncated=jnp.bool_(False),
                     steps=jnp.int32(0), key=key, metrics={})

    def step(self, state, action):
        return state.replace(obs=action, steps=state.steps + 1)


def echo_plan(key, state, speed):
    """From home, 0.1 m along x and a 60 deg turn about z over 20 steps."""
    home = jnp.asarray([0.0, 1.0, 0.0, 0.0])  # pointing down
    turned = rotations.quat_mul(rotations.yaw_quat(jnp.pi / 3), home)
    return scripted.Plan(pos=jnp.asarray([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0]]), quat=jnp.stack([home, turned]),
                         grip=jnp.asarray([-1.0, -1.0]), arrive=jnp.asarray([0.0, 20.0]))

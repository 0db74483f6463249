"""Spreading lanes (methods x seeds) and envs over the devices of a host with jax.sharding.

Shapes:
    S   lanes, sharded along the mesh axis "seed"
    N   envs of a lane, sharded along the mesh axis "env"

A Mesh of shape (seed_shards, devices // seed_shards). Every leaf of a fine-tuning state has the lane
axis first; env-state leaves have the env axis second. ``jax.jit`` with these shardings lets XLA's SPMD
partitioner place the work: rollouts stay on the device that holds their envs, and each minibatch's
loss, a mean over pairs drawn from all envs, is reduced across the "env" axis, so the gradient every
device applies is the average over the whole batch. One device is the same program on a 1 x 1 mesh.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from sajax.errors import InputError

SEED, ENV = "seed", "env"


def make_mesh(num_devices: int | None = None, seed_shards: int = 1) -> Mesh:
    """A ("seed", "env") mesh over the first ``num_devices`` devices (all by default)."""
    devices = jax.devices()
    num_devices = num_devices or len(devices)
    if not 1 <= num_devices <= len(devices):
        raise InputError(f"asked for {num_devices} devices, {len(devices)} are available")
    if num_devices % seed_shards:
        raise InputError(f"seed_shards {seed_shards} must divide the {num_devices} devices")
    grid = np.asarray(devices[:num_devices]).reshape(seed_shards, num_devices // seed_shards)
    return Mesh(grid, (SEED, ENV))


def check_divisible(mesh: Mesh, lanes: int, num_envs: int) -> None:
    if lanes % mesh.shape[SEED]:
        raise InputError(f"{lanes} lanes (methods x seeds) cannot be split over {mesh.shape[SEED]} seed shards")
    if num_envs % mesh.shape[ENV]:
        raise InputError(f"--num-envs {num_envs} must be divisible by the {mesh.shape[ENV]} devices of the env axis")


def lane_sharding(mesh: Mesh) -> NamedSharding:
    """A leaf split along its leading lane axis; as a jit ``out_shardings`` prefix it covers a whole subtree, so
    the output's structure need not be traced first (for a robot task's DPPO iteration a 20-s trace on CPU)."""
    return NamedSharding(mesh, P(SEED))


def lane_shardings(tree: Any, mesh: Mesh) -> Any:
    """Every leaf split along its leading lane axis."""
    return jax.tree.map(lambda x: lane_sharding(mesh), tree)


def lane_program(step: Callable, shardings: Any, mesh: Mesh) -> Callable:
    """One lane's ``step(state) -> (state, metrics)`` vmapped over the lanes and jitted as both host loops
    (pre-training, fine-tuning) run it: the state in and out with ``shardings``, the metrics split along the
    lanes, and the state donated, so that each call updates it in place."""
    return jax.jit(jax.vmap(step), in_shardings=(shardings,), out_shardings=(shardings, lane_sharding(mesh)),
                   donate_argnums=0)


def finetune_shardings(state: Any, mesh: Mesh) -> Any:
    """Lane axis on "seed" everywhere; the env axis of ``state.env_state`` on "env"."""
    shardings = lane_shardings(state, mesh)
    return shardings.replace(env_state=jax.tree.map(lambda x: NamedSharding(mesh, P(SEED, ENV)), state.env_state))

"""Run by tests/test_sharding.py in a process with 4 forced CPU devices: prints final params per mesh."""

import json
import sys

import jax
import numpy as np

import sajax  # noqa: F401
from envs import maze
from sajax import data, dppo, sharding
from sajax.policy import PolicySpec

SPEC = PolicySpec(obs_dim=2, action_dim=2, horizon=4, exec_horizon=2, denoiser="mlp", mlp_hidden=(32, 32))


def run(num_devices: int, seed_shards: int) -> list[float]:
    ds = data.ChunkDataset.from_demos(maze.make_demos(3, progress=False))
    cfg = dppo.DPPOConfig(num_envs=8, steps_per_iter=4, minibatch_size=64, epochs=2, actor_lr=1e-3)
    init, iterate = dppo.make_finetune(cfg, SPEC, maze.Maze(), ds.normalisers)
    keys = jax.random.split(jax.random.key(0), 2)
    state = jax.vmap(init)(keys, jax.vmap(SPEC.init)(keys))
    mesh = sharding.make_mesh(num_devices, seed_shards)
    shardings = sharding.finetune_shardings(state, mesh)
    state = jax.device_put(state, shardings)
    step = jax.jit(jax.vmap(iterate), in_shardings=(shardings,))
    for _ in range(2):
        state, metrics = step(state)
    placed = {d.id for d in state.env_state.obs.sharding.device_set}
    leaves = jax.tree.leaves(state.params)
    return {"devices": len(placed), "params": [float(np.asarray(x).sum()) for x in leaves],
            "env_steps": np.asarray(state.env_steps).tolist()}


if __name__ == "__main__":
    print(json.dumps({f"{n}x{s}": run(n, s) for n, s in [(1, 1), (4, 1), (4, 2), (2, 2)]}))
    sys.stdout.flush()

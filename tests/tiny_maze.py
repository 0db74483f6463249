"""A tiny maze experiment (32-unit MLP, 100 pre-training steps, 8 envs) run through the experiments' command line:
``python tests/tiny_maze.py --iterations 4 --out DIR`` in a process of its own, so that tests can kill it."""

import dataclasses
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from conftest import maze_task  # noqa: E402

from sajax import dppo, pipeline, pretrain  # noqa: E402
from sajax.policy import PolicySpec  # noqa: E402

SPEC = PolicySpec(obs_dim=2, action_dim=2, horizon=4, exec_horizon=2, denoiser="mlp", mlp_hidden=(32, 32))


def tiny_task() -> pipeline.Task:
    return dataclasses.replace(maze_task(), policy=SPEC,
                               pretrain=pretrain.PretrainConfig(steps=100, steps_per_call=50, batch_size=32),
                               dppo=dppo.DPPOConfig(num_envs=8, steps_per_iter=4, minibatch_size=64, epochs=2))


if __name__ == "__main__":
    pipeline.main(tiny_task())

"""A tiny maze experiment (32-unit MLP, 100 pre-training steps, 8 envs) run through the experiments' command line:
``python tests/tiny_maze.py --iterations 4 --out DIR`` in a process of its own, so that tests can kill it."""

import dataclasses

import sajax  # noqa: F401  (first: the CPU XLA flag)
from sajax import cli, dppo, experiment, pretrain
from sajax.policy import PolicySpec

SPEC = PolicySpec(obs_dim=2, action_dim=2, horizon=4, exec_horizon=2, denoiser="mlp", mlp_hidden=(32, 32))


def tiny_task() -> experiment.Experiment:
    return dataclasses.replace(experiment.load("maze"), policy=SPEC,
                               pretrain=pretrain.PretrainConfig(steps=100, steps_per_call=50, batch_size=32),
                               dppo=dppo.DPPOConfig(num_envs=8, steps_per_iter=4, minibatch_size=64, epochs=2))


if __name__ == "__main__":
    cli.main(tiny_task())

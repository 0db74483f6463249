"""SpeedAug vs No-Accel (and Accel, DemoSpeedup, SpeedTuning) on the 2-D point maze: demos -> pre-training -> DPPO -> evaluation.

    python experiments/maze_dppo.py                                  # SpeedAug vs No-Accel, 3 seeds each
    python experiments/maze_dppo.py --method accel --v 2 --seeds 4
    python experiments/maze_dppo.py --method speedaug noaccel accel demospeedup speedtuning --v 3
    python experiments/maze_dppo.py --method speedaug --vmax 4 --out runs/maze_vmax4
    python experiments/maze_dppo.py --algo parl --policy flow --seeds 2 --out runs/maze_parl_flow

Outputs under --out: results.json, log.csv, curves.png, summary.md, config.json.
"""

from __future__ import annotations

import numpy as np

import sajax  # noqa: F401  (first: applies the CPU XLA fix before JAX starts)
from envs import maze
from sajax import cli, dppo, parl, pretrain
from sajax.baselines.demospeedup import DemoSpeedupConfig
from sajax.baselines.speedtuning import SpeedTuningConfig
from sajax.experiment import Experiment
from sajax.policy import PolicySpec

EXPERIMENT = Experiment(
    name="maze",
    make_env=maze.Maze,
    make_demos=lambda env, num, seed, progress: maze.make_demos(num, seed, env.cfg, progress=progress),
    obs_keys=("robot_pos",),
    obs_splits=(2,),
    # The paper's maze horizons (prediction 4, execution 2). An MLP denoiser keeps the CPU run short.
    policy=PolicySpec(obs_dim=2, action_dim=2, horizon=4, exec_horizon=2, denoiser="mlp"),
    # lr 1e-3 (paper: 1e-4) because the CPU budget allows only ~3k steps; 1e-4 left first actions 2x less precise.
    pretrain=pretrain.PretrainConfig(steps=3000, lr=1e-3, lr_final=1e-4),
    # The paper's maze iteration: 900 env steps (50 envs x 9 chunks x 2 actions), minibatch 450.
    dppo=dppo.DPPOConfig(num_envs=50, steps_per_iter=9, minibatch_size=450, actor_lr=1e-4),
    # --algo parl: the same 900 env steps per iteration, CPU-sized: with the paper's critic (Q [1024]^3, UTD 8)
    # one lane's iteration takes minutes on 2 cores, with Q [256, 256] at UTD 1 and policy batch 256 (paper:
    # 1024) about 16 s; policy lr 1e-4 (paper: 1e-5) as DPPO's actor here
    parl=parl.PARLConfig(num_envs=50, steps_per_iter=9, q_hidden=(256, 256), critic_utd=1, policy_batch=256,
                         policy_lr=1e-4),
    goals=((0.95, 1.5), (0.95, 2.0), (0.95, 2.5)),
    demospeedup=DemoSpeedupConfig(min_cluster_size=3),  # the paper's maze setting
    # SpeedTuning: prediction horizon 6 (paper), 1-step backup (paper: Maze), 900 env steps per iteration.
    speedtuning=SpeedTuningConfig(num_envs=50, steps_per_iter=9, backup_steps=1, decay_iters=100),
    speedtuning_horizon=6,
    num_demos=100,
    demo_path_length=lambda demo: float(np.linalg.norm(demo["actions"] - demo["obs"], axis=1).sum()),
)

if __name__ == "__main__":
    cli.main(EXPERIMENT)

"""SpeedAug vs No-Accel (and Accel, DemoSpeedup, SpeedTuning) on robosuite's Lift in MJX: demos -> pre-training -> DPPO.

    python experiments/lift_dppo.py                                   # SpeedAug vs No-Accel, 3 seeds each (GPU)
    python experiments/lift_dppo.py --method speedaug noaccel --seeds 4 --iterations 40 --out runs/lift
    python experiments/lift_dppo.py --demo-file my_robomimic_lift.hdf5   # your own demos (absolute actions)

The first run writes 200 scripted demos to runs/demos/lift_<fingerprint>.hdf5 (envs/lift.py: demo_plan).
Outputs under --out: results.json, log.csv, curves.png, summary.md, config.json.
"""

from __future__ import annotations

import sajax  # noqa: F401  (first: applies the CPU XLA fix before JAX starts)
from envs import lift, panda
from sajax import cli, dppo, pretrain
from sajax.baselines.speedtuning import SpeedTuningConfig
from sajax.experiment import Experiment
from sajax.policy import PolicySpec

EXPERIMENT = Experiment(
    name="lift",
    make_env=lift.Lift,
    make_demos=lambda env, num, seed, progress: lift.make_demos(num, seed, cfg=env.cfg, progress=progress)[0],
    obs_keys=panda.OBS_KEYS,
    obs_splits=lift.OBS_SPLITS,
    # The paper's horizons (prediction 16, execution 8). An MLP denoiser, as DPPO's own robomimic configs use,
    # keeps pre-training and the 20-step denoising of thousands of envs cheap; --denoiser unet gives the paper's U-Net.
    policy=PolicySpec(obs_dim=19, action_dim=7, horizon=16, exec_horizon=8, denoiser="mlp", mlp_hidden=(512, 512, 512)),
    # lr 3e-4 (paper: 1e-4) for a 10K-step budget
    pretrain=pretrain.PretrainConfig(steps=10_000, lr=3e-4, lr_final=1e-5),
    # Thousands of envs instead of the paper's 40: 1024 envs x 4 chunks x 8 actions = 32K env steps per iteration;
    # minibatch 1024 pairs gives 400 gradient steps per iteration (the paper: 7680 env steps / batch 480).
    dppo=dppo.DPPOConfig(num_envs=1024, steps_per_iter=4, minibatch_size=1024, actor_lr=1e-5),
    goals=((0.99, 1.5), (0.99, 2.0), (0.99, 2.5)),
    paper=(("noaccel", 0.99, 2.0, 3.6e6, 5.5e3), ("speedaug", 0.99, 2.0, 0.7e6, 1.4e3), ("accel(2)", 0.99, 2.0, 2.1e6, 3.4e3),
           ("accel(3)", 0.99, 2.0, 0.9e6, 3.1e3), ("speedtuning", 0.99, 2.0, None, None), ("demospeedup", 0.99, 2.0, 3.9e6, 5.8e3)),
    speedtuning=SpeedTuningConfig(backup_steps=1),  # the paper's for Lift (3 for the other manipulation tasks)
    iterations=120,  # 3.9M env steps: the paper's No-Accel needs 3.6M for (0.99, x2), its SpeedAug 0.7M
)

if __name__ == "__main__":
    cli.main(EXPERIMENT)

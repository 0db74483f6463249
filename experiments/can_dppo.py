"""SpeedAug vs No-Accel (and Accel, DemoSpeedup, SpeedTuning) on robosuite's Can (pick and place) in MJX.

    python experiments/can_dppo.py --seeds 4                       # the whole experiment on one GPU
    python experiments/can_dppo.py --seeds 1 --smoke --out runs/can_smoke   # CPU-sized check
    python experiments/can_dppo.py --denoiser unet                 # the paper's U-Net ([40, 80] channels)

The first run writes 200 scripted demos to runs/demos/can_<fingerprint>.hdf5 (envs/can.py: demo_plan,
executed with DART noise up to the grasp, CanConfig.demo_noise, and holding above the can before the
descent, CanConfig.demo_hover; --env demo_hover=0,0 drops the hold).
Outputs under --out: results.json, log.csv, curves.png, summary.md, config.json.
"""

from __future__ import annotations

import sajax  # noqa: F401  (first: applies the CPU XLA fix before JAX starts)
from envs import can, panda
from sajax import cli, dppo, pretrain
from sajax.experiment import Experiment
from sajax.policy import PolicySpec

EXPERIMENT = Experiment(
    name="can",
    make_env=can.Can,
    make_demos=lambda env, num, seed, progress: can.make_demos(num, seed, cfg=env.cfg, progress=progress)[0],
    obs_keys=panda.OBS_KEYS,
    obs_splits=can.OBS_SPLITS,
    # The paper's horizons; an MLP denoiser with an obs encoder, as in DPPO's robomimic configs (--denoiser unet:
    # the paper's U-Net). With the encoder, the demos' DART noise and their hold above the can, No-Accel's
    # pre-trained policies succeed in 0.953 of their rollouts, SpeedAug's in 0.961 (4 seeds x 400 rollouts;
    # docs/RESULTS.md).
    policy=PolicySpec(obs_dim=23, action_dim=7, horizon=16, exec_horizon=8, denoiser="mlp", mlp_hidden=(512, 512, 512),
                      mlp_obs_dims=(512, 64)),
    pretrain=pretrain.PretrainConfig(steps=100_000, lr=3e-4, lr_final=1e-5),
    # 1024 envs x 6 chunks x 8 actions = 49K env steps per iteration (the paper: 23040 / batch 1440).
    dppo=dppo.DPPOConfig(num_envs=1024, steps_per_iter=6, minibatch_size=2048, actor_lr=1e-5),
    goals=((0.99, 2.0), (0.99, 3.0)),
    paper=(("noaccel", 0.99, 2.0, 6.1e6, 5.8e3), ("speedaug", 0.99, 2.0, 2.6e6, 3.6e3), ("accel(2)", 0.99, 2.0, 3.7e6, 5.0e3),
           ("accel(3)", 0.99, 2.0, 2.1e6, 5.6e3), ("speedtuning", 0.99, 2.0, None, None), ("demospeedup", 0.99, 2.0, 4.2e6, 5.6e3),
           ("noaccel", 0.99, 3.0, None, None), ("speedaug", 0.99, 3.0, 10e6, 14e3), ("accel(2)", 0.99, 3.0, None, None),
           ("accel(3)", 0.99, 3.0, 18e6, 28e3), ("speedtuning", 0.99, 3.0, None, None), ("demospeedup", 0.99, 3.0, None, None)),
    iterations=130,  # 6.4M env steps: the paper's No-Accel needs 6.1M for (0.99, x2), its SpeedAug 2.6M
)

if __name__ == "__main__":
    cli.main(EXPERIMENT)

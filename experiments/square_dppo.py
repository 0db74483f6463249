"""SpeedAug vs No-Accel (and Accel, DemoSpeedup, SpeedTuning) on robosuite's Square (nut assembly) in MJX.

    python experiments/square_dppo.py --seeds 4                       # the whole experiment on one GPU
    python experiments/square_dppo.py --seeds 1 --smoke --out runs/square_smoke   # CPU-sized check
    python experiments/square_dppo.py --denoiser unet                 # the paper's U-Net ([64, 128] channels)

The first run writes 200 scripted demos to runs/demos/square_<fingerprint>.hdf5 (envs/square.py: demo_plan,
executed with DART noise up to the grasp: SquareConfig.demo_noise).
Outputs under --out: results.json, log.csv, curves.png, summary.md, config.json.
"""

from __future__ import annotations

import sajax  # noqa: F401  (first: applies the CPU XLA fix before JAX starts)
from envs import panda, square
from sajax import cli, dppo, pretrain
from sajax.experiment import Experiment
from sajax.policy import PolicySpec

EXPERIMENT = Experiment(
    name="square",
    make_env=square.Square,
    make_demos=lambda env, num, seed, progress: square.make_demos(num, seed, cfg=env.cfg, progress=progress)[0],
    demonstrator_version=square.DEMONSTRATOR_VERSION,
    obs_keys=panda.OBS_KEYS,
    obs_splits=square.OBS_SPLITS,
    # The paper's horizons; an MLP denoiser with an obs encoder, as in DPPO's robomimic configs (--denoiser unet:
    # the paper's U-Net). The encoder sharpens the grasp's first decision: with the demos' DART noise and hold over
    # the peg, No-Accel's pre-trained policies succeed in 0.899 of their rollouts after 100K steps (0.350 without
    # the encoder) and SpeedAug's in 0.836; 300K steps (about 2,300 epochs of the demos' 34K frames) raise them to
    # 0.960 and 0.918, SpeedAug 1.6x faster (4 seeds x 400 rollouts each; docs/RESULTS.md).
    policy=PolicySpec(obs_dim=23, action_dim=7, horizon=16, exec_horizon=8, denoiser="mlp", mlp_hidden=(512, 512, 512),
                      mlp_obs_dims=(512, 64), channels=(64, 128)),
    pretrain=pretrain.PretrainConfig(steps=300_000, lr=3e-4, lr_final=1e-5),
    # 1024 envs x 8 chunks x 8 actions = 64K env steps per iteration (the paper: 61440 / batch 3840).
    dppo=dppo.DPPOConfig(num_envs=1024, steps_per_iter=8, minibatch_size=2048, actor_lr=1e-5),
    goals=((0.97, 1.5), (0.97, 2.0), (0.97, 2.5)),
    paper=(("noaccel", 0.97, 2.0, 19e6, 22e3), ("speedaug", 0.97, 2.0, 9.3e6, 16e3), ("accel(2)", 0.97, 2.0, 10.9e6, 19e3),
           ("accel(3)", 0.97, 2.0, 31e6, 79e3), ("speedtuning", 0.97, 2.0, None, None), ("demospeedup", 0.97, 2.0, 12e6, 23e3),
           ("noaccel", 0.97, 2.5, 46e6, 56e3), ("speedaug", 0.97, 2.5, 16e6, 24e3), ("accel(2)", 0.97, 2.5, 25e6, 37e3),
           ("accel(3)", 0.97, 2.5, 31e6, 79e3), ("speedtuning", 0.97, 2.5, None, None), ("demospeedup", 0.97, 2.5, 31e6, 48e3)),
    iterations=300,  # 19.7M env steps: the paper's No-Accel needs 19M for (0.97, x2), its SpeedAug 9.3M
)

if __name__ == "__main__":
    cli.main(EXPERIMENT)

"""SpeedAug vs No-Accel (and Accel, DemoSpeedup, SpeedTuning) on D4RL's Franka Kitchen in MJX: four of seven
subtasks, joint-position control, a reward for each subtask completed.

    python experiments/kitchen_dppo.py --seeds 4                        # the whole experiment on one GPU
    python experiments/kitchen_dppo.py --seeds 1 --smoke --out runs/kitchen_smoke   # CPU-sized check

The first run writes 556 scripted demos (the paper's count) to runs/demos/kitchen_<fingerprint>.hdf5 (envs/kitchen.py:
demo_plan, four subtasks each in a random order). Success is four subtasks done; results.json, log.csv, curves.png
and summary.md also give the subtasks completed per episode. Outputs under --out: those and config.json.
"""

from __future__ import annotations

import sajax  # noqa: F401  (first: applies the CPU XLA fix before JAX starts)
from envs import kitchen
from sajax import cli, dppo, pretrain
from sajax.baselines.demospeedup import DemoSpeedupConfig
from sajax.baselines.speedtuning import SpeedTuningConfig
from sajax.experiment import Experiment
from sajax.policy import PolicySpec

EXPERIMENT = Experiment(
    name="kitchen",
    make_env=kitchen.Kitchen,
    make_demos=lambda env, num, seed, progress: kitchen.make_demos(num, seed, cfg=env.cfg, progress=progress)[0],
    demonstrator_version=kitchen.DEMONSTRATOR_VERSION,
    obs_keys=kitchen.OBS_KEYS,
    obs_splits=kitchen.OBS_SPLITS,
    num_demos=556,
    # The paper's horizons; an MLP denoiser as on the robosuite tasks (--denoiser unet: the paper's U-Net).
    policy=PolicySpec(obs_dim=39, action_dim=9, horizon=16, exec_horizon=8, denoiser="mlp", mlp_hidden=(512, 512, 512)),
    pretrain=pretrain.PretrainConfig(steps=100_000, lr=3e-4, lr_final=1e-5),
    # 1024 envs x 4 chunks x 8 actions = 33K env steps per iteration (the paper: 22400 / batch 1400).
    dppo=dppo.DPPOConfig(num_envs=1024, steps_per_iter=4, minibatch_size=2048, actor_lr=1e-5),
    # the paper's Kitchen goal (its Table 1 gives env steps only)
    goals=((0.99, 1.5),),
    paper=(("noaccel", 0.99, 1.5, 28e6, None), ("speedaug", 0.99, 1.5, 13e6, None), ("accel(2)", 0.99, 1.5, 22e6, None),
           ("accel(3)", 0.99, 1.5, None, None), ("speedtuning", 0.99, 1.5, None, None), ("demospeedup", 0.99, 1.5, 20e6, None)),
    speedtuning=SpeedTuningConfig(tempos=(1.0, 2.0, 3.0)),  # the paper's Kitchen tempos
    demospeedup=DemoSpeedupConfig(v_low=1.0, v_high=3.0),  # and its (v_low, v_high)
    iterations=900,  # 29.5M env steps: the paper's No-Accel needs 28M for (0.99, x1.5), its SpeedAug 13M
    # --smoke: one subtask succeeds, within a time limit the demonstrator's first subtask fits in (its plans reach
    # and do one in up to about 130 steps; with 90, 5 of 12 episodes succeeded)
    smoke_env=(("time_limit", 160), ("subtasks_to_succeed", 1)),
)

if __name__ == "__main__":
    cli.main(EXPERIMENT)

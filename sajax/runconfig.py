"""A run's configuration: the command-line ``Args`` shared by every experiment file, resolved against the
experiment (``resolve``: physics, --impl auto, --smoke sizes, the loop lengths), and read back from a run
directory's config.json for ``--resume``."""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Any, Literal

import jax

from envs.core import Env
from sajax import dppo
from sajax.errors import InputError
from sajax.experiment import Experiment, default_demo_file, has_robot, load_or_make_demos, smoke_sized, with_physics
from sajax.policy import PolicySpec

Method = Literal["speedaug", "noaccel", "accel", "demospeedup", "speedtuning"]

EVAL_EVERY = 10  # iterations between evaluations where --eval-every is not given


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line arguments shared by every experiment file (the experiment's defaults where unset)."""

    method: tuple[Method, ...] = ("speedaug", "noaccel")
    """methods to run (vmapped side by side; speedtuning after the others): speedaug, noaccel, accel, demospeedup,
    speedtuning"""
    vmax: float = 3.0
    """SpeedAug's maximum tempo: v ~ U(1, vmax)"""
    v: float = 2.0
    """Accel's constant tempo"""
    seeds: int = 3
    """seeds per method, vmapped in one process"""
    num_envs: int | None = None
    """parallel envs per seed during fine-tuning (the experiment's if unset)"""
    iterations: int | None = None
    """DPPO iterations (the experiment's if unset: enough env steps for the paper's No-Accel to reach the task's goal)"""
    eval_every: int | None = None
    """iterations between evaluations (10 if unset; a resumed run keeps its own)"""
    eval_episodes: int = 400
    """rollouts per evaluation"""
    pretrain_steps: int | None = None
    """gradient steps of pre-training (the experiment's if unset)"""
    denoiser: Literal["unet", "mlp"] | None = None
    """noise predictor: the paper's ConditionalUnet1D or an MLP (the experiment's if unset)"""
    demos: int | None = None
    """demonstrations to generate when the demo file is missing (the experiment's if unset)"""
    demo_file: str | None = None
    """your robomimic-layout HDF5 file; by default runs/demos/<task>_<fingerprint of the env config>.hdf5,
    generated when missing"""
    timestep: float | None = None
    """robot tasks: the physics timestep in s (default robosuite's 0.002; it must divide the 0.05 s control
    step, which stays); a coarser one is faster; its demos are made under it (their own demo file)"""
    max_contact_points: int | None = None
    """robot tasks: cap MJX-JAX's contacts per condim group (exact while no more touch at once; Square: 32; Warp
    keeps every contact, so not with --impl warp)"""
    impl: Literal["auto", "jax", "warp"] = "auto"
    """robot tasks: the MJX implementation that steps the physics; warp: MuJoCo Warp (NVIDIA GPUs, one device;
    pip install -e ".[warp]"), the same physics as jax to float precision; auto: warp where it imports on an
    NVIDIA GPU (and no --max-contact-points asks for MJX-JAX's cap), jax otherwise"""
    out: str = "runs/experiment"
    """output directory: results.json, log.csv, curves.png, summary.md, config.json"""
    progress: bool = True
    """progress bars"""
    devices: int | None = None
    """devices to spread lanes and envs over (all visible devices by default)"""
    seed_shards: int = 1
    """how many of those devices split the lanes (the rest split the envs of each lane)"""
    smoke: bool = False
    """a CPU-sized run that checks the pipeline end to end: tiny MLP, 100 pre-training steps, 4 envs, 40-step
    episodes, 4 demos, 2 iterations, 4 rollouts per evaluation (overrides those flags)"""
    resume: str | None = None
    """continue the run in this directory from its latest checkpoint, with its saved settings
    (only --iterations, --eval-every and --no-progress may change)"""
    demos_only: bool = False
    """make the demo file this run would read (if missing) and stop: e.g. on a CPU, to carry it to a GPU host"""

    def validate(self) -> None:
        """Raises InputError on values no run can use (called by ``run``, so the CLI reports one line)."""
        checks = [(self.vmax >= 1.0, f"--vmax must be >= 1 (1 = no acceleration), got {self.vmax}"),
                  (self.v >= 1.0, f"--v must be >= 1, got {self.v}"),
                  (self.seeds >= 1, f"--seeds must be >= 1, got {self.seeds}"),
                  (all(n is None or n >= 1 for n in (self.iterations, self.eval_every)),
                   "--iterations and --eval-every must be >= 1"),
                  (self.eval_episodes >= 1, "--eval-episodes must be >= 1"),
                  (self.timestep is None or self.timestep > 0, f"--timestep must be > 0, got {self.timestep}"),
                  (len(set(self.method)) == len(self.method) and self.method, "--method: give each method once")]
        for ok, message in checks:
            if not ok:
                raise InputError(message)


def most_envs_per_call(experiment: Experiment, args: Args) -> int:
    """An upper bound on the envs one vmapped call steps (MuJoCo Warp allocates contact slots for all of them
    at once): every lane's training envs or evaluation rollouts, or the demonstrator's batch."""
    training = max(args.num_envs or experiment.dppo.num_envs, args.eval_episodes)
    return max(lane_count(args) * training, 2 * (args.demos or experiment.num_demos))


def lane_count(args: Args) -> int:
    """Every lane of the run: the DPPO phase's and SpeedTuning's."""
    return len(dppo_lanes(args)) + ("speedtuning" in args.method) * args.seeds


def dppo_lanes(args: Args) -> list[tuple[str, int]]:
    """The (method, seed) lanes of the DPPO phase, in the order they are vmapped (SpeedTuning runs apart)."""
    return [(m, s) for m in args.method if m != "speedtuning" for s in range(args.seeds)]


CPU_SIZED_ENV_STEPS = 1_000_000  # robot env steps a CPU run may take before the run says it is sized for a GPU


def gpu_sized_notice(env: Env, args: Args, ft_cfg: dppo.DPPOConfig, policy: PolicySpec, lanes: int) -> str | None:
    """What a robot run sized for a GPU says at once when it starts on a CPU (None where it fits a CPU): on two
    CPU cores the robot scenes step a few hundred control steps per second, on a GPU hundreds of thousands."""
    if jax.default_backend() != "cpu" or args.smoke or not has_robot(env):
        return None
    env_steps = lanes * args.iterations * ft_cfg.num_envs * ft_cfg.steps_per_iter * policy.exec_horizon
    if env_steps < CPU_SIZED_ENV_STEPS:
        return None
    return (f"note: this run is sized for a GPU ({lanes} lanes x {ft_cfg.num_envs} envs x {args.iterations} "
            f"iterations, {env_steps / 1e6:.0f}M env steps): on this CPU it would take days, on one H100 / H200 "
            f"minutes to an hour (the 4-seed Square run: 18 min, docs/PERFORMANCE.md). --smoke runs the same "
            f"pipeline at a CPU size in minutes.")


def resolved_impl(experiment: Experiment, args: Args) -> str:
    """``--impl auto``: MuJoCo Warp for a robot task on an NVIDIA GPU where warp-lang imports (the fastest
    physics there) unless ``--max-contact-points`` asks for MJX-JAX's cap; MJX-JAX otherwise."""
    import importlib.util

    if not on_nvidia_gpu() or args.max_contact_points is not None or importlib.util.find_spec("warp") is None:
        return "jax"
    return "warp" if has_robot(experiment.make_env()) else "jax"


def on_nvidia_gpu() -> bool:
    return jax.default_backend() == "gpu" and "nvidia" in jax.devices()[0].device_kind.lower()


def resolve(experiment: Experiment, args: Args) -> tuple[Experiment, Args]:
    """``experiment`` with ``args``' physics, both at the CPU sizes of ``--smoke`` where it is set, and ``args``
    with what its defaults resolve to (``--impl auto``, the loop lengths), so that config.json records them and
    a resumed run keeps them."""
    args.validate()
    if args.impl == "auto":
        args = dataclasses.replace(args, impl=resolved_impl(experiment, args))
    experiment = with_physics(experiment, args.timestep, args.max_contact_points, args.impl,
                              most_envs_per_call(experiment, args))
    if args.smoke:
        # the sizes come from smoke_sized(experiment): unset the flags that would override them
        experiment = smoke_sized(experiment)
        args = dataclasses.replace(args, iterations=2, eval_every=1, eval_episodes=4, demos=None, pretrain_steps=None,
                                   num_envs=None, denoiser=None)
    if args.iterations is None or args.eval_every is None:
        args = dataclasses.replace(args, iterations=experiment.iterations if args.iterations is None else args.iterations,
                                   eval_every=EVAL_EVERY if args.eval_every is None else args.eval_every)
    return experiment, args


def saved_run(run_dir: str) -> tuple[dict, Args]:
    """A run directory's config.json (every resolved setting) and the ``Args`` the run was started with."""
    path = os.path.join(run_dir, "config.json")
    if not os.path.exists(path):
        raise InputError(f"{run_dir}: no config.json there (not a sajax run directory)")
    with open(path) as f:
        config = json.load(f)
    return config, Args(**{**config["args"], "method": tuple(config["args"]["method"])})  # JSON made it a list


# what a resumed run may change: the loop lengths, its progress bars, where its directory is, the device
RESUME_MAY_CHANGE = ("args.iterations", "args.eval_every", "args.progress", "args.resume", "args.out", "device")


def check_resumable(saved: dict, config: dict) -> None:
    """Raises InputError where ``config`` (the resumed run's) differs from the ``saved`` config.json in anything
    but RESUME_MAY_CHANGE: a changed experiment file (scene, physics, policy, sizes) would otherwise continue the
    checkpoints under other settings. Keys an older config.json lacks are not compared."""

    def differences(a: Any, b: Any, path: str) -> list[str]:
        if path in RESUME_MAY_CHANGE:
            return []
        if isinstance(a, dict) and isinstance(b, dict):
            return [d for k in a.keys() & b.keys() for d in differences(a[k], b[k], f"{path}.{k}".lstrip("."))]
        return [] if json.dumps(a) == json.dumps(b) else [path]

    changed = differences(saved, json.loads(json.dumps(config)), "")
    if changed:
        raise InputError(f"the run's settings changed since it started ({', '.join(sorted(changed))}): resume "
                         "it with the experiment file and sajax version that started it, or start a new run")


def resumed_args(args: Args) -> Args:
    """The saved ``Args`` of the run in ``args.resume``, with the loop lengths and progress of ``args`` where
    given (--iterations, --eval-every; the saved run's otherwise)."""
    saved = saved_run(args.resume)[1]
    def given_or_saved(name: str):
        return getattr(saved if getattr(args, name) is None else args, name)

    return dataclasses.replace(saved, out=args.resume, resume=None, iterations=given_or_saved("iterations"),
                               eval_every=given_or_saved("eval_every"), progress=args.progress)


def demo_file(experiment: Experiment, args: Args, env: Env) -> str:
    """The demo file a run reads: ``--demo-file``, else the experiment's default for ``env``."""
    return args.demo_file or default_demo_file(experiment, env, args.smoke)


def demos(experiment: Experiment, args: Args, env: Env) -> list:
    """The run's demos (``demo_file``), made in ``env`` where the default file is missing."""
    return load_or_make_demos(experiment, env, args.demo_file, args.demos, args.smoke)

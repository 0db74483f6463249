"""A run's configuration. The command line parses into ``Args`` (shared by every experiment file); ``resolve``
turns it and the experiment into one frozen ``RunConfig`` (physics, --impl auto, --smoke sizes, loop lengths,
the demo file), the only configuration below the CLI. config.json holds a ``RunConfig`` whole, so that a run
directory describes its run and ``--resume`` continues it from that file alone (``RunConfig.load``)."""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
from typing import Any, Literal

import jax

from envs.core import Env
from envs.panda import PandaTask
from sajax import dppo, io, parl, pretrain
from sajax.baselines.demospeedup import DemoSpeedupConfig
from sajax.baselines.speedtuning import SpeedTuningConfig
from sajax.errors import InputError
from sajax.experiment import (
    Experiment,
    default_demo_file,
    demos_at,
    env_fields,
    has_robot,
    smoke_sized,
    with_assignments,
    with_env_config,
    with_physics,
)
from sajax.policy import PolicySpec

Method = Literal["speedaug", "noaccel", "accel", "demospeedup", "speedtuning"]

EVAL_EVERY = 10  # iterations between evaluations where --eval-every is not given

# --dppo's loss fields that dppo.make_finetune fills from the policy: set there, they would be ignored
POLICY_FILLED = {f"loss.{name}": f"loss.{', loss.'.join(dppo.POLICY_LOSS_FIELDS)} come from the policy "
                 "(--finetuned-steps sets the first)" for name in dppo.POLICY_LOSS_FIELDS}


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line arguments shared by every experiment file (the experiment's defaults where unset)."""

    method: tuple[Method, ...] = ("speedaug", "noaccel")
    """methods to run (vmapped side by side; speedtuning after the others): speedaug, noaccel, accel, demospeedup,
    speedtuning"""
    vmax: float = 3.0
    """SpeedAug's maximum tempo: v ~ U(1, vmax)"""
    v: float = 3.0
    """Accel's constant tempo (the paper's Table 1: 3, as SpeedAug's v_max)"""
    seeds: int = 3
    """seeds per method, vmapped in one process"""
    num_envs: int | None = None
    """parallel envs per seed during fine-tuning (the experiment's if unset)"""
    iterations: int | None = None
    """DPPO iterations (the experiment's if unset: enough env steps for the paper's No-Accel to reach the task's goal)"""
    eval_every: int | None = None
    """iterations between evaluations (10 if unset)"""
    eval_episodes: int = 400
    """rollouts per evaluation"""
    actor_lr: float | None = None
    """fine-tuning's actor learning rate (the experiment's if unset: 1e-5, the paper's, on the robot tasks; DPPO's
    own MLP configs use 1e-4)"""
    finetuned_steps: int | None = None
    """DPPO: how many of the last denoising steps fine-tuning trains (the experiment's if unset: the paper's 10
    of 20); the earlier ones keep the pre-trained denoiser"""
    pretrain_steps: int | None = None
    """gradient steps of pre-training (the experiment's if unset)"""
    denoiser: Literal["unet", "mlp"] | None = None
    """noise predictor: the paper's ConditionalUnet1D or an MLP (the experiment's if unset)"""
    policy: Literal["ddpm", "flow"] = "ddpm"
    """the policy's generative process: DDPM (the paper's diffusion policy) or flow matching (10 Euler steps;
    needs --algo parl)"""
    algo: Literal["dppo", "parl"] = "dppo"
    """the fine-tuning algorithm: DPPO (PPO on the denoising steps; DDPM only) or PA-RL (a critic picks among
    the policy's samples, which are distilled back into it)"""
    demos: int | None = None
    """demonstrations to generate when the demo file is missing (the experiment's if unset)"""
    demo_file: str | None = None
    """your robomimic-layout HDF5 file; by default runs/demos/<task>_<fingerprint of the env config>.hdf5,
    generated when missing"""
    env: tuple[str, ...] = ()
    """env config fields to change, FIELD=VALUE (a tuple's items comma-separated), e.g. demo_hover=0,0: Can's
    demonstrator without its hold above the can (its own demo file)"""
    dppo: tuple[str, ...] = ()
    """DPPO config fields to change, FIELD=VALUE (after --num-envs and --actor-lr; a nested config's fields
    dotted), e.g. steps_per_iter=24 critic_warmup_iters=2 loss.clip_max=0.02: the fields and the experiment's
    values are in a run's config.json under dppo"""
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
    """continue the run in this directory from its latest checkpoint, with the settings in its config.json
    (only --iterations, --eval-every and --no-progress may be given beside it)"""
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
                  (self.actor_lr is None or self.actor_lr > 0, f"--actor-lr must be > 0, got {self.actor_lr}"),
                  (len(set(self.method)) == len(self.method) and self.method, "--method: give each method once"),
                  (not (self.policy == "flow" and self.algo == "dppo"),
                   "--policy flow needs --algo parl: DPPO fine-tunes a DDPM policy's denoising steps"),
                  (not (self.dppo and self.algo != "dppo"), "--dppo sets DPPO's config, which --algo parl does not use")]
        for ok, message in checks:
            if not ok:
                raise InputError(message)


def _path(kind: type) -> str:
    return f"{kind.__module__}.{kind.__qualname__}"


def _imported(path: str) -> Any:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


@dataclasses.dataclass(frozen=True)
class EnvSpec:
    """An env as data: its class and its config dataclass, which is all an env is made of (``make``)."""

    cls: str  # import path, e.g. "envs.square.Square"
    config: Any  # e.g. an envs.square.SquareConfig

    @classmethod
    def of(cls, env: Env) -> "EnvSpec":
        if not dataclasses.is_dataclass(getattr(env, "cfg", None)):
            raise InputError(f"{type(env).__name__} has no config dataclass (.cfg): a run's env must be made of one")
        return cls(_path(type(env)), env.cfg)

    def make(self) -> Env:
        return _imported(self.cls)(self.config)

    def to_json(self) -> dict:
        return {"class": self.cls, "config_class": _path(type(self.config)), "config": io.to_json(self.config)}

    @classmethod
    def from_json(cls, value: dict) -> "EnvSpec":
        return cls(value["class"], io.from_json(_imported(value["config_class"]), value["config"]))


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Everything one run does, resolved: the env (physics and sizes applied), every phase's settings, the
    lanes, the loop lengths, the demos it reads and where it writes. Made by ``resolve`` and read back from a
    run directory by ``load``; the pipeline reads nothing else (the experiment only lends its code: the
    demonstrator, the path-length reference)."""

    task: str
    env: EnvSpec
    policy: PolicySpec
    pretrain: pretrain.PretrainConfig
    dppo: dppo.DPPOConfig
    demospeedup: DemoSpeedupConfig
    speedtuning: SpeedTuningConfig
    speedtuning_horizon: int
    methods: tuple[str, ...]
    seeds: int
    vmax: float
    v: float
    iterations: int
    eval_every: int
    eval_episodes: int
    demo_file: str  # the demos it reads: robomimic-layout HDF5
    num_demos: int | None  # how many to make where demo_file is missing (None: a given file, which must exist)
    goals: tuple[tuple[float, float], ...]  # (success, speed-up) goals of the steps-to-goal table
    paper: tuple[tuple[str, float, float, float | None, float | None], ...]  # the paper's Table 1 rows
    out: str
    progress: bool = True
    devices: int | None = None
    seed_shards: int = 1
    smoke: bool = False
    algo: str = "dppo"  # the fine-tuning algorithm of rl_lanes: "dppo" or "parl"
    parl: parl.PARLConfig = parl.PARLConfig()

    def make_env(self) -> Env:
        return self.env.make()

    @property
    def rl_lanes(self) -> list[tuple[str, int]]:
        """The (method, seed) lanes that ``algo`` fine-tunes, in the order they are vmapped (SpeedTuning runs apart)."""
        return [(m, s) for m in self.methods if m != "speedtuning" for s in range(self.seeds)]

    @property
    def rl(self) -> dppo.DPPOConfig | parl.PARLConfig:
        """The settings of ``algo``."""
        return self.parl if self.algo == "parl" else self.dppo

    @property
    def lane_count(self) -> int:
        """Every lane of the run: the RL phase's and SpeedTuning's."""
        return len(self.rl_lanes) + ("speedtuning" in self.methods) * self.seeds

    def save(self) -> None:
        """Writes config.json into ``out``, with the device it runs on (for the reader; not read back)."""
        io.write_json(os.path.join(self.out, "config.json"), {**io.to_json(self), "device": str(jax.devices()[0])})

    @classmethod
    def load(cls, run_dir: str) -> "RunConfig":
        """The run of ``run_dir``, as its config.json holds it (``out`` is that directory, wherever it moved)."""
        path = os.path.join(run_dir, "config.json")
        if not os.path.exists(path):
            raise InputError(f"{run_dir}: no config.json there (not a sajax run directory)")
        try:
            with open(path) as f:
                saved = json.load(f)
            saved.pop("device", None)
            config = io.from_json(cls, saved)
        except (ValueError, KeyError, TypeError, AttributeError, ImportError) as err:
            raise InputError(f"{path}: not the config of a run of this sajax version ({err!r})") from None
        return dataclasses.replace(config, out=run_dir)


def resolve(experiment: Experiment, args: Args) -> RunConfig:
    """The run of ``experiment`` under ``args``: its env config fields (``--env``), its physics (``--timestep``,
    ``--max-contact-points``, ``--impl``, auto resolved), the CPU sizes of ``--smoke``, the experiment's sizes
    where a flag is unset, the loop lengths and the demo file it reads."""
    args.validate()
    if args.impl == "auto":
        args = dataclasses.replace(args, impl=resolved_impl(experiment, args))
    experiment = with_env_config(experiment, **env_fields(experiment, args.env))
    experiment = with_physics(experiment, args.timestep, args.max_contact_points, args.impl,
                              most_envs_per_call(experiment, args))
    if args.smoke:
        # the sizes come from smoke_sized(experiment): unset the flags that would override them
        experiment = smoke_sized(experiment)
        args = dataclasses.replace(args, iterations=2, eval_every=1, eval_episodes=4, demos=None, pretrain_steps=None,
                                   num_envs=None, denoiser=None)
    env = experiment.make_env()
    config = RunConfig(
        task=experiment.name, env=EnvSpec.of(env),
        policy=dataclasses.replace(experiment.policy, denoiser=args.denoiser or experiment.policy.denoiser,
                                   kind=args.policy,
                                   finetuned_steps=args.finetuned_steps or experiment.policy.finetuned_steps),
        pretrain=dataclasses.replace(experiment.pretrain, steps=args.pretrain_steps or experiment.pretrain.steps),
        dppo=with_assignments(dataclasses.replace(experiment.dppo, num_envs=args.num_envs or experiment.dppo.num_envs,
                                                  actor_lr=args.actor_lr or experiment.dppo.actor_lr),
                              args.dppo, "--dppo", POLICY_FILLED),
        demospeedup=experiment.demospeedup, speedtuning=experiment.speedtuning,
        speedtuning_horizon=experiment.speedtuning_horizon, methods=tuple(args.method), seeds=args.seeds,
        vmax=args.vmax, v=args.v, iterations=args.iterations or experiment.iterations,
        eval_every=args.eval_every or EVAL_EVERY, eval_episodes=args.eval_episodes,
        demo_file=args.demo_file or default_demo_file(experiment, env, args.smoke),
        num_demos=None if args.demo_file else args.demos or experiment.num_demos,
        goals=experiment.goals, paper=experiment.paper_rows(args.v), out=args.out, progress=args.progress, devices=args.devices,
        seed_shards=args.seed_shards, smoke=args.smoke, algo=args.algo,
        parl=dataclasses.replace(experiment.parl, num_envs=args.num_envs or experiment.parl.num_envs))
    if config.algo == "dppo":
        config.dppo.minibatches(config.policy.finetuned_steps)  # sizes that cannot run: said before any work
    return config


# the flags a resumed run may be given: its loop lengths and progress bars (the rest come from config.json)
RESUME_FLAGS = ("resume", "iterations", "eval_every", "progress")


def resumed(args: Args) -> RunConfig:
    """The run in ``args.resume`` as its config.json holds it, with ``args``' loop lengths where given; other
    flags beside --resume are refused rather than silently ignored."""
    given = [f.name for f in dataclasses.fields(Args)
             if f.name not in RESUME_FLAGS and getattr(args, f.name) != f.default]
    if given:
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        raise InputError(f"--resume continues a run with its saved settings; {flags} cannot change (only "
                         "--iterations, --eval-every and --no-progress may be given)")
    config = RunConfig.load(args.resume)
    return dataclasses.replace(config, iterations=args.iterations or config.iterations,
                               eval_every=args.eval_every or config.eval_every,
                               progress=config.progress and args.progress)


def demos(experiment: Experiment, config: RunConfig, env: Env) -> list:
    """The run's demos: ``config.demo_file``, made in ``env`` by the experiment's demonstrator where it is the
    default file and missing."""
    return demos_at(experiment, env, config.demo_file, config.num_demos, config.progress)


def most_envs_per_call(experiment: Experiment, args: Args) -> int:
    """An upper bound on the envs one vmapped call steps (MuJoCo Warp allocates contact slots for all of them
    at once): every lane's training envs or evaluation rollouts, or the demonstrator's batch."""
    lanes = args.seeds * len(args.method)  # SpeedTuning's lanes too
    training = max(args.num_envs or (experiment.parl if args.algo == "parl" else experiment.dppo).num_envs,
                   args.eval_episodes)
    return max(lanes * training, 2 * (args.demos or experiment.num_demos))


CPU_SIZED_ENV_STEPS = 1_000_000  # robot env steps a CPU run may take before the run says it is sized for a GPU


def gpu_sized_notice(config: RunConfig, env: Env) -> str | None:
    """What a robot run sized for a GPU says at once when it starts on a CPU (None where it fits a CPU): on two
    CPU cores the robot scenes step a few hundred control steps per second, on a GPU hundreds of thousands."""
    if jax.default_backend() != "cpu" or config.smoke or not has_robot(env):
        return None
    lanes, ft = config.lane_count, config.rl
    env_steps = lanes * config.iterations * ft.num_envs * ft.steps_per_iter * config.policy.exec_horizon
    if env_steps < CPU_SIZED_ENV_STEPS:
        return None
    return (f"note: this run is sized for a GPU ({lanes} lanes x {ft.num_envs} envs x {config.iterations} "
            f"iterations, {env_steps / 1e6:.0f}M env steps): on this CPU it would take days, on one H100 / H200 "
            f"minutes to an hour (the 4-seed Square run: 18 min, docs/PERFORMANCE.md). --smoke runs the same "
            f"pipeline at a CPU size in minutes.")


def resolved_impl(experiment: Experiment, args: Args) -> str:
    """``--impl auto``: MuJoCo Warp for a Panda task on an NVIDIA GPU where warp-lang imports (the fastest
    physics there) unless ``--max-contact-points`` asks for MJX-JAX's cap; MJX-JAX otherwise."""
    import importlib.util

    if not on_nvidia_gpu() or args.max_contact_points is not None or importlib.util.find_spec("warp") is None:
        return "jax"
    # the Panda tasks only: the kitchen on Warp (--impl warp) is not measured yet
    return "warp" if isinstance(experiment.make_env(), PandaTask) else "jax"


def on_nvidia_gpu() -> bool:
    return jax.default_backend() == "gpu" and "nvidia" in jax.devices()[0].device_kind.lower()

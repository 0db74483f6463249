"""What an experiment is: a task's env, its demonstrator and the default sizes of every phase, and the demo file
its runs read. The experiment files (experiments/<name>_dppo.py) each define one ``EXPERIMENT``; ``load(name)``
finds it.

    from sajax import experiment
    square = experiment.load("square")
    env = square.make_env()
    demos = experiment.load_or_make_demos(square, env)
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import os
from typing import Any, Callable, Mapping, Sequence

from envs.core import Env
from envs.kitchen import Kitchen
from envs.panda import PandaTask
from sajax import data, dppo, parl, pretrain
from sajax.baselines.demospeedup import DemoSpeedupConfig
from sajax.baselines.speedtuning import SpeedTuningConfig
from sajax.errors import InputError
from sajax.policy import PolicySpec

NAMES = ("maze", "lift", "can", "square", "kitchen")  # experiments/<name>_dppo.py


@dataclasses.dataclass(frozen=True)
class Experiment:
    name: str
    make_env: Callable[[], Env]
    # (env, num_demos, seed, progress bar) -> [{"obs": (T, Do), "actions": (T, A)}]
    make_demos: Callable[[Env, int, int, bool], list]
    obs_keys: tuple[str, ...]
    obs_splits: tuple[int, ...]
    policy: PolicySpec
    pretrain: pretrain.PretrainConfig
    dppo: dppo.DPPOConfig
    parl: parl.PARLConfig = parl.PARLConfig()  # --algo parl
    goals: tuple[tuple[float, float], ...] = ()  # (success, speed-up) goals for the steps-to-goal table
    # the paper's Table 1 beside ours: (method, success, speed-up, env steps, failed episodes), None where the
    # paper's runs never reached the goal; its Accel rows are per tempo, "accel(2)" and "accel(3)" (paper_rows)
    paper: tuple[tuple[str, float, float, float | None, float | None], ...] = ()
    demospeedup: DemoSpeedupConfig = DemoSpeedupConfig()
    speedtuning: SpeedTuningConfig = SpeedTuningConfig()
    speedtuning_horizon: int = 32  # SpeedTuning's prediction horizon (paper: 6 for the maze, 32 otherwise)
    demo_path_length: Callable[[dict], float] | None = None  # the reference of path efficiency, per demo
    num_demos: int = 200  # demos generated when the demo file is missing (robomimic's 200 per task)
    # which version of make_demos' demonstrator: part of the demo file's name, so that a demonstrator changed
    # in code (not through the env config) never reads the demos of the one before
    demonstrator_version: int = 1
    iterations: int = 60  # DPPO iterations when --iterations is unset
    # what --smoke changes in the env's config: a time limit a few chunks long, or whatever lets the demonstrator
    # succeed that fast
    smoke_env: tuple[tuple[str, Any], ...] = (("time_limit", 40),)

    def paper_rows(self, v: float | None) -> tuple[tuple, ...]:
        """The paper's rows to set beside a run whose Accel plays at tempo ``v``: its Accel(v) rows as "accel"
        (none where the paper ran no Accel(v), or ``v`` is unknown), every other method's as they are."""
        accel = f"accel({v:g})" if v is not None else None
        return tuple(("accel", *row[1:]) if row[0] == accel else tuple(row) for row in self.paper
                     if not row[0].startswith("accel(") or row[0] == accel)


def load(name: str) -> Experiment:
    """The ``EXPERIMENT`` of experiments/<name>_dppo.py (``NAMES``)."""
    if name not in NAMES:
        raise InputError(f"no experiment {name!r}: one of {', '.join(NAMES)}")
    return importlib.import_module(f"experiments.{name}_dppo").EXPERIMENT


def has_robot(env: Env) -> bool:
    """Whether ``env`` is a robot task, whose physics options (impl; the Panda tasks' timestep and contact cap
    too) can change."""
    return isinstance(env, (PandaTask, Kitchen))


def with_physics(experiment: Experiment, timestep: float | None = None, max_contact_points: int | None = None,
                 impl: str = "jax", worlds: int | None = None, warp_graph_mode: str | None = None) -> Experiment:
    """``experiment`` with its robot's physics changed (``--timestep``, ``--max-contact-points``, ``--impl``, the
    last for up to ``worlds`` envs per vmapped call, and on Warp ``warp_graph_mode``: ``PandaTask.with_physics``);
    unchanged if none is given. Its demos are made in the changed env too, so that they are what
    that physics does."""
    if timestep is None and max_contact_points is None and impl == "jax" and warp_graph_mode is None:
        return experiment

    def make_env() -> Env:
        env = experiment.make_env()
        if not has_robot(env):
            raise InputError(f"--timestep, --max-contact-points and --impl change a robot's physics; "
                             f"{experiment.name} has none")
        return env.with_physics(timestep=timestep, max_contact_points=max_contact_points, impl=impl, worlds=worlds,
                                warp_graph_mode=warp_graph_mode)

    try:
        make_env()  # no robot, a timestep that does not divide the control step, a cap below 1: one line, first
    except (ValueError, ImportError) as err:
        raise InputError(str(err)) from None
    return dataclasses.replace(experiment, make_env=make_env)


def with_env_config(experiment: Experiment, **fields: Any) -> Experiment:
    """``experiment`` whose env is built from its env's config with ``fields`` changed (a new env: the experiment's
    own is never modified). The changed config keys the demo file too, so its demos are made and kept apart.
    A field the config lacks (e.g. a Can demonstrator option given for Square) is refused here, in one line."""
    if not fields:
        return experiment
    cfg = experiment.make_env().cfg
    unknown = sorted(set(fields) - {field.name for field in dataclasses.fields(cfg)})
    if unknown:
        raise InputError(f"{', '.join(unknown)}: not an option of {experiment.name}'s env ({type(cfg).__name__})")

    def make_env() -> Env:
        env = experiment.make_env()
        return type(env)(dataclasses.replace(env.cfg, **fields))

    return dataclasses.replace(experiment, make_env=make_env)


def env_fields(experiment: Experiment, assignments: Sequence[str]) -> dict:
    """The env config fields that ``--env FIELD=VALUE ...`` sets, each VALUE read as the type of the field's
    value in the experiment's config: a number (``none`` unsets an optional one) or a flat tuple of numbers,
    its items comma-separated (``demo_hover=0,0``). Nested values (the Panda's config, noise windows) are
    refused: this is for the task's own scalar and tuple options. A name the config lacks passes through as
    text, for ``with_env_config`` to refuse."""
    if not assignments:
        return {}  # no env to build
    cfg = experiment.make_env().cfg
    fields = {}
    for assignment in assignments:
        name, text = _split(assignment, "--env", "demo_hover=0,0")
        fields[name] = _parsed("--env", name, text, getattr(cfg, name)) if hasattr(cfg, name) else text
    return fields


def with_assignments(cfg: Any, assignments: Sequence[str], flag: str, fixed: Mapping[str, str] = {}) -> Any:
    """``cfg`` (a frozen dataclass) with ``flag``'s FIELD=VALUE assignments applied, each VALUE read like the
    field's value (as in ``env_fields``; ``true`` / ``false`` for a bool); FIELD may name a field of a nested
    config, e.g. ``loss.clip_max`` of a DPPOConfig. A name the config lacks is refused in one line, with the
    names it has; so is a name in ``fixed`` (FIELD -> why it cannot be set here)."""
    for assignment in assignments:
        name, text = _split(assignment, flag, "steps_per_iter=24")
        if name in fixed:
            raise InputError(f"{flag} {name}: {fixed[name]}")
        cfg = _assigned(cfg, name.split("."), text, flag, name)
    return cfg


def _assigned(cfg: Any, path: list[str], text: str, flag: str, name: str) -> Any:
    names = [field.name for field in dataclasses.fields(cfg)]
    if path[0] not in names:
        raise InputError(f"{flag} {name}: {type(cfg).__name__} has no field {path[0]!r} (it has {', '.join(names)})")
    current = getattr(cfg, path[0])
    if len(path) > 1:
        if not dataclasses.is_dataclass(current):
            raise InputError(f"{flag} {name}: {path[0]!r} is a value, not a config with fields")
        value = _assigned(current, path[1:], text, flag, name)
    elif dataclasses.is_dataclass(current):
        fields = ", ".join(f"{path[0]}.{field.name}" for field in dataclasses.fields(current))
        raise InputError(f"{flag} {name}: a config, set its fields instead ({fields})")
    else:
        value = _parsed(flag, name, text, current)
    return dataclasses.replace(cfg, **{path[0]: value})


def _split(assignment: str, flag: str, example: str) -> tuple[str, str]:
    name, sep, text = assignment.partition("=")
    if not sep or not name:
        raise InputError(f"{flag} {assignment!r}: give FIELD=VALUE, e.g. {example}")
    return name, text


def _parsed(flag: str, name: str, text: str, current: Any) -> Any:
    """``text`` read as a value like ``current``."""
    def scalar(text: str, like: Any) -> Any:
        if like is None:  # an optional number, unset by default
            return None if text.lower() == "none" else float(text)
        if isinstance(like, bool):
            if text.lower() not in ("true", "false"):
                raise ValueError("true or false")
            return text.lower() == "true"
        if isinstance(like, (int, float)):
            return type(like)(text)
        raise ValueError(f"a value {flag} cannot set (nested)")

    try:
        if isinstance(current, tuple):  # items like its first: a tuple of tuples is refused there, as nested
            like = current[0] if current else 0.0
            return tuple(scalar(item.strip(), like) for item in text.split(","))
        return scalar(text, current)
    except ValueError as err:
        raise InputError(f"{flag} {name}={text}: expected a value like {current!r} ({err})") from None


def options_given(**values: Any) -> dict:
    """The command-line options that were set (not None), sequences as tuples: the ``fields`` a script passes to
    ``with_env_config`` from flags named like the config's fields."""
    return {name: tuple(value) if isinstance(value, (list, tuple)) else value
            for name, value in values.items() if value is not None}


@dataclasses.dataclass(frozen=True)
class DemonstratorOptions:
    """The scripted pick-and-place demonstrator's options (Square's and Can's ``demo_*`` config fields), as the
    command-line flags of the scripts that study it (experiments/imitation.py, demo_stats.py); unset: the task's."""

    demo_noise: tuple[float, float] | None = None
    """Square and Can: the demonstrator executes its targets displaced by a smooth noise of these stds (m, rad),
    recording the undisplaced ones (DART; the task config's demo_noise: 0.01 0.17 for both; 0 0: none)"""
    demo_settle: tuple[float, float] | None = None
    """Square and Can: the demonstrator holds the object over the goal for this many steps (drawn, at speed 1)
    before lowering it (SquareConfig / CanConfig.demo_settle; Square's default 9 12, Can's 0 0: no hold)"""
    demo_hover: tuple[float, float] | None = None
    """Square and Can: the demonstrator holds above the object for this many steps (drawn, at speed 1) before
    descending to the grasp (SquareConfig / CanConfig.demo_hover; Can's default 14 16, Square's 0 0: no hold)"""
    demo_dwell: tuple[float, float] | None = None
    """Square and Can: the demonstrator waits at the grasp, gripper open, for this many steps (drawn, at speed 1)
    before closing it (SquareConfig / CanConfig.demo_dwell; default 0 0: no wait)"""
    demo_drop_margin: float | None = None
    """Can only: how far inside the goal quadrant's sides the demonstrator drops the can (m; default 0.04)"""
    demo_close: tuple[float, float] | None = None
    """Can only: the steps the demonstrator takes to close the gripper on the can, at speed 1 (default 8 10)"""

    def demonstrator_fields(self) -> dict:
        """The options given, as ``with_env_config`` fields."""
        return options_given(**{f.name: getattr(self, f.name) for f in dataclasses.fields(DemonstratorOptions)})


def smoke_sized(experiment: Experiment) -> Experiment:
    """A CPU-sized copy of ``experiment`` (``--smoke``): what runs is the same code, only smaller."""
    return dataclasses.replace(
        with_env_config(experiment, **dict(experiment.smoke_env)), num_demos=4,
        policy=dataclasses.replace(experiment.policy, denoiser="mlp", mlp_hidden=(32, 32)),
        pretrain=dataclasses.replace(experiment.pretrain, steps=100, steps_per_call=50, batch_size=32),
        dppo=dataclasses.replace(experiment.dppo, num_envs=4, steps_per_iter=2, minibatch_size=32, epochs=1),
        parl=dataclasses.replace(experiment.parl, num_envs=4, steps_per_iter=2, q_hidden=(32, 32), v_hidden=(32, 32),
                                 critic_batch=32, policy_batch=32, critic_utd=1, capacity=64))


# PandaConfig fields that change how the physics is stepped, not what it does (the contact cap: while exact)
_STEPPING_FIELDS = ("impl", "worlds", "warp_graph_mode", "max_contact_points")


def env_settings(env: Env, leave_out: tuple[str, ...] = ()) -> dict:
    """An env's class and config (scene, physics, object ranges, time limit) as JSON values, less the config
    fields named in ``leave_out`` at any depth: what config.json records of a run's env."""

    def settings(cfg: Any) -> Any:
        if dataclasses.is_dataclass(cfg):
            return {f.name: settings(getattr(cfg, f.name)) for f in dataclasses.fields(cfg) if f.name not in leave_out}
        if isinstance(cfg, (tuple, list)):
            return [settings(x) for x in cfg]
        return cfg if cfg is None or isinstance(cfg, (bool, int, float, str)) else str(cfg)

    return {"env": type(env).__name__, "config": settings(getattr(env, "cfg", None))}


def demo_fingerprint(experiment: Experiment, env: Env) -> str:
    """8 hex digits of what makes an experiment's demos: its demonstrator's version and ``env_settings(env)``
    less the fields that only change how the physics is stepped."""
    made_by = {**env_settings(env, _STEPPING_FIELDS), "demonstrator_version": experiment.demonstrator_version}
    return hashlib.sha1(json.dumps(made_by, sort_keys=True).encode()).hexdigest()[:8]


def default_demo_file(experiment: Experiment, env: Env, smoke: bool = False) -> str:
    """runs/demos/<name>_<demo_fingerprint>.hdf5, so that demos made by another scene, physics (``--timestep``),
    demonstrator setting or demonstrator version are never picked up; a --smoke run's few demos go to ..._smoke.hdf5, where no full
    run picks them up."""
    suffix = "_smoke" if smoke else ""
    return os.path.join("runs", "demos", f"{experiment.name}_{demo_fingerprint(experiment, env)}{suffix}.hdf5")


def demos_at(experiment: Experiment, env: Env, path: str, num_demos: int | None = None, progress: bool = True) -> list:
    """The demos of ``path`` (a robomimic-layout HDF5 file), checked against ``env``'s dimensions; where the
    file is missing and ``num_demos`` is given, first made there by the experiment's demonstrator in ``env``
    (with a progress bar unless ``progress`` is off)."""
    if num_demos is not None and not os.path.exists(path):
        made = experiment.make_demos(env, num_demos, 0, progress)
        data.save_demos(path, made, experiment.obs_keys, experiment.obs_splits,
                        {"env_name": experiment.name, "fingerprint": demo_fingerprint(experiment, env)})
    demos = data.load_demos(path, experiment.obs_keys)
    obs_dim, action_dim = demos[0]["obs"].shape[1], demos[0]["actions"].shape[1]
    if (obs_dim, action_dim) != (env.observation_size, env.action_size):
        raise data.DemoFileError(f"{path}: demos have obs dim {obs_dim} / action dim {action_dim}, but the "
                                 f"{experiment.name} env has {env.observation_size} / {env.action_size}")
    return demos


def load_or_make_demos(experiment: Experiment, env: Env, demo_file: str | None = None, num_demos: int | None = None,
                       smoke: bool = False, progress: bool = True) -> list:
    """The demos of ``demo_file``, else of ``default_demo_file``, made in ``env`` (``num_demos``, the
    experiment's by default) where that file is missing. ``env`` must be the experiment's with the run's
    physics (``with_physics``)."""
    if demo_file is not None:
        return demos_at(experiment, env, demo_file)
    return demos_at(experiment, env, default_demo_file(experiment, env, smoke), num_demos or experiment.num_demos,
                    progress)

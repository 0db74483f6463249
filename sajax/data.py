"""Demonstrations: robomimic-layout HDF5 files, min-max normalisers, and speed-augmented chunk sampling.

Shapes:
    N   transitions over all demos;  E demos
    Do  observation dimension;  A action dimension
    H   action horizon;  L = ceil(H * v_hi) demo actions read per accelerated chunk
    B   batch of sampled chunks

File layout (robomimic): data/demo_<i>/obs/<key> (T, d), data/demo_<i>/actions (T, A), attrs num_samples;
``actions_abs`` is preferred over ``actions`` when present (absolute targets are what accel needs).
"""

from __future__ import annotations

import json
import os
from typing import Sequence

import h5py
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from sajax.errors import InputError
from sajax.io import atomic_path
from sajax.tempo import accel


class DemoFileError(InputError):
    """A demo file that cannot be used, with the reason in one line."""


def save_demos(path: str, demos: Sequence[dict[str, np.ndarray]], obs_keys: Sequence[str],
               obs_splits: Sequence[int], env_meta: dict | None = None) -> None:
    """Writes demos {"obs": (T, Do), "actions": (T, A)} with obs split into named keys; atomic."""
    if sum(obs_splits) != demos[0]["obs"].shape[-1]:
        raise InputError(f"obs_splits {list(obs_splits)} do not add up to obs dim {demos[0]['obs'].shape[-1]}")
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        data.attrs["total"] = sum(len(d["actions"]) for d in demos)
        data.attrs["env_args"] = json.dumps(env_meta or {})
        data.attrs["obs_keys"] = json.dumps(list(obs_keys))
        for i, demo in enumerate(demos):
            group = data.create_group(f"demo_{i}")
            group.attrs["num_samples"] = len(demo["actions"])
            parts = np.split(demo["obs"], np.cumsum(obs_splits)[:-1], axis=-1)
            for key, part in zip(obs_keys, parts):
                group.create_dataset(f"obs/{key}", data=part)
            group.create_dataset("actions", data=demo["actions"])


def load_demos(path: str, obs_keys: Sequence[str] | None = None) -> list[dict[str, np.ndarray]]:
    """Reads a robomimic-layout file into demos {"obs": (T, Do), "actions": (T, A)}, checking it on the way."""
    if not os.path.exists(path):
        raise DemoFileError(f"demo file {path} does not exist; generate it (the experiment does so when missing)")
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise DemoFileError(f"demo file {path} is not a readable HDF5 file ({err}); delete it and regenerate") from None
    with f:
        if "data" not in f or not len(f["data"]):
            raise DemoFileError(f"demo file {path} has no data/demo_* groups (robomimic layout expected)")
        data = f["data"]
        if obs_keys is None:
            obs_keys = json.loads(data.attrs.get("obs_keys", "null") or "null")
        names = sorted(data, key=lambda n: int(n.split("_")[-1]))
        demos = []
        for name in names:
            group = data[name]
            action_key = "actions_abs" if "actions_abs" in group else "actions"
            if action_key not in group or "obs" not in group:
                raise DemoFileError(f"{path}: data/{name} lacks 'obs' or 'actions'")
            keys = obs_keys or sorted(group["obs"])
            missing = [k for k in keys if k not in group["obs"]]
            if missing:
                raise DemoFileError(f"{path}: data/{name}/obs lacks keys {missing} (has {sorted(group['obs'])})")
            try:
                obs = np.concatenate([np.asarray(group["obs"][k], np.float32).reshape(len(group[action_key]), -1)
                                      for k in keys], axis=-1)
                actions = np.asarray(group[action_key], np.float32)
            except (OSError, ValueError) as err:
                raise DemoFileError(f"{path}: data/{name} is truncated or misshapen ({err})") from None
            if actions.ndim != 2 or len(actions) == 0:
                raise DemoFileError(f"{path}: data/{name}/{action_key} has shape {actions.shape}, expected (T, A)")
            if not (np.isfinite(obs).all() and np.isfinite(actions).all()):
                raise DemoFileError(f"{path}: data/{name} contains NaN or inf")
            demos.append({"obs": obs, "actions": actions})
    dims = {(d["obs"].shape[1], d["actions"].shape[1]) for d in demos}
    if len(dims) != 1:
        raise DemoFileError(f"{path}: demos disagree on (obs dim, action dim): {sorted(dims)}")
    return demos


def stack_frames(demos: Sequence[dict[str, np.ndarray]], frames: int) -> list[dict[str, np.ndarray]]:
    """Demos whose obs (T, frames * Do) hold the last ``frames`` observations at each step, oldest first; the
    first step's observation stands in for the steps before the demo (as ``envs.core.FrameStack``'s reset)."""
    if frames < 1:
        raise InputError(f"frames must be at least 1, got {frames}")
    if frames == 1:
        return list(demos)
    stacked = []
    for demo in demos:
        steps = np.arange(len(demo["obs"]))
        past = [demo["obs"][np.maximum(steps - lag, 0)] for lag in range(frames - 1, -1, -1)]
        stacked.append({**demo, "obs": np.concatenate(past, axis=-1)})
    return stacked


NORMALISERS = ("minmax", "std")


@struct.dataclass
class Normaliser:
    """An affine map of each dimension with the demonstrations' statistics: ``low`` goes to -1, ``high`` to +1.

    "minmax" maps the demos' range onto [-1, 1] (what actions need: the sampler clips x0 to that box);
    "std" maps mean -/+ one standard deviation there, so that a few outlying frames do not squeeze the rest of
    a dimension into a narrow band.
    """

    low: jax.Array
    high: jax.Array

    @classmethod
    def fit(cls, x: np.ndarray, how: str = "minmax") -> "Normaliser":
        if how == "minmax":
            low, high = x.min(axis=0), x.max(axis=0)
        elif how == "std":
            mean, std = x.mean(axis=0), x.std(axis=0)
            low, high = mean - std, mean + std
        else:
            raise InputError(f"unknown normaliser {how!r}: choose one of {', '.join(NORMALISERS)}")
        pad = np.where(high - low < 1e-6, 1.0, 0.0)  # constant dimensions map to 0, not to inf
        return cls(low=jnp.asarray(low - pad, jnp.float32), high=jnp.asarray(high + pad, jnp.float32))

    def normalise(self, x: jax.Array) -> jax.Array:
        return 2.0 * (x - self.low) / (self.high - self.low) - 1.0

    def denormalise(self, y: jax.Array) -> jax.Array:
        return (y + 1.0) * 0.5 * (self.high - self.low) + self.low


@struct.dataclass
class Normalisers:
    """A policy's observation and action scalings, fitted on its demos."""

    obs: Normaliser
    action: Normaliser


@struct.dataclass
class ChunkDataset:
    """All demos flattened, so that a batch of (demo, t) chunks is one gather on device."""

    obs: jax.Array  # (N, Do) normalised
    actions: jax.Array  # (N, A) normalised
    episode_end: jax.Array  # (N,) int32, index of the last transition of each row's demo
    obs_norm: Normaliser
    action_norm: Normaliser

    @classmethod
    def from_demos(cls, demos: Sequence[dict[str, np.ndarray]], obs_normaliser: str = "minmax") -> "ChunkDataset":
        """``obs_normaliser``: how observations are scaled (``Normaliser``); actions are always min-max."""
        obs = np.concatenate([d["obs"] for d in demos])
        actions = np.concatenate([d["actions"] for d in demos])
        lengths = np.asarray([len(d["actions"]) for d in demos])
        ends = np.repeat(np.cumsum(lengths) - 1, lengths).astype(np.int32)
        obs_norm, action_norm = Normaliser.fit(obs, obs_normaliser), Normaliser.fit(actions)
        return cls(obs=obs_norm.normalise(jnp.asarray(obs)), actions=action_norm.normalise(jnp.asarray(actions)),
                   episode_end=jnp.asarray(ends), obs_norm=obs_norm, action_norm=action_norm)

    @property
    def normalisers(self) -> Normalisers:
        return Normalisers(obs=self.obs_norm, action=self.action_norm)

    @property
    def size(self) -> int:
        return self.obs.shape[0]

    def source_chunks(self, rows: jax.Array, length: int) -> jax.Array:
        """(B,) rows -> (B, L, A) actions from each row on, holding the demo's last action past its end."""
        index = jnp.minimum(rows[:, None] + jnp.arange(length)[None, :], self.episode_end[rows][:, None])
        return self.actions[index]

    def sample(self, key: jax.Array, batch_size: int, horizon: int, source_length: int, v_lo: jax.Array,
               v_hi: jax.Array, row_tempo: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
        """A batch of (obs (B, Do), accelerated chunks (B, H, A)).

        Tempo per sample: v ~ U(v_lo, v_hi), times ``row_tempo[row]`` (N,) when given (per-frame tempos).
        ``source_length`` must cover H times the largest tempo.
        """
        key_rows, key_v = jax.random.split(key)
        rows = jax.random.randint(key_rows, (batch_size,), 0, self.size)
        tempo = jax.random.uniform(key_v, (batch_size,), minval=v_lo, maxval=v_hi)
        if row_tempo is not None:
            tempo = tempo * row_tempo[rows]
        return self.obs[rows], accel(self.source_chunks(rows, source_length), tempo, horizon)

"""Orbax checkpoints of everything a resumed run needs, one manager per phase.

A checkpoint is a Composite of ``state`` (any pytree of arrays: params, EMA, optimiser states, env
states, counters, RNG keys) and ``meta`` (JSON: the host-side record such as evaluation curves and log
rows). Typed PRNG keys are stored as their raw key data and re-wrapped on restore; zero-size arrays are
left out and rebuilt from the template. Orbax writes each step
to a temporary directory and renames it when complete, so a crash never leaves a half checkpoint.
"""

from __future__ import annotations

import os
from typing import Any

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp


def _is_key(x: Any) -> bool:
    return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _unwrap_keys(tree: Any) -> Any:
    return jax.tree.map(lambda x: jax.random.key_data(x) if _is_key(x) else x, tree)


def _drop_empty(tree: Any) -> Any:
    """Zero-size arrays (e.g. mjx.Data.act of a scene without actuator state) become None: orbax refuses them."""
    return jax.tree.map(lambda x: None if getattr(x, "size", 1) == 0 else x, tree)


def _refill_empty(restored: Any, like: Any) -> Any:
    return jax.tree.map(lambda ref, r: jnp.zeros(ref.shape, ref.dtype) if r is None else r, like, restored)


def _rewrap_keys(restored: Any, like: Any) -> Any:
    return jax.tree.map(lambda r, ref: jax.random.wrap_key_data(r, impl=jax.random.key_impl(ref)) if _is_key(ref) else r,
                        restored, like)


class Checkpointer:
    """``save(step, state, meta)`` / ``restore(like) -> (step, state, meta)`` under ``directory``."""

    def __init__(self, directory: str, max_to_keep: int = 2):
        self.directory = os.path.abspath(directory)
        self._manager = ocp.CheckpointManager(self.directory,
                                              options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep))

    def latest_step(self) -> int | None:
        return self._manager.latest_step()

    def save(self, step: int, state: Any, meta: dict) -> None:
        self._manager.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(_drop_empty(_unwrap_keys(state))),
                                                         meta=ocp.args.JsonSave(meta)))
        self._manager.wait_until_finished()

    def restore(self, like: Any, step: int | None = None) -> tuple[int, Any, dict]:
        """Restores into the structure, shapes and shardings of ``like`` (e.g. ``jax.eval_shape(init, ...)``)."""
        step = self.latest_step() if step is None else step
        if step is None:
            raise FileNotFoundError(f"no checkpoint under {self.directory}")
        unwrapped = _unwrap_keys(like)
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, _drop_empty(unwrapped))
        restored = self._manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract),
                                                                       meta=ocp.args.JsonRestore()))
        return step, _rewrap_keys(_refill_empty(restored["state"], unwrapped), like), restored["meta"]

    def close(self) -> None:
        self._manager.close()

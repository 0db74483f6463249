"""An on-device circular replay buffer of any pytree of rows (SpeedTuning's DQN, PA-RL's critics and distillation).

Shapes:
    C   capacity (rows);  R rows added at once;  B rows sampled

Every leaf of ``Replay.rows`` is (C, ...); the buffer is a pytree, so it lives in a jitted state and vmaps over
lanes like the rest of it.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Replay:
    rows: Any  # pytree, every leaf (C, ...)
    size: jax.Array  # rows filled, at most C
    pointer: jax.Array  # where the next row goes


def empty(example: Any, capacity: int) -> Replay:
    """A buffer of ``capacity`` rows shaped like ``example`` (a pytree of one row's arrays), all zeros."""
    rows = jax.tree.map(lambda x: jnp.zeros((capacity,) + jnp.shape(x), jnp.asarray(x).dtype), example)
    return Replay(rows=rows, size=jnp.int32(0), pointer=jnp.int32(0))


def add(replay: Replay, rows: Any) -> Replay:
    """``replay`` with ``rows`` (leaves (R, ...), R <= C) written after the last, overwriting the oldest."""
    count = jax.tree.leaves(rows)[0].shape[0]
    capacity = jax.tree.leaves(replay.rows)[0].shape[0]
    if count > capacity:
        raise ValueError(f"adding {count} rows to a buffer of {capacity}: raise its capacity")
    index = (replay.pointer + jnp.arange(count)) % capacity
    return Replay(rows=jax.tree.map(lambda buf, new: buf.at[index].set(new), replay.rows, rows),
                  size=jnp.minimum(replay.size + count, capacity), pointer=(replay.pointer + count) % capacity)


def sample(replay: Replay, key: jax.Array, batch: int) -> Any:
    """``batch`` rows drawn uniformly, with replacement, from the filled part."""
    index = jax.random.randint(key, (batch,), 0, jnp.maximum(replay.size, 1))
    return jax.tree.map(lambda buf: buf[index], replay.rows)

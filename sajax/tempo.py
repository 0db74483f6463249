"""Policy acceleration by downsampling position-based action chunks (the paper's Eq. accel).

Shapes:
    T   source actions available from the chunk start (T >= ceil(H * v_max) for no clamping)
    H   output horizon (the policy's action prediction horizon)
    A   action dimension
    ... any leading batch dimensions; v broadcasts against them
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from sajax.errors import InputError


def _accel_one(chunk: jax.Array, v: jax.Array, horizon: int) -> jax.Array:
    """(T, A), () -> (H, A): out[i] = chunk[(i + 1) v - 1], linearly interpolated."""
    last = chunk.shape[0] - 1
    index = jnp.clip((jnp.arange(1, horizon + 1, dtype=chunk.dtype) * v) - 1.0, 0.0, last)
    lower = jnp.floor(index)
    frac = (index - lower)[:, None]
    lower = lower.astype(jnp.int32)
    upper = jnp.minimum(lower + 1, last)  # past the end the robot holds its final pose
    return chunk[lower] + frac * (chunk[upper] - chunk[lower])


def accel(chunk: jax.Array, v: jax.Array | float, horizon: int) -> jax.Array:
    """Downsamples ``chunk`` (..., T, A) by tempo ``v`` (broadcast to ...) into (..., H, A).

    v = 1 returns the first H actions unchanged; v = 2 keeps every second action; non-integer tempos
    interpolate linearly between neighbours; indices past the end clamp to the last action.
    """
    chunk = jnp.asarray(chunk)
    if chunk.ndim < 2:
        raise InputError(f"accel: chunk must be (..., T, A), got shape {chunk.shape}")
    v = jnp.asarray(v, dtype=chunk.dtype)
    one = jnp.vectorize(_accel_one, signature="(t,a),()->(h,a)", excluded={2})
    return one(chunk, v, horizon)


def sample_tempo(key: jax.Array, shape: tuple[int, ...], v_max: float) -> jax.Array:
    """Tempos v ~ U(1, v_max), one per sample; v_max = 1 gives the demonstrations' own speed."""
    if isinstance(v_max, (int, float)) and not v_max >= 1.0:  # traced v_max (vmapped sweeps) passes
        raise InputError(f"v_max must be >= 1 (1 = no acceleration), got {v_max}")
    return jax.random.uniform(key, shape, minval=1.0, maxval=v_max)


def source_length(horizon: int, v_max: float) -> int:
    """How many demo actions an accelerated chunk of ``horizon`` at tempo up to ``v_max`` reads."""
    return int(math.ceil(horizon * v_max))

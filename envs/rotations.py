"""Rotation helpers in JAX: quaternions are (w, x, y, z) as in MuJoCo unless a name says xyzw.

Axis-angle vectors (3,) are what the robot tasks' actions carry (robosuite's absolute OSC_POSE). None of
these canonicalise a quaternion's sign: a caller that needs continuity across a sequence (the scripted
demonstrators) keeps its quaternions in one hemisphere, and an axis-angle vector may then have an angle a
little above pi, which every function here accepts.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

_TINY = 1e-9


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return jnp.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                      w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                      w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                      w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def yaw_quat(yaw: jax.Array) -> jax.Array:
    """The rotation by ``yaw`` about the world z axis."""
    zero = jnp.zeros_like(yaw)
    return jnp.stack([jnp.cos(yaw / 2), zero, zero, jnp.sin(yaw / 2)], axis=-1)


def yaw_of(q: jax.Array) -> jax.Array:
    """The heading about world z of a body's x axis (its yaw, for a body resting flat)."""
    x_axis = quat_to_mat(q)[..., :, 0]
    return jnp.arctan2(x_axis[..., 1], x_axis[..., 0])


def quat_conj(q: jax.Array) -> jax.Array:
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_to_axis_angle(q: jax.Array) -> jax.Array:
    vec = q[..., 1:]
    norm = jnp.linalg.norm(vec, axis=-1, keepdims=True)
    angle = 2.0 * jnp.arctan2(norm, q[..., :1])
    return jnp.where(norm > _TINY, vec / jnp.maximum(norm, _TINY) * angle, 2.0 * vec)


def axis_angle_to_quat(v: jax.Array) -> jax.Array:
    angle = jnp.linalg.norm(v, axis=-1, keepdims=True)
    # sin(a/2)/a -> 1/2 as a -> 0: the small-angle branch keeps gradients and values finite
    scale = jnp.where(angle > _TINY, jnp.sin(angle / 2) / jnp.maximum(angle, _TINY), 0.5)
    return jnp.concatenate([jnp.cos(angle / 2), v * scale], axis=-1)


def quat_to_mat(q: jax.Array) -> jax.Array:
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack([
        jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def axis_angle_to_mat(v: jax.Array) -> jax.Array:
    return quat_to_mat(axis_angle_to_quat(v))


def slerp(a: jax.Array, b: jax.Array, s: jax.Array) -> jax.Array:
    """Spherical interpolation from a (s = 0) to b (s = 1) along the shorter arc."""
    dot = jnp.sum(a * b, axis=-1, keepdims=True)
    b = jnp.where(dot < 0, -b, b)
    dot = jnp.abs(dot)
    theta = jnp.arccos(jnp.clip(dot, -1.0, 1.0))
    sin = jnp.sin(theta)
    s = jnp.asarray(s)[..., None]
    near = sin < 1e-6
    wa = jnp.where(near, 1.0 - s, jnp.sin((1.0 - s) * theta) / jnp.where(near, 1.0, sin))
    wb = jnp.where(near, s, jnp.sin(s * theta) / jnp.where(near, 1.0, sin))
    out = wa * a + wb * b
    return out / jnp.linalg.norm(out, axis=-1, keepdims=True)


def wxyz_to_xyzw(q: jax.Array) -> jax.Array:
    """robosuite's and robomimic's quaternion order."""
    return jnp.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def xyzw_to_wxyz(q: jax.Array) -> jax.Array:
    return jnp.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def angle_between(a: jax.Array, b: jax.Array) -> jax.Array:
    """The angle (rad, in [0, pi]) of the rotation from quaternion ``a`` to ``b`` (..., 4), either sign of either."""
    return 2.0 * jnp.arccos(jnp.clip(jnp.abs(jnp.sum(a * b, axis=-1)), 0.0, 1.0))


def orientation_error(target: jax.Array, current: jax.Array) -> jax.Array:
    """robosuite's OSC orientation error between rotation matrices (3, 3): half the sum of column cross products."""
    return 0.5 * jnp.sum(jnp.cross(current.T, target.T), axis=0)

"""Flow-matching pieces of a flow policy (the paper's real-robot policy): the velocity loss and the Euler sampler.

Shapes:
    B   batch (envs or samples)
    H   action prediction horizon (chunk length)
    A   action dimension
    Do  observation dimension
    F   Euler steps (10); the flow time tau runs 0 (noise) .. 1 (the action)

A velocity field has a denoiser's signature: ``velocity(params, a_tau (B, H, A), tau (B,), obs (B, Do))``.
The networks embed their time input sinusoidally at the scale of DDPM step indices (0..20), so tau enters
as ``tau * TIME_SCALE``.

Conventions. The path is the linear interpolation a_tau = tau * a + (1 - tau) * eps from noise (tau = 0) to
the action (tau = 1), sampled by a_{tau + dtau} = a_tau + dtau * v. The paper writes that path and that
sampler beside a velocity target eps - a, which would integrate away from the action; the target that
matches its path and sampler, and that we train, is the path's derivative, a - eps.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

Velocity = Callable[[Any, jax.Array, jax.Array, jax.Array], jax.Array]
TIME_SCALE = 20.0


def interpolate(actions: jax.Array, noise: jax.Array, tau: jax.Array) -> jax.Array:
    """a_tau = tau * a + (1 - tau) * eps, for per-sample tau (B,)."""
    tau = tau.reshape(tau.shape + (1,) * (actions.ndim - tau.ndim))
    return tau * actions + (1.0 - tau) * noise


def velocity_error(velocity: Velocity, params: Any, actions: jax.Array, obs: jax.Array, noise: jax.Array,
                   tau: jax.Array) -> jax.Array:
    """Per-sample squared error (B,) of the velocity at a_tau against the target a - eps, averaged over H and A."""
    predicted = velocity(params, interpolate(actions, noise, tau), tau * TIME_SCALE, obs)
    return jnp.mean((predicted - (actions - noise)) ** 2, axis=tuple(range(1, actions.ndim)))


def velocity_loss(velocity: Velocity, params: Any, actions: jax.Array, obs: jax.Array, key: jax.Array) -> jax.Array:
    """The flow-matching loss: E_{tau ~ U(0, 1), eps ~ N(0, I)} ||v(a_tau, tau) - (a - eps)||^2 (per element)."""
    key_tau, key_noise = jax.random.split(key)
    tau = jax.random.uniform(key_tau, actions.shape[:1], actions.dtype)
    noise = jax.random.normal(key_noise, actions.shape, actions.dtype)
    return jnp.mean(velocity_error(velocity, params, actions, obs, noise, tau))


def euler_sample(velocity: Velocity, params: Any, obs: jax.Array, key: jax.Array, *, horizon: int, action_dim: int,
                 steps: int = 10) -> tuple[jax.Array, jax.Array]:
    """Action chunks (B, H, A), clipped to [-1, 1], and the Euler path (B, F + 1, H, A) from the noise
    (path[:, 0]) to the chunk (path[:, -1])."""
    noise = jax.random.normal(key, (obs.shape[0], horizon, action_dim), obs.dtype)
    dtau = 1.0 / steps

    def step(a, i):
        tau = jnp.full(obs.shape[:1], i * dtau, obs.dtype)
        a = a + dtau * velocity(params, a, tau * TIME_SCALE, obs)
        return a, a

    final, path = jax.lax.scan(step, noise, jnp.arange(steps))
    chunk = jnp.clip(final, -1.0, 1.0)
    return chunk, jnp.concatenate([noise[None], path[:-1], chunk[None]], axis=0).swapaxes(0, 1)

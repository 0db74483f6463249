"""DDPM pieces of a diffusion policy and the denoising MDP that DPPO fine-tunes.

Shapes:
    B   batch (envs or samples)
    H   action prediction horizon (chunk length)
    A   action dimension
    Do  observation dimension
    K   denoising steps (20); step index t runs K-1 (pure noise) .. 0 (the action)
    Kf  fine-tuned denoising steps (the last Kf of the K, t = Kf-1 .. 0)

A denoiser is any ``denoise(params, x_t (B, H, A), t (B,), obs (B, Do)) -> eps (B, H, A)``.
Actions live in the normalised box [-1, 1]^A.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import jax
import jax.numpy as jnp
from flax import struct

Denoiser = Callable[[Any, jax.Array, jax.Array, jax.Array], jax.Array]
NOISE_CLIP = 3.0  # DPPO clips the sampling noise to +-3 std
LOG_PROB_CLIP = (-5.0, 2.0)


@struct.dataclass
class Schedule:
    """Per-step DDPM coefficients, each of shape (K,), indexed by t."""

    betas: jax.Array
    alphas_cumprod: jax.Array
    alphas_cumprod_prev: jax.Array
    posterior_variance: jax.Array
    posterior_log_variance: jax.Array  # log of the variance, clipped away from log(0) at t = 0
    mean_coef_x0: jax.Array
    mean_coef_xt: jax.Array

    @property
    def num_steps(self) -> int:
        return self.betas.shape[0]


def cosine_schedule(num_steps: int = 20, s: float = 0.008) -> Schedule:
    """DPPO's cosine schedule: x = linspace(0, K+1, K+1), abar = cos^2(((x/(K+1)) + s)/(1+s) pi/2)."""
    steps = num_steps + 1
    x = jnp.linspace(0.0, steps, steps, dtype=jnp.float64 if jax.config.jax_enable_x64 else jnp.float32)
    abar = jnp.cos(((x / steps) + s) / (1.0 + s) * math.pi * 0.5) ** 2
    abar = abar / abar[0]
    betas = jnp.clip(1.0 - abar[1:] / abar[:-1], 0.0, 0.999)
    alphas = 1.0 - betas
    alphas_cumprod = jnp.cumprod(alphas)
    alphas_cumprod_prev = jnp.concatenate([jnp.ones((1,), betas.dtype), alphas_cumprod[:-1]])
    posterior_variance = betas * (1.0 - alphas_cumprod_prev) / (1.0 - alphas_cumprod)
    return Schedule(
        betas=betas,
        alphas_cumprod=alphas_cumprod,
        alphas_cumprod_prev=alphas_cumprod_prev,
        posterior_variance=posterior_variance,
        posterior_log_variance=jnp.log(jnp.clip(posterior_variance, 1e-20)),
        mean_coef_x0=betas * jnp.sqrt(alphas_cumprod_prev) / (1.0 - alphas_cumprod),
        mean_coef_xt=(1.0 - alphas_cumprod_prev) * jnp.sqrt(alphas) / (1.0 - alphas_cumprod),
    )


def _per_sample(coef: jax.Array, t: jax.Array, x: jax.Array) -> jax.Array:
    return coef[t].reshape(t.shape + (1,) * (x.ndim - t.ndim))


def q_sample(schedule: Schedule, x0: jax.Array, t: jax.Array, noise: jax.Array) -> jax.Array:
    """x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) noise, for per-sample t (B,)."""
    abar = _per_sample(schedule.alphas_cumprod, t, x0)
    return jnp.sqrt(abar) * x0 + jnp.sqrt(1.0 - abar) * noise


def eps_loss(denoise: Denoiser, params: Any, schedule: Schedule, x0: jax.Array, obs: jax.Array,
             key: jax.Array) -> jax.Array:
    """The DDPM epsilon-prediction loss with t ~ U{0..K-1} per sample."""
    key_t, key_noise = jax.random.split(key)
    t = jax.random.randint(key_t, x0.shape[:1], 0, schedule.num_steps)
    noise = jax.random.normal(key_noise, x0.shape, x0.dtype)
    return jnp.mean((denoise(params, q_sample(schedule, x0, t, noise), t, obs) - noise) ** 2)


def posterior_mean_std(schedule: Schedule, x_t: jax.Array, t: jax.Array, eps: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Mean and std of p(x_{t-1} | x_t): x0 recovered from eps and clipped to [-1, 1], then DDPM's posterior."""
    abar = _per_sample(schedule.alphas_cumprod, t, x_t)
    x0 = jnp.clip((x_t - jnp.sqrt(1.0 - abar) * eps) / jnp.sqrt(abar), -1.0, 1.0)
    mean = _per_sample(schedule.mean_coef_x0, t, x_t) * x0 + _per_sample(schedule.mean_coef_xt, t, x_t) * x_t
    std = jnp.exp(0.5 * _per_sample(schedule.posterior_log_variance, t, x_t))
    return mean, std


def _denoise_steps(denoise: Denoiser, params: Any, schedule: Schedule, obs: jax.Array, x: jax.Array,
                   timesteps: jax.Array, key: jax.Array, min_std: float, deterministic: bool):
    """Runs the reverse steps ``timesteps`` (descending) from x; returns the final x and every step's output."""

    def step(x, inputs):
        t, step_key = inputs
        t_b = jnp.full(x.shape[:1], t)
        mean, std = posterior_mean_std(schedule, x, t_b, denoise(params, x, t_b, obs))
        if deterministic:  # evaluation: the DDPM chain, with no noise on the final step
            std = jnp.where(t == 0, 0.0, std)
        else:  # rollouts: every step's std floored at min_std (DPPO's exploration noise)
            std = jnp.maximum(std, min_std)
        noise = jnp.clip(jax.random.normal(step_key, x.shape, x.dtype), -NOISE_CLIP, NOISE_CLIP)
        x = mean + std * noise
        x = jnp.where(t == 0, jnp.clip(x, -1.0, 1.0), x)
        return x, x

    return jax.lax.scan(step, x, (timesteps, jax.random.split(key, timesteps.shape[0])))


def sample_chain(denoise: Denoiser, frozen_params: Any, finetuned_params: Any, schedule: Schedule,
                 obs: jax.Array, key: jax.Array, *, horizon: int, action_dim: int, finetuned_steps: int,
                 min_std: float = 0.05, deterministic: bool = False) -> tuple[jax.Array, jax.Array]:
    """Samples action chunks (B, H, A) and the fine-tuned chain (B, Kf + 1, H, A).

    The first K - Kf steps use the frozen pre-trained parameters, the last Kf the trainable copy.
    chain[:, 0] is the input of the first fine-tuned step and chain[:, -1] the action.
    """
    num_steps = schedule.num_steps
    if not 1 <= finetuned_steps <= num_steps:
        raise ValueError(f"finetuned_steps must be in [1, {num_steps}], got {finetuned_steps}")
    key_init, key_frozen, key_ft = jax.random.split(key, 3)
    x = jax.random.normal(key_init, (obs.shape[0], horizon, action_dim), obs.dtype)
    frozen_t = jnp.arange(num_steps - 1, finetuned_steps - 1, -1)
    if frozen_t.shape[0]:
        x, _ = _denoise_steps(denoise, frozen_params, schedule, obs, x, frozen_t, key_frozen, min_std, deterministic)
    start = x
    x, outputs = _denoise_steps(denoise, finetuned_params, schedule, obs, x, jnp.arange(finetuned_steps - 1, -1, -1),
                                key_ft, min_std, deterministic)
    chain = jnp.concatenate([start[None], outputs], axis=0).swapaxes(0, 1)
    return x, chain


def step_log_prob(denoise: Denoiser, params: Any, schedule: Schedule, obs: jax.Array, x_prev: jax.Array,
                  x_next: jax.Array, t: jax.Array, *, min_std: float, exec_horizon: int, clip: bool = True) -> jax.Array:
    """log N(x_next; mu(x_prev, t), max(std_t, min_std)^2) per sample (B,).

    Per element clipped to [-5, 2] (DPPO's ratio; ``clip=False`` for a likelihood to maximise, whose gradient
    the clip would cut where the fit is worst), then averaged over the first ``exec_horizon`` steps and the
    action dimensions (DPPO: the mean keeps the scale independent of H and A).
    """
    mean, std = posterior_mean_std(schedule, x_prev, t, denoise(params, x_prev, t, obs))
    std = jnp.maximum(std, min_std)
    log_prob = -0.5 * ((x_next - mean) / std) ** 2 - jnp.log(std) - 0.5 * math.log(2.0 * math.pi)
    if clip:
        log_prob = jnp.clip(log_prob, *LOG_PROB_CLIP)
    return log_prob[:, :exec_horizon].mean(axis=(-2, -1))


def chain_log_prob(denoise: Denoiser, params: Any, schedule: Schedule, obs: jax.Array, chain: jax.Array, *,
                   min_std: float, exec_horizon: int) -> jax.Array:
    """Log-probs (B, Kf) of every fine-tuned step of chains (B, Kf + 1, H, A); column k is step t = Kf-1-k."""
    finetuned_steps = chain.shape[1] - 1

    def one(k):
        t = jnp.full(obs.shape[:1], finetuned_steps - 1 - k)
        return step_log_prob(denoise, params, schedule, obs, chain[:, k], chain[:, k + 1], t,
                             min_std=min_std, exec_horizon=exec_horizon)

    return jax.vmap(one, out_axes=1)(jnp.arange(finetuned_steps))

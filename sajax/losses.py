"""DPPO's advantage estimate and loss: pure functions of arrays and parameters.

Shapes:
    T   chunk steps per env in a rollout (one DPPO "env step" executes a whole action chunk)
    N   parallel envs
    B   minibatch of (chunk step, denoising step) pairs
    H   action horizon; Ha executed actions per chunk (Ha <= H); A action dimension
    Do  observation dimension
    Kf  fine-tuned denoising steps; k = 0 is the noisiest fine-tuned step, k = Kf-1 the last
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
from flax import struct

from sajax import diffusion


def gae(rewards: jax.Array, values: jax.Array, dones: jax.Array, truncations: jax.Array, last_value: jax.Array,
        gamma: float, lam: float, *, final_values: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Generalised advantage estimation over time-major (T, N) arrays; returns (advantages, returns).

    dones[t]: the episode terminated after step t (success): no bootstrap.
    truncations[t]: it hit the time limit after step t: bootstrap from final_values[t] = V(s_{t+1}) of the
    state before the auto-reset (values[t + 1] already belongs to the next episode).
    last_value: V of the state after the last step (N,).
    Advantages never flow across an episode boundary.
    """
    dones = dones.astype(values.dtype)
    truncations = truncations.astype(values.dtype) * (1.0 - dones)
    next_values = jnp.concatenate([values[1:], last_value[None]], axis=0)
    next_values = truncations * final_values + (1.0 - truncations) * next_values
    deltas = rewards + gamma * (1.0 - dones) * next_values - values
    carry_on = (1.0 - dones) * (1.0 - truncations)

    def backward(advantage, inputs):
        delta, keep = inputs
        advantage = delta + gamma * lam * keep * advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(last_value), (deltas, carry_on), reverse=True)
    return advantages, advantages + values


def clip_schedule(k: jax.Array, finetuned_steps: int, clip_min: float = 1e-3, clip_max: float = 1e-2,
                  rate: float = 3.0) -> jax.Array:
    """PPO clip eps_k from clip_min at the noisiest fine-tuned step (k = 0) to clip_max at the last (k = Kf-1)."""
    tau = k / max(finetuned_steps - 1, 1)
    return clip_min + (clip_max - clip_min) * jnp.expm1(rate * tau) / jnp.expm1(rate)


@struct.dataclass
class DenoisingBatch:
    """One (chunk step, denoising step) pair per row."""

    obs: jax.Array  # (B, Do) normalised observation
    x_prev: jax.Array  # (B, H, A) input of the denoising step
    x_next: jax.Array  # (B, H, A) its sampled output
    k: jax.Array  # (B,) fine-tuned step index, 0 = noisiest
    old_log_prob: jax.Array  # (B,)
    advantage: jax.Array  # (B,) the chunk's GAE advantage, shared by its denoising steps
    target_return: jax.Array  # (B,)


@dataclasses.dataclass(frozen=True)
class DPPOLossConfig:
    """The loss's knobs; ``dppo.make_finetune`` fills the first three from the PolicySpec."""

    finetuned_steps: int = 10
    exec_horizon: int = 8
    min_std: float = 0.05
    clip_min: float = 1e-3
    clip_max: float = 1e-2
    clip_rate: float = 3.0
    gamma_denoise: float = 0.99
    value_coef: float = 0.5
    normalise_advantage: bool = True


def dppo_loss(params: dict[str, Any], batch: DenoisingBatch, *, denoise: diffusion.Denoiser,
              value_fn: Callable[[Any, jax.Array], jax.Array], schedule: diffusion.Schedule,
              cfg: DPPOLossConfig) -> tuple[jax.Array, dict[str, jax.Array]]:
    """PPO on the denoising MDP; ``params = {"actor": fine-tuned denoiser params, "critic": ...}``.

    Returns (policy loss + value_coef * value loss, metrics).
    """
    t = cfg.finetuned_steps - 1 - batch.k
    log_prob = diffusion.step_log_prob(denoise, params["actor"], schedule, batch.obs, batch.x_prev, batch.x_next, t,
                                       min_std=cfg.min_std, exec_horizon=cfg.exec_horizon)
    log_ratio = log_prob - batch.old_log_prob
    ratio = jnp.exp(log_ratio)

    advantage = batch.advantage
    if cfg.normalise_advantage:
        advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
    advantage = advantage * cfg.gamma_denoise ** (cfg.finetuned_steps - batch.k - 1)
    eps = clip_schedule(batch.k, cfg.finetuned_steps, cfg.clip_min, cfg.clip_max, cfg.clip_rate)
    pg_loss = jnp.mean(jnp.maximum(-advantage * ratio, -advantage * jnp.clip(ratio, 1.0 - eps, 1.0 + eps)))

    value = value_fn(params["critic"], batch.obs)
    value_loss = 0.5 * jnp.mean((value - batch.target_return) ** 2)
    residual_var = jnp.var(batch.target_return - value)
    metrics = {
        "losses/pg": pg_loss,
        "losses/v": value_loss,
        "diag/approx_kl": jnp.mean(ratio - 1.0 - log_ratio),
        "diag/clipfrac": jnp.mean((jnp.abs(ratio - 1.0) > eps).astype(jnp.float32)),
        "diag/ratio": jnp.mean(ratio),
        "diag/explained_variance": 1.0 - residual_var / (jnp.var(batch.target_return) + 1e-8),
    }
    return pg_loss + cfg.value_coef * value_loss, metrics

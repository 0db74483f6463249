"""The policy as one static description: network, generative process, horizons, and how it acts and learns.

Shapes:
    B   batch of observations;  Do observation dim;  A action dim
    H   action prediction horizon;  Ha executed actions per chunk
    K   denoising steps;  Kf fine-tuned steps (DDPM);  F Euler steps (flow)
All inputs and outputs are normalised to [-1, 1]; ``data.Normaliser`` maps to and from env units.

Two kinds share the networks: "ddpm" (the paper's diffusion policy, which DPPO fine-tunes step by step) and
"flow" (linear-interpolation flow matching, the paper's real-robot policy, which PA-RL fine-tunes).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp

from sajax import diffusion, flow, networks
from sajax.errors import InputError


@dataclasses.dataclass(frozen=True)
class PolicySpec:
    obs_dim: int
    action_dim: int
    horizon: int = 16
    exec_horizon: int = 8
    denoising_steps: int = 20
    finetuned_steps: int = 10
    min_std: float = 0.05
    denoiser: str = "unet"  # "unet" (the paper's ConditionalUnet1D) or "mlp"
    channels: tuple[int, ...] = (40, 80)
    mlp_hidden: tuple[int, ...] = (256, 256, 256)
    mlp_obs_dims: tuple[int, ...] = ()  # the MLP's obs encoder (networks.MLPDenoiser.obs_dims); () feeds obs as is
    kind: str = "ddpm"  # "ddpm" (denoising diffusion) or "flow" (flow matching)
    flow_steps: int = 10  # Euler steps of a flow policy (the paper's 10)

    def __post_init__(self):
        if not 1 <= self.exec_horizon <= self.horizon:
            raise InputError(f"exec_horizon must be in [1, horizon={self.horizon}], got {self.exec_horizon}")
        if not 1 <= self.finetuned_steps <= self.denoising_steps:
            raise InputError(f"finetuned_steps must be in [1, {self.denoising_steps}], got {self.finetuned_steps}")
        if self.kind not in ("ddpm", "flow"):
            raise InputError(f"kind must be 'ddpm' or 'flow', got {self.kind!r}")
        if self.flow_steps < 1:
            raise InputError(f"flow_steps must be >= 1, got {self.flow_steps}")
        if self.denoiser not in ("unet", "mlp"):
            raise InputError(f"denoiser must be 'unet' or 'mlp', got {self.denoiser!r}")
        if self.denoiser == "unet" and self.horizon % 2 ** (len(self.channels) - 1):
            raise InputError(f"the U-Net halves the horizon {len(self.channels) - 1} times: horizon {self.horizon} "
                             "must be divisible by that")

    @property
    def module(self) -> nn.Module:
        if self.denoiser == "unet":
            return networks.ConditionalUnet1D(action_dim=self.action_dim, channels=self.channels)
        return networks.MLPDenoiser(action_dim=self.action_dim, hidden=self.mlp_hidden, obs_dims=self.mlp_obs_dims)

    @property
    def schedule(self) -> diffusion.Schedule:
        return diffusion.cosine_schedule(self.denoising_steps)

    def init(self, key: jax.Array) -> Any:
        return self.module.init(key, jnp.zeros((1, self.horizon, self.action_dim)), jnp.zeros((1,), jnp.int32),
                                jnp.zeros((1, self.obs_dim)))

    def denoise(self, params: Any, x: jax.Array, t: jax.Array, obs: jax.Array) -> jax.Array:
        return self.module.apply(params, x, t, obs)

    def bc_loss(self, params: Any, chunks: jax.Array, obs: jax.Array, key: jax.Array) -> jax.Array:
        """The pre-training loss on normalised chunks (B, H, A): DDPM's eps loss or the flow-matching velocity loss."""
        if self.kind == "flow":
            return flow.velocity_loss(self.denoise, params, chunks, obs, key)
        return diffusion.eps_loss(self.denoise, params, self.schedule, chunks, obs, key)

    def act(self, frozen_params: Any, finetuned_params: Any, obs: jax.Array, key: jax.Array, *,
            deterministic: bool = False) -> tuple[jax.Array, jax.Array]:
        """Action chunks (B, H, A) and their chains for observations (B, Do): DDPM's fine-tuned steps
        (B, Kf + 1, H, A), whose first K - Kf steps ran ``frozen_params``; a flow's Euler path (B, F + 1, H, A)
        under ``finetuned_params`` (a flow is deterministic given its noise: ``deterministic`` changes nothing)."""
        if self.kind == "flow":
            return flow.euler_sample(self.denoise, finetuned_params, obs, key, horizon=self.horizon,
                                     action_dim=self.action_dim, steps=self.flow_steps)
        return diffusion.sample_chain(self.denoise, frozen_params, finetuned_params, self.schedule, obs, key,
                                      horizon=self.horizon, action_dim=self.action_dim,
                                      finetuned_steps=self.finetuned_steps, min_std=self.min_std,
                                      deterministic=deterministic)

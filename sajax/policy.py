"""The diffusion policy as one static description: network, schedule, horizons, and how it acts.

Shapes:
    B   batch of observations;  Do observation dim;  A action dim
    H   action prediction horizon;  Ha executed actions per chunk
    K   denoising steps;  Kf fine-tuned steps
All inputs and outputs are normalised to [-1, 1]; ``data.Normaliser`` maps to and from env units.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp

from sajax import diffusion, networks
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

    def __post_init__(self):
        if not 1 <= self.exec_horizon <= self.horizon:
            raise InputError(f"exec_horizon must be in [1, horizon={self.horizon}], got {self.exec_horizon}")
        if not 1 <= self.finetuned_steps <= self.denoising_steps:
            raise InputError(f"finetuned_steps must be in [1, {self.denoising_steps}], got {self.finetuned_steps}")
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

    def act(self, frozen_params: Any, finetuned_params: Any, obs: jax.Array, key: jax.Array, *,
            deterministic: bool = False) -> tuple[jax.Array, jax.Array]:
        """Action chunks (B, H, A) and fine-tuned chains (B, Kf + 1, H, A) for observations (B, Do)."""
        return diffusion.sample_chain(self.denoise, frozen_params, finetuned_params, self.schedule, obs, key,
                                      horizon=self.horizon, action_dim=self.action_dim,
                                      finetuned_steps=self.finetuned_steps, min_std=self.min_std,
                                      deterministic=deterministic)

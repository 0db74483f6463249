"""Networks of the diffusion policy and the critic (flax linen: pure ``init`` / ``apply``).

Shapes:
    B   batch
    H   action horizon (the U-Net's sequence axis, channels-last)
    A   action dimension
    Do  observation dimension
    C   channels of a U-Net level

Every denoiser maps (x_t (B, H, A), t (B,), obs (B, Do)) -> eps (B, H, A).
"""

from __future__ import annotations

import math
from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


def mish(x: jax.Array) -> jax.Array:
    return x * jnp.tanh(jax.nn.softplus(x))


class SinusoidalEmbedding(nn.Module):
    dim: int

    def __call__(self, t: jax.Array) -> jax.Array:
        half = self.dim // 2
        freqs = jnp.exp(-math.log(10000.0) * jnp.arange(half) / (half - 1))
        angles = t.astype(jnp.float32)[:, None] * freqs[None, :]
        return jnp.concatenate([jnp.sin(angles), jnp.cos(angles)], axis=-1)


class TimeEmbedding(nn.Module):
    """Sinusoidal embedding and a two-layer MLP: dims [16, 64, 16] in the paper."""

    dims: Sequence[int] = (16, 64, 16)

    @nn.compact
    def __call__(self, t: jax.Array) -> jax.Array:
        x = SinusoidalEmbedding(self.dims[0])(t)
        x = mish(nn.Dense(self.dims[1])(x))
        return nn.Dense(self.dims[2])(x)


def _windows(x: jax.Array, kernel: int, stride: int, pad: tuple[int, int], dilation: int) -> jax.Array:
    """(B, H, C) -> (B, H', kernel, C): the input windows of a 1-D convolution, ``dilation - 1`` zeros first
    inserted between input steps (a transposed convolution's upsampling), then ``pad`` zeros at the ends."""
    if dilation > 1:
        batch, horizon, channels = x.shape
        spread = jnp.zeros((batch, horizon, dilation, channels), x.dtype).at[:, :, 0].set(x)
        x = spread.reshape(batch, horizon * dilation, channels)[:, : (horizon - 1) * dilation + 1]
    x = jnp.pad(x, ((0, 0), pad, (0, 0)))
    starts = x.shape[1] - kernel + 1
    return jnp.stack([x[:, i: i + starts: stride] for i in range(kernel)], axis=2)


class Conv1D(nn.Module):
    """A 1-D convolution on (B, H, C) as one matmul over its stacked input windows, with nn.Conv's parameters
    (kernel (K, C, F), bias (F,)) and results. Why not nn.Conv: XLA lowers these small convolutions, and above all
    their gradients inside the pre-training scan and vmapped over seeds (a batched kernel becomes a grouped
    convolution), to slow convolution kernels; as matmuls the U-Net's pre-training step trains about as fast
    as its arithmetic allows (docs/PERFORMANCE.md).
    ``transpose``: nn.ConvTranspose's upsampling by ``stride`` instead (its "SAME" output length H * stride)."""

    features: int
    kernel: int
    stride: int = 1
    transpose: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        w = self.param("kernel", nn.initializers.lecun_normal(), (self.kernel, x.shape[-1], self.features))
        b = self.param("bias", nn.initializers.zeros_init(), (self.features,))
        if self.transpose:  # lax.conv_transpose's "SAME" padding
            total = self.kernel + self.stride - 2
            before = self.kernel - 1 if self.stride > self.kernel - 1 else -(-total // 2)
            win = _windows(x, self.kernel, 1, (before, total - before), self.stride)
        else:  # a centred window (one more step after the centre for an even kernel), then every stride-th
            before = (self.kernel - 1) // 2
            win = _windows(x, self.kernel, self.stride, (before, self.kernel - 1 - before), 1)
        return jnp.einsum("bhkc,kcf->bhf", win, w) + b


class ConvBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish on (B, H, C)."""

    features: int
    kernel: int
    groups: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        x = Conv1D(self.features, self.kernel)(x)
        return mish(nn.GroupNorm(num_groups=self.groups)(x))


class FiLMResidualBlock(nn.Module):
    """Two conv blocks; the condition predicts a per-channel scale and bias after the first (FiLM)."""

    features: int
    kernel: int = 5
    groups: int = 8

    @nn.compact
    def __call__(self, x: jax.Array, cond: jax.Array) -> jax.Array:
        h = ConvBlock(self.features, self.kernel, self.groups)(x)
        scale, bias = jnp.split(nn.Dense(2 * self.features)(mish(cond)), 2, axis=-1)
        h = scale[:, None, :] * h + bias[:, None, :]
        h = ConvBlock(self.features, self.kernel, self.groups)(h)
        skip = x if x.shape[-1] == self.features else Conv1D(self.features, 1)(x)
        return h + skip


class ConditionalUnet1D(nn.Module):
    """Diffusion Policy's 1-D U-Net: two FiLM residual blocks per down / mid / up level."""

    action_dim: int
    channels: Sequence[int] = (40, 80)
    time_dims: Sequence[int] = (16, 64, 16)
    kernel: int = 5
    groups: int = 8

    @nn.compact
    def __call__(self, x: jax.Array, t: jax.Array, obs: jax.Array) -> jax.Array:
        cond = jnp.concatenate([TimeEmbedding(self.time_dims)(t), obs], axis=-1)
        block = lambda c: FiLMResidualBlock(c, self.kernel, self.groups)  # noqa: E731
        skips = []
        for level, c in enumerate(self.channels):
            x = block(c)(block(c)(x, cond), cond)
            skips.append(x)
            if level < len(self.channels) - 1:
                x = Conv1D(c, 3, stride=2)(x)
        mid = self.channels[-1]
        x = block(mid)(block(mid)(x, cond), cond)
        for level, c in reversed(list(enumerate(self.channels[:-1]))):
            if x.shape[1] != skips[level].shape[1]:
                x = Conv1D(x.shape[-1], 4, stride=2, transpose=True)(x)
            x = jnp.concatenate([x, skips[level]], axis=-1)
            x = block(c)(block(c)(x, cond), cond)
        x = ConvBlock(self.channels[0], self.kernel, self.groups)(x)
        return Conv1D(self.action_dim, 1)(x)


class MLPDenoiser(nn.Module):
    """A residual-free MLP on [flattened x_t, obs, time embedding]: cheap, for small tasks. With ``obs_dims``
    the obs first passes an MLP of those widths (Mish between them; DPPO's robomimic MLPs: [512, 64]), so
    that the obs is not a small part of one wide first layer."""

    action_dim: int
    hidden: Sequence[int] = (256, 256, 256)
    time_dims: Sequence[int] = (16, 64, 16)
    obs_dims: Sequence[int] = ()

    @nn.compact
    def __call__(self, x: jax.Array, t: jax.Array, obs: jax.Array) -> jax.Array:
        batch, horizon, _ = x.shape
        for i, width in enumerate(self.obs_dims):
            obs = nn.Dense(width)(mish(obs) if i else obs)
        h = jnp.concatenate([x.reshape(batch, -1), obs, TimeEmbedding(self.time_dims)(t)], axis=-1)
        for width in self.hidden:
            h = mish(nn.Dense(width)(h))
        return nn.Dense(horizon * self.action_dim)(h).reshape(batch, horizon, self.action_dim)


class Critic(nn.Module):
    """V(s): an MLP [256, 256, 256] with Mish, one scalar per observation."""

    hidden: Sequence[int] = (256, 256, 256)

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        h = obs
        for width in self.hidden:
            h = mish(nn.Dense(width)(h))
        return nn.Dense(1)(h)[..., 0]

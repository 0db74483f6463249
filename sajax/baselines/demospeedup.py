"""DemoSpeedup (Guo et al. 2025) as the paper's baseline: per-frame tempos from a proxy policy's action entropy.

Shapes:
    N   demo frames (all demos);  T frames of one demo
    M   action chunks sampled from the proxy per frame;  Ha executed actions;  A action dim

1. A proxy policy (pre-trained without acceleration) samples M chunks at every demo frame.
2. The entropy of its executed actions is estimated with a Gaussian KDE (Scott's bandwidth).
3. Each demo's frames are clustered by HDBSCAN on (normalised time, entropy); a cluster whose mean entropy
   is below the threshold is precise (tempo v_low), otherwise casual (v_high). Frames HDBSCAN leaves as
   noise take the label of the nearest clustered frame in time.
The policy is then pre-trained with each chunk accelerated by the tempo of its first frame, and fine-tuned.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from sajax.data import ChunkDataset
from sajax.policy import PolicySpec


@dataclasses.dataclass(frozen=True)
class DemoSpeedupConfig:
    samples: int = 32  # chunks sampled from the proxy per frame
    min_cluster_size: int = 5  # HDBSCAN (the paper's for the manipulation tasks; the maze's is 3)
    entropy_threshold: float = 1.0
    v_low: float = 2.0  # tempo of precise segments
    v_high: float = 3.0  # tempo of casual segments


def kde_entropy(samples: jax.Array) -> jax.Array:
    """Entropy estimate -mean log p_kde(x_i) of samples (M, D) under a Gaussian KDE with Scott's bandwidth."""
    m, d = samples.shape
    bandwidth = jnp.maximum(samples.std(axis=0), 1e-3) * m ** (-1.0 / (d + 4))
    z = (samples[:, None, :] - samples[None, :, :]) / bandwidth
    log_kernel = -0.5 * (z**2).sum(-1) - jnp.log(bandwidth).sum() - 0.5 * d * math.log(2 * math.pi)
    log_density = jax.scipy.special.logsumexp(log_kernel, axis=1) - math.log(m)
    return -log_density.mean()


def action_entropy(policy: PolicySpec, params: Any, dataset: ChunkDataset, key: jax.Array, samples: int,
                   batch: int = 256) -> np.ndarray:
    """Per-frame entropy (N,) of the proxy's executed actions (normalised units)."""

    @jax.jit
    def entropies(obs, key):
        keys = jax.random.split(key, samples)
        chunks = jax.vmap(lambda k: policy.act(params, params, obs, k)[0])(keys)  # (M, B, H, A)
        executed = chunks[:, :, : policy.exec_horizon].reshape(samples, obs.shape[0], -1)
        return jax.vmap(kde_entropy, in_axes=1)(executed)

    out = []
    for start in range(0, dataset.size, batch):
        obs = dataset.obs[start:start + batch]
        pad = batch - obs.shape[0]
        obs = jnp.concatenate([obs, jnp.repeat(obs[-1:], pad, axis=0)]) if pad else obs  # one compiled shape
        out.append(np.asarray(entropies(obs, jax.random.fold_in(key, start)))[: batch - pad])
    return np.concatenate(out)


def segment_tempos(entropy: np.ndarray, cfg: DemoSpeedupConfig) -> np.ndarray:
    """Tempos (T,) of one demo's frames from their entropies (T,)."""
    from sklearn.cluster import HDBSCAN

    t = np.linspace(0.0, 1.0, len(entropy))
    precise = entropy < cfg.entropy_threshold
    if len(entropy) > cfg.min_cluster_size:
        labels = HDBSCAN(min_cluster_size=cfg.min_cluster_size, copy=True).fit_predict(np.stack([t, entropy], axis=1))
        clustered = np.flatnonzero(labels >= 0)
        if len(clustered):
            nearest = clustered[np.abs(np.arange(len(t))[:, None] - clustered[None, :]).argmin(axis=1)]
            labels = labels[nearest]
            means = {c: entropy[labels == c].mean() for c in np.unique(labels)}
            precise = np.asarray([means[c] < cfg.entropy_threshold for c in labels])
    return np.where(precise, cfg.v_low, cfg.v_high).astype(np.float32)


def frame_tempos(policy: PolicySpec, proxy_params: Any, dataset: ChunkDataset, lengths: list[int], key: jax.Array,
                 cfg: DemoSpeedupConfig) -> tuple[np.ndarray, np.ndarray]:
    """(tempo (N,), entropy (N,)) for every demo frame, demo by demo."""
    entropy = action_entropy(policy, proxy_params, dataset, key, cfg.samples)
    bounds = np.cumsum([0] + list(lengths))
    tempo = np.concatenate([segment_tempos(entropy[a:b], cfg) for a, b in zip(bounds[:-1], bounds[1:])])
    return tempo, entropy

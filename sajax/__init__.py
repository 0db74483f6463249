"""sajax: SpeedAug (tempo-enriched diffusion policies + DPPO fine-tuning) in JAX."""

from sajax import platform as _platform

_platform.apply_cpu_fusion_fix()  # before anything below imports and starts JAX

from sajax.diffusion import chain_log_prob, cosine_schedule, eps_loss, q_sample, sample_chain, step_log_prob
from sajax.losses import DenoisingBatch, DPPOLossConfig, clip_schedule, dppo_loss, gae
from sajax.networks import ConditionalUnet1D, Critic, MLPDenoiser
from sajax.policy import PolicySpec
from sajax.tempo import accel, sample_tempo

__all__ = [
    "accel", "sample_tempo", "cosine_schedule", "q_sample", "eps_loss", "sample_chain", "step_log_prob",
    "chain_log_prob", "gae", "dppo_loss", "clip_schedule", "DenoisingBatch", "DPPOLossConfig", "ConditionalUnet1D",
    "MLPDenoiser", "Critic", "PolicySpec",
]

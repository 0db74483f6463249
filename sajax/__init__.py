"""sajax: SpeedAug (tempo-enriched diffusion policies + DPPO fine-tuning) in JAX."""

from sajax import platform as _platform

_platform.apply_cpu_fusion_fix()  # before anything below imports and starts JAX
_platform.enable_compilation_cache()

"""JAX environments for SpeedAug: pure ``reset(key)`` / ``step(state, action)`` over a State dataclass."""

from sajax import platform as _platform  # applies the CPU XLA fix before JAX starts

_platform.apply_cpu_fusion_fix()

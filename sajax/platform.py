"""Process-wide XLA settings that must be in place before JAX initialises a backend.

XLA's CPU fusion emitters make vmapped MJX steps several hundred times slower on CPU (about 480x for
64 vmapped Panda + cube envs on a 2-core machine; jax issue 33761, mujoco issue 2957). XLA reads
``XLA_FLAGS`` once, when the first backend starts, so the flag is appended at import time of ``sajax`` /
``envs``, before anything touches a device.

It is skipped where the CPU is not the platform (``JAX_PLATFORMS`` excludes it, or a GPU / TPU plugin
of jax is installed and ``JAX_PLATFORMS`` does not ask for the CPU), where the installed jaxlib does
not know the flag (XLA aborts on unknown flags; jaxlib 0.11 dropped it), when the user already chose a
value for it, and when ``SAJAX_KEEP_XLA_FLAGS=1`` asks us to leave ``XLA_FLAGS`` alone.
"""

from __future__ import annotations

import os
import sys
import warnings

CPU_FUSION_FLAG = "--xla_cpu_use_fusion_emitters=false"
OPT_OUT_VARIABLE = "SAJAX_KEEP_XLA_FLAGS"
LAST_JAXLIB_WITH_FLAG = (0, 10)  # measured: 0.10.2 takes the flag, 0.11.2 aborts on it


def _accelerator_plugin_installed() -> bool:
    from importlib import metadata

    names = (d.metadata["Name"] or "" for d in metadata.distributions())
    return any(n.lower().replace("_", "-").startswith(("jax-cuda", "jax-rocm", "libtpu")) for n in names)


def _jaxlib_knows_flag() -> bool:
    from importlib import metadata

    try:
        version = tuple(int(part) for part in metadata.version("jaxlib").split(".")[:2])
    except (metadata.PackageNotFoundError, ValueError):
        return False
    return version <= LAST_JAXLIB_WITH_FLAG


def _backends_started() -> bool:
    if "jax" not in sys.modules:
        return False
    from jax._src import xla_bridge

    return xla_bridge.backends_are_initialized()


def apply_cpu_fusion_fix() -> bool:
    """Appends ``CPU_FUSION_FLAG`` to ``XLA_FLAGS``; returns whether the flag is now requested."""
    flags = os.environ.get("XLA_FLAGS", "")
    if os.environ.get(OPT_OUT_VARIABLE, "0") not in ("", "0"):
        return CPU_FUSION_FLAG in flags
    platforms = [p for p in os.environ.get("JAX_PLATFORMS", "").lower().split(",") if p]
    if (platforms and "cpu" not in platforms) or (not platforms and _accelerator_plugin_installed()):
        return False
    if not _jaxlib_knows_flag():
        return False
    if "--xla_cpu_use_fusion_emitters" in flags:  # the user's explicit choice wins
        return CPU_FUSION_FLAG in flags
    if _backends_started():
        warnings.warn(
            "sajax was imported after JAX started its backends, so XLA_FLAGS can no longer take "
            f"{CPU_FUSION_FLAG}; MJX on CPU will be very slow. Import sajax (or envs) before using "
            "jax, or set XLA_FLAGS yourself.",
            RuntimeWarning,
            stacklevel=3,
        )
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {CPU_FUSION_FLAG}".strip()
    return True


def enable_compilation_cache() -> None:
    """Persists compiled programs across processes (repeated runs, tests): the command-line tools call it, a
    notebook or script of your own may. ``SAJAX_COMPILE_CACHE`` moves it from ~/.cache/sajax/xla,
    ``SAJAX_NO_COMPILE_CACHE=1`` turns it off."""
    if os.environ.get("SAJAX_NO_COMPILE_CACHE", "0") not in ("", "0"):
        return
    import jax

    cache_dir = os.environ.get("SAJAX_COMPILE_CACHE", os.path.expanduser("~/.cache/sajax/xla"))
    jax.config.update("jax_compilation_cache_dir", cache_dir)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

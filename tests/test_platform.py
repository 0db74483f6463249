"""The CPU XLA fix is applied by the package itself, before JAX starts."""

import json
import os
import subprocess
import sys

import pytest

FLAG = "--xla_cpu_use_fusion_emitters=false"
# The probe starts the CPU backend after the import: XLA aborts on flags it does not know, so a
# probe that prints proves the flag was parsed by the backend, not only placed in the environment.
PROBE = (
    "import os, json, {module}, jax; jax.numpy.ones(1).block_until_ready();"
    "print(json.dumps({{'flags': os.environ.get('XLA_FLAGS', '')}}))"
)


def probe(module: str, **env: str) -> str:
    child_env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "SAJAX_KEEP_XLA_FLAGS", "JAX_PLATFORMS")}
    child_env.update(env)
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(module=module)], env=child_env, check=True, capture_output=True, text=True
    ).stdout
    return json.loads(out.strip().splitlines()[-1])["flags"]


@pytest.mark.parametrize("module", ["sajax", "envs"])
def test_flag_is_added_on_import(module):
    assert FLAG in probe(module).split()


def test_user_flags_are_kept():
    flags = probe("sajax", XLA_FLAGS="--xla_force_host_platform_device_count=2").split()
    assert flags == ["--xla_force_host_platform_device_count=2", FLAG]


def test_user_choice_of_the_flag_wins():
    assert probe("sajax", XLA_FLAGS="--xla_cpu_use_fusion_emitters=true") == "--xla_cpu_use_fusion_emitters=true"


def test_opt_out_leaves_flags_alone():
    assert probe("sajax", SAJAX_KEEP_XLA_FLAGS="1") == ""


def test_late_import_warns():
    code = "import jax; jax.numpy.ones(1).block_until_ready(); import warnings; warnings.simplefilter('error'); import sajax"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env={k: v for k, v in os.environ.items() if k != "XLA_FLAGS"})
    assert result.returncode != 0 and "imported after JAX started" in result.stderr


def test_import_changes_no_other_process_wide_setting(tmp_path):
    """Beyond the CPU flag, importing sajax and drawing its plots leave JAX's compilation cache and matplotlib's
    backend as they were (the command-line tools turn the cache on)."""
    code = ("import json, matplotlib; backend = matplotlib.get_backend(); import sajax, jax; "
            "from sajax import report; "
            f"report.plot_curves({str(tmp_path / 'c.png')!r}, {{'m': [[{{'env_steps': 0, 'success_rate': 1.0, "
            "'execution_time': 2.0}]]}, 't'); "
            "print(json.dumps([jax.config.jax_compilation_cache_dir, backend == matplotlib.get_backend()]))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                         env={k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}).stdout
    assert json.loads(out.strip().splitlines()[-1]) == [None, True]
    assert (tmp_path / "c.png").stat().st_size > 0

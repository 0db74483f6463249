"""1 device and 4 devices (forced CPU devices) give the same fine-tuning results, to float tolerance."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sajax  # noqa: F401
from sajax import sharding
from sajax.errors import InputError


@pytest.mark.slow
def test_one_and_four_devices_agree():
    env = dict(os.environ, XLA_FLAGS=f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=4",
               JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, os.path.join(os.path.dirname(__file__), "sharded_finetune.py")], env=env,
                         check=True, capture_output=True, text=True, cwd=os.path.dirname(os.path.dirname(__file__)))
    runs = json.loads(out.stdout.strip().splitlines()[-1])
    assert runs["1x1"]["devices"] == 1 and runs["4x1"]["devices"] == 4 and runs["4x2"]["devices"] == 4
    for name in ("4x1", "4x2", "2x2"):
        assert runs[name]["env_steps"] == runs["1x1"]["env_steps"]
        # Cross-device reductions sum in another order; 80 Adam steps (which divide by the gradient's own
        # scale) grow those 1e-7 differences to ~1e-4 of a parameter sum (measured), hence the tolerance.
        np.testing.assert_allclose(runs[name]["params"], runs["1x1"]["params"], rtol=2e-3, atol=2e-3)


def test_mesh_sizes_are_checked():
    mesh = sharding.make_mesh(1)
    assert dict(mesh.shape) == {"seed": 1, "env": 1}
    with pytest.raises(InputError, match="devices"):
        sharding.make_mesh(64)
    with pytest.raises(InputError, match="seed_shards"):
        sharding.make_mesh(1, seed_shards=2)

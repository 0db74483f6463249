"""The README's library example runs as written, at smaller sizes (so an API change cannot leave it stale)."""

import pathlib
import re

import numpy as np
import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"

# Each size in the example and what the test runs instead; every one must still be in the README.
SMALLER = {
    "maze.make_demos(100, seed=0)": "maze.make_demos(6, seed=0, progress=False)",
    "PretrainConfig(steps=3000, lr=1e-3)": "PretrainConfig(steps=100, steps_per_call=50, lr=1e-3)",
    "jnp.ones(2), v_hi)": "jnp.ones(2), v_hi, progress=False)",
    "dppo.DPPOConfig()": "dppo.DPPOConfig(num_envs=8, steps_per_iter=2, epochs=1, minibatch_size=40)",
    "range(50)": "range(1)",
    "f, a, k, 400)": "f, a, k, 8)",
}


def library_example() -> str:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) == 1, "the README should hold one python block: the library example"
    return blocks[0]


@pytest.mark.slow  # about 35 s on 2 cores, compiling the maze's pre-training, DPPO iteration and evaluation
def test_readme_library_example_runs():
    code = library_example()
    for size, smaller in SMALLER.items():
        assert size in code, f"the README's example no longer contains {size!r}: update tests/test_readme.py"
        code = code.replace(size, smaller)
    scope: dict = {}
    exec(compile(code, str(README), "exec"), scope)
    result = scope["result"]
    assert np.shape(result["success_rate"]) == (2,)  # one per lane: SpeedAug and No-Accel
    assert np.all((0 <= np.asarray(result["success_rate"])) & (np.asarray(result["success_rate"]) <= 1))

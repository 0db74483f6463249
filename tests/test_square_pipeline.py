"""Square's pipeline at a CPU size and its demonstrator recorded: the file's programs run 25 physics substeps per
control step and take minutes to compile, so they sit apart from test_square.py, on a pytest worker of their own."""

import os

import jax
import numpy as np
import pytest

import sajax  # noqa: F401
from envs import panda, square
from experiments import square_stages


@pytest.fixture(scope="module")
def env():
    return square.Square()


@pytest.mark.slow
def test_square_experiment_smoke(tmp_path, monkeypatch):
    """python experiments/square_dppo.py --smoke, in process: scripted demos, pre-training, DPPO, evaluation."""
    from sajax import data, experiment, pipeline, runconfig

    monkeypatch.chdir(tmp_path)
    args = runconfig.Args(method=("speedaug", "noaccel"), seeds=1, smoke=True, out=str(tmp_path / "out"), progress=False)
    results = pipeline.run(experiment.load("square"), runconfig.resolve(experiment.load("square"), args))
    assert os.path.getsize(tmp_path / "out" / "summary.md") > 0
    assert [p["iteration"] for p in results["runs"]["noaccel"][0]["curve"]] == [0, 1, 2]
    (demo_file,) = (tmp_path / "runs" / "demos").glob("square_*_smoke.hdf5")
    demos = data.load_demos(str(demo_file), panda.OBS_KEYS)
    lengths = [len(d["actions"]) for d in demos]
    assert len(demos) == 4 and 110 <= np.mean(lengths) <= 190, lengths  # robomimic's Square demos: ~151 steps
    for demo in demos:
        assert np.abs(np.diff(demo["actions"][:, :6], axis=0)).max() < 0.3  # smooth targets, no axis-angle flips
    # square_stages.py reads the run back from its config.json and pre-training checkpoint alone
    lanes, env, policy, params, _, steps = square_stages.pretrained_lanes(str(tmp_path / "out"), None)
    assert lanes == [("speedaug", 0), ("noaccel", 0)] and steps == 100 and env.time_limit == 40
    assert jax.tree.leaves(params)[0].shape[0] == 2 and policy.denoiser == "mlp"

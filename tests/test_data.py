"""Demo files (robomimic layout) with clear errors, normalisers, speed-augmented chunk sampling."""

import h5py
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sajax  # noqa: F401
from sajax import data


def toy_demos():
    rng = np.random.default_rng(0)
    return [{"obs": rng.normal(size=(n, 3)).astype(np.float32),
             "actions": np.cumsum(np.ones((n, 2), np.float32), axis=0)} for n in (5, 7)]


def test_round_trip_and_robomimic_layout(tmp_path):
    path = str(tmp_path / "demos.hdf5")
    data.save_demos(path, toy_demos(), ("pos", "vel"), (2, 1))
    with h5py.File(path) as f:
        assert f["data/demo_1/obs/pos"].shape == (7, 2) and f["data/demo_1/actions"].shape == (7, 2)
        assert f["data/demo_0"].attrs["num_samples"] == 5
    loaded = data.load_demos(path)
    for a, b in zip(loaded, toy_demos()):
        np.testing.assert_array_equal(a["obs"], b["obs"])
        np.testing.assert_array_equal(a["actions"], b["actions"])


def test_actions_abs_is_preferred(tmp_path):
    path = str(tmp_path / "abs.hdf5")
    with h5py.File(path, "w") as f:
        f["data/demo_0/obs/x"] = np.zeros((3, 1))
        f["data/demo_0/actions"] = np.zeros((3, 2))  # delta actions of a human-collected file
        f["data/demo_0/actions_abs"] = np.ones((3, 2))
    assert data.load_demos(path)[0]["actions"].sum() == 6


@pytest.mark.parametrize("damage,message", [
    ("missing", "does not exist"),
    ("garbage", "not a readable HDF5"),
    ("empty", "no data/demo_"),
    ("no_actions", "lacks 'obs' or 'actions'"),
    ("wrong_key", "lacks keys"),
    ("nan", "NaN"),
    ("bad_shape", "expected \\(T, A\\)"),
])
def test_bad_demo_files_fail_in_one_line(tmp_path, damage, message):
    path = str(tmp_path / "bad.hdf5")
    if damage == "garbage":
        open(path, "wb").write(b"not hdf5 at all")
    elif damage != "missing":
        with h5py.File(path, "w") as f:
            f.create_group("data")
            if damage != "empty":
                f["data/demo_0/obs/pos"] = np.full((3, 2), np.nan if damage == "nan" else 0.0)
                if damage != "no_actions":
                    f["data/demo_0/actions"] = np.zeros(3) if damage == "bad_shape" else np.zeros((3, 2))
    with pytest.raises(data.DemoFileError, match=message) as err:
        data.load_demos(path, ("vel",) if damage == "wrong_key" else ("pos",))
    assert "\n" not in str(err.value)


def test_truncated_file_is_reported(tmp_path):
    path = str(tmp_path / "cut.hdf5")
    data.save_demos(path, toy_demos(), ("pos", "vel"), (2, 1))
    raw = open(path, "rb").read()
    open(path, "wb").write(raw[: len(raw) // 2])
    with pytest.raises(data.DemoFileError):
        data.load_demos(path)


def test_normaliser_maps_to_unit_box_and_back():
    x = np.random.default_rng(1).uniform(-3, 7, size=(100, 3)).astype(np.float32)
    x[:, 2] = 4.0  # a constant dimension must not divide by zero
    norm = data.Normaliser.fit(x)
    y = norm.normalise(jnp.asarray(x))
    assert float(y[:, :2].min()) == pytest.approx(-1) and float(y[:, :2].max()) == pytest.approx(1)
    assert np.isfinite(np.asarray(y)).all()
    np.testing.assert_allclose(norm.denormalise(y), x, rtol=1e-5, atol=1e-5)


def test_source_chunks_hold_the_last_action_of_their_demo():
    ds = data.ChunkDataset.from_demos(toy_demos())
    chunks = ds.source_chunks(jnp.asarray([3, 5]), 4)  # row 3 is t = 3 of demo 0 (length 5); row 5 starts demo 1
    raw = np.asarray(ds.action_norm.denormalise(chunks))
    np.testing.assert_allclose(raw[0, :, 0], [4, 5, 5, 5])
    np.testing.assert_allclose(raw[1, :, 0], [1, 2, 3, 4])


def test_speed_augmented_batch_spans_the_tempo_range():
    ds = data.ChunkDataset.from_demos(toy_demos())
    _, slow = ds.sample(jax.random.key(0), 64, 2, 6, jnp.float32(1.0), jnp.float32(1.0))
    _, fast = ds.sample(jax.random.key(0), 64, 2, 6, jnp.float32(3.0), jnp.float32(3.0))
    step = lambda c: np.asarray(ds.action_norm.denormalise(c))[:, 1, 0] - np.asarray(ds.action_norm.denormalise(c))[:, 0, 0]  # noqa: E731
    assert np.all(step(slow) <= 1 + 1e-5) and step(fast).max() == pytest.approx(3.0, abs=1e-4)


def test_stack_frames_pads_the_start_with_the_first_observation():
    demo = {"obs": np.arange(4, dtype=np.float32)[:, None] * [1.0, 10.0], "actions": np.zeros((4, 1), np.float32)}
    (stacked,) = data.stack_frames([demo], 3)
    np.testing.assert_array_equal(stacked["obs"][0], [0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(stacked["obs"][1], [0, 0, 0, 0, 1, 10])
    np.testing.assert_array_equal(stacked["obs"][3], [1, 10, 2, 20, 3, 30])  # oldest first, the current frame last
    assert data.stack_frames([demo], 1)[0] is demo
    with pytest.raises(ValueError, match="frames must be at least 1"):
        data.stack_frames([demo], 0)


def test_std_normaliser_is_not_set_by_outliers():
    """Min-max lets one outlying frame squeeze a dimension's other frames into a narrow band; "std" maps the
    mean to 0 and one standard deviation to 1 whatever the outliers."""
    x = np.random.default_rng(2).normal(5.0, 0.1, size=(1000, 1)).astype(np.float32)
    x[0] = 50.0
    minmax = np.asarray(data.Normaliser.fit(x).normalise(jnp.asarray(x)))
    std = data.Normaliser.fit(x[1:], "std")
    np.testing.assert_allclose(np.asarray(std.normalise(jnp.asarray([[5.0], [5.1]]))), [[-0.0], [1.0]], atol=0.1)
    assert minmax[1:].std() < 0.01 and np.asarray(std.normalise(jnp.asarray(x[1:]))).std() == pytest.approx(1, abs=1e-3)
    np.testing.assert_allclose(np.asarray(std.denormalise(std.normalise(jnp.asarray(x)))), x, rtol=1e-5)
    with pytest.raises(ValueError, match="unknown normaliser"):
        data.Normaliser.fit(x, "robust")
    assert data.ChunkDataset.from_demos(toy_demos(), "std").obs_norm.low.shape == (toy_demos()[0]["obs"].shape[1],)

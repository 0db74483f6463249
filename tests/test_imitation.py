"""experiments/imitation.py's bookkeeping: per-lane success, execution time, phases, how failures ended, success
by initial yaw, and the rollouts saved beside the JSON."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sajax  # noqa: F401
from envs import square
from experiments import imitation
from sajax import data, experiment
from sajax.errors import InputError


def rollout():
    """Four episodes: a success, a drop, one held to the end, one never lifted (2 chunks each)."""
    return {"success": np.asarray([True, False, False, False]), "length": np.asarray([100, 400, 400, 400]),
            "yaw": np.asarray([0.1, 0.2, np.pi, 2 * np.pi - 1e-3]),  # bins 0, 0, 6 and the last
            "reached": np.asarray([[True, True], [True, False], [True, True], [False, False]]),
            "lifted_at_end": np.asarray([False, False, True, False]),
            "closest": np.asarray([0.0, 0.04, 0.02, np.inf]),
            # where each left the object (x, y from the goal's centre, up from its rest; m): the held one on the peg's top
            "end_offset": np.asarray([[0.0, 0.0, 0.0], [0.1, 0.1, 0.0], [0.02, -0.001, 0.11], [0.2, 0.0, 0.0]]),
            "paths": np.zeros((4, 2, 3), np.float32), "alive": np.ones((4, 2), bool), "lifted": np.zeros((4, 2), bool),
            # (along, across, up m, turn rad) where each first closed the gripper; the last never closed it
            "grasp_offset": np.asarray([[0.001, -0.002, 0.0, 0.05], [0.0, 0.0, 0.012, 0.0], [0.0] * 4, [np.nan] * 4])}


def test_summarise_counts_phases_failures_and_success_by_initial_yaw():
    out = imitation.summarise(rollout(), ("lifted", "placed"))
    assert out["success_rate"] == 0.25 and out["execution_time"] == 100
    assert out["phases"] == {"lifted": 0.75, "placed": 0.5}
    assert out["failures"] == {"never lifted": 0.25, "dropped": 0.25, "held to the end": 0.25}
    assert np.isclose(out["failed_closest_cm"], 3.0)  # the median of the two failures that lifted: 4 and 2 cm
    assert out["unlifted_moved_cm"] == 0.0  # the one never lifted stayed where it landed
    np.testing.assert_allclose(list(out["held_end_mm"].values()), [20.0, -1.0, 110.0])  # the held one's, signed
    pushed = {**rollout(), "paths": np.zeros((4, 3, 3), np.float32), "alive": np.ones((4, 3), bool),
              "lifted": np.zeros((4, 3), bool)}
    pushed["paths"][3, 0] = (0.3, 0.0, 0.9)  # falling at its reset: not counted as moved
    pushed["paths"][3, 2, :2] = (0.03, 0.04)
    assert np.isclose(imitation.summarise(pushed, ("lifted", "placed"))["unlifted_moved_cm"], 5.0)
    by_yaw = out["success_by_yaw"]
    assert len(by_yaw) == imitation.YAW_BINS and by_yaw[0] == 0.5 and by_yaw[6] == 0.0 and by_yaw[-1] == 0.0
    assert np.isnan(by_yaw[1])  # no rollout started there
    offsets = imitation.summarise(rollout(), ("lifted", "placed"), square.GRASP_OFFSET)
    assert offsets["never_closed"] == 0.25
    np.testing.assert_allclose(list(offsets["grasp_offset"]["succeeded"].values()), [1.0, 2.0, 0.0, np.degrees(0.05)])
    assert list(offsets["grasp_offset"]["succeeded"]) == ["along mm", "across mm", "up mm", "turn deg"]
    assert all(np.isnan(v) for v in offsets["grasp_offset"]["never lifted"].values())  # it never closed
    np.testing.assert_allclose(list(offsets["grasp_offset"]["dropped"].values()), [0.0, 0.0, 12.0, 0.0])  # the drop's
    never = {**rollout(), "success": np.zeros(4, bool)}
    assert np.isnan(imitation.summarise(never, ())["execution_time"]) and "failures" not in imitation.summarise(never, ())


def test_rollouts_are_saved_and_drawn_beside_the_json(tmp_path):
    lanes = {k: np.stack([v, v]) for k, v in rollout().items()}  # two lanes
    result = {"lanes": [["speedaug", 0], ["noaccel", 0]]}
    imitation.save_paths(str(tmp_path / "run.json"), result, lanes, ((0.2, 0.07), (0.26, 0.13)))
    saved = np.load(tmp_path / "run_paths.npz")
    assert saved["paths"].shape == (2, 4, 2, 3) and list(saved["lanes"]) == ["speedaug 0", "noaccel 0"]
    assert (tmp_path / "run_paths.png").stat().st_size > 0


def test_scene_options_change_the_env_and_its_demo_file():
    """--legacy-nut, --grasp-reach, --demo-settle, --demo-noise and --demo-noise-windows build Square (the last three
    also Can, with --demo-drop-margin) from a changed config, whose demos go to a file of their own; they are
    refused for another task."""
    default = imitation.chosen_experiment(imitation.Args())
    centre = imitation.chosen_experiment(imitation.Args(grasp_reach=0.054))
    env, centre_env = default.make_env(), centre.make_env()
    assert square.grasp_reach(centre_env) == 0.054 and square.grasp_reach(env) == pytest.approx(0.0615)
    assert experiment.default_demo_file(centre, centre_env) != experiment.default_demo_file(default, env)
    assert env.cfg.demo_noise == (0.01, 0.17)  # DART demos by default
    clean = imitation.chosen_experiment(imitation.Args(demo_noise=(0.0, 0.0)))
    assert clean.make_env().cfg.demo_noise == (0.0, 0.0)
    assert experiment.default_demo_file(clean, clean.make_env()) != experiment.default_demo_file(default, env)
    carried = imitation.chosen_experiment(imitation.Args(demo_noise_windows=(0, 2, 4, 5)))
    assert carried.make_env().cfg.demo_noise_windows == ((0, 2), (4, 5))
    assert experiment.default_demo_file(carried, carried.make_env()) != experiment.default_demo_file(default, env)
    unheld = imitation.chosen_experiment(imitation.Args(demo_settle=(0.0, 0.0)))
    assert unheld.make_env().cfg.demo_settle == (0.0, 0.0) and env.cfg.demo_settle == (9.0, 12.0)
    assert experiment.default_demo_file(unheld, unheld.make_env()) != experiment.default_demo_file(default, env)
    held = imitation.chosen_experiment(imitation.Args(task="can", demo_settle=(9.0, 12.0), demo_drop_margin=0.07,
                                                      demo_close=(14.0, 16.0), demo_dwell=(6.0, 8.0),
                                                      demo_hover=(8.0, 10.0))).make_env().cfg
    assert held.demo_settle == (9.0, 12.0) and held.demo_drop_margin == 0.07 and held.demo_close == (14.0, 16.0)
    assert held.demo_dwell == (6.0, 8.0) and held.demo_hover == (8.0, 10.0)
    for can_only in ({"demo_drop_margin": 0.07}, {"demo_close": (14.0, 16.0)}):
        with pytest.raises(InputError, match="not an option of square's env"):
            imitation.chosen_experiment(imitation.Args(**can_only))
    with pytest.raises(InputError, match="pairs of waypoints"):
        imitation.chosen_experiment(imitation.Args(demo_noise_windows=(0, 2, 4)))
    can_default, can_clean = (imitation.chosen_experiment(imitation.Args(task="can", **noise)).make_env()
                              for noise in ({}, {"demo_noise": (0.0, 0.0)}))  # Can's demos: DART by default too
    assert can_default.cfg.demo_noise == (0.01, 0.17) and can_clean.cfg.demo_noise == (0.0, 0.0)
    can_task = experiment.load("can")
    assert experiment.default_demo_file(can_task, can_clean) != experiment.default_demo_file(can_task, can_default)
    with pytest.raises(InputError, match="demo_noise: not an option of lift's env"):
        imitation.chosen_experiment(imitation.Args(task="lift", demo_noise=(0.01, 0.17)))
    legacy = imitation.chosen_experiment(imitation.Args(legacy_nut=True, grasp_reach=0.054)).make_env()
    assert legacy.cfg.drop_height == 0.02 and legacy.cfg.grasp_reach == 0.054
    with pytest.raises(InputError, match="grasp_reach: not an option of can's env"):
        imitation.chosen_experiment(imitation.Args(task="can", grasp_reach=0.054))
    with pytest.raises(InputError, match="--legacy-nut is for --task square"):
        imitation.chosen_experiment(imitation.Args(task="can", legacy_nut=True))


def test_carry_speed_reads_how_fast_and_how_evenly_the_object_moved_while_up():
    """One episode carries the object 10 mm per chunk throughout, another 10 then 30 mm (a tempo switch); the
    chunk starts where it was down do not count."""
    x = np.asarray([[0.0, 0.0, 0.01, 0.02, 0.03], [0.0, 0.0, 0.01, 0.04, 0.05]])
    paths = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=-1)
    lifted = np.asarray([[False, True, True, True, False], [False, True, True, True, False]])
    even = imitation.carry_speed(paths, lifted, np.asarray([True, False]))
    np.testing.assert_allclose([even["speed"], even["change"]], [10.0, 0.0], atol=1e-9)
    jerky = imitation.carry_speed(paths, lifted, np.asarray([False, True]))
    np.testing.assert_allclose([jerky["speed"], jerky["change"]], [20.0, 20.0], atol=1e-9)
    assert np.isnan(imitation.carry_speed(paths, lifted, np.zeros(2, bool))["speed"])


def test_params_round_trip_and_refuse_another_runs(tmp_path):
    """<out>_params.msgpack (--params) gives back the lanes' params it saved; a file of other shapes or no params
    file at all is refused with the reason."""
    params = {"dense": {"kernel": np.arange(6, dtype=np.float32).reshape(2, 3), "bias": np.ones(3, np.float32)}}
    out = str(tmp_path / "run.json")
    imitation.save_params(out, 1500, params)
    like = {"dense": {"kernel": np.zeros((2, 3), np.float32), "bias": np.zeros(3, np.float32)}}
    step, loaded = imitation.load_params(str(tmp_path / "run_params.msgpack"), like)
    assert step == 1500
    np.testing.assert_array_equal(loaded["dense"]["kernel"], params["dense"]["kernel"])
    with pytest.raises(InputError, match="other shapes"):
        imitation.load_params(str(tmp_path / "run_params.msgpack"), {"dense": {"kernel": np.zeros((3, 3)),
                                                                                "bias": np.zeros(3)}})
    (tmp_path / "bad.msgpack").write_bytes(b"not msgpack")
    with pytest.raises(InputError):
        imitation.load_params(str(tmp_path / "bad.msgpack"), like)
    with pytest.raises(InputError, match="no params file"):
        imitation.load_params(str(tmp_path / "missing.msgpack"), like)


class ReplayPolicy:
    """A stand-in policy whose chunk is H copies of the action its obs encodes (obs = the action, normalised),
    moved by ``shift``: demo_fit must read back exactly that shift."""

    horizon, exec_horizon = 4, 2

    def __init__(self, norms, shift):
        self.norms, self.shift = norms, jnp.asarray(shift, jnp.float32)

    def act(self, frozen, finetuned, obs, key, deterministic=False):
        action = self.norms.obs.denormalise(obs) + self.shift
        chunk = self.norms.action.normalise(jnp.repeat(action[:, None], self.horizon, axis=1))
        return chunk, None


def test_demo_fit_reads_back_a_known_error():
    """demo_fit compares the policy's chunks on its demos' observations with the demos' actions: a policy that
    replays them exactly scores 0 mm and 0 deg, one off by 10 mm in x and turned 0.1 rad scores that."""
    rng = np.random.default_rng(0)
    demos = []
    for _ in range(6):  # one constant action per demo, and the obs is that action (its [3:7] read as a quaternion)
        action = np.concatenate([rng.uniform(-0.2, 0.2, 3), [0.0, 0.0, rng.uniform(-3, 3)], [1.0]]).astype(np.float32)
        demos.append({"obs": np.tile(action, (80, 1)), "actions": np.tile(action, (80, 1))})
    norms = data.ChunkDataset.from_demos(demos).normalisers
    exact = imitation.demo_fit(ReplayPolicy(norms, np.zeros(7)), norms, None, demos, jax.random.key(0))
    assert exact["position_mm"] < 1e-3 and exact["rotation_deg"] < 0.1
    off = imitation.demo_fit(ReplayPolicy(norms, [0.01, 0, 0, 0, 0, 0.1, 0]), norms, None, demos, jax.random.key(0))
    assert np.isclose(off["position_mm"], 10.0, atol=1e-3) and np.isclose(off["rotation_deg"], np.degrees(0.1), atol=0.05)
    assert len(off["rotation_deg_by_yaw"]) == imitation.YAW_BINS
    assert off["starts"][:2] == [0, 2] and np.allclose(off["position_mm_by_start"], 10.0, atol=1e-3)

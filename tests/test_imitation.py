"""experiments/imitation.py's bookkeeping: per-lane success, execution time, phases, how failures ended, success
by initial yaw, and the rollouts saved beside the JSON."""

import numpy as np
import pytest
from conftest import script

import sajax  # noqa: F401
from envs import square
from sajax import experiment
from sajax.errors import InputError


def rollout():
    """Four episodes: a success, a drop, one held to the end, one never lifted (2 chunks each)."""
    return {"success": np.asarray([True, False, False, False]), "length": np.asarray([100, 400, 400, 400]),
            "yaw": np.asarray([0.1, 0.2, np.pi, 2 * np.pi - 1e-3]),  # bins 0, 0, 6 and the last
            "reached": np.asarray([[True, True], [True, False], [True, True], [False, False]]),
            "lifted_at_end": np.asarray([False, False, True, False]),
            "closest": np.asarray([0.0, 0.04, 0.02, np.inf]),
            "paths": np.zeros((4, 2, 3), np.float32), "alive": np.ones((4, 2), bool)}


def test_summarise_counts_phases_failures_and_success_by_initial_yaw():
    imitation = script("experiments/imitation.py")
    out = imitation.summarise(rollout(), ("lifted", "placed"))
    assert out["success_rate"] == 0.25 and out["execution_time"] == 100
    assert out["phases"] == {"lifted": 0.75, "placed": 0.5}
    assert out["failures"] == {"never lifted": 0.25, "dropped": 0.25, "held to the end": 0.25}
    assert np.isclose(out["failed_closest_cm"], 3.0)  # the median of the two failures that lifted: 4 and 2 cm
    assert out["unlifted_moved_cm"] == 0.0  # the one never lifted stayed where it landed
    pushed = {**rollout(), "paths": np.zeros((4, 3, 3), np.float32), "alive": np.ones((4, 3), bool)}
    pushed["paths"][3, 0] = (0.3, 0.0, 0.9)  # falling at its reset: not counted as moved
    pushed["paths"][3, 2, :2] = (0.03, 0.04)
    assert np.isclose(imitation.summarise(pushed, ("lifted", "placed"))["unlifted_moved_cm"], 5.0)
    by_yaw = out["success_by_yaw"]
    assert len(by_yaw) == imitation.YAW_BINS and by_yaw[0] == 0.5 and by_yaw[6] == 0.0 and by_yaw[-1] == 0.0
    assert np.isnan(by_yaw[1])  # no rollout started there
    never = {**rollout(), "success": np.zeros(4, bool)}
    assert np.isnan(imitation.summarise(never, ())["execution_time"]) and "failures" not in imitation.summarise(never, ())


def test_rollouts_are_saved_and_drawn_beside_the_json(tmp_path):
    imitation = script("experiments/imitation.py")
    lanes = {k: np.stack([v, v]) for k, v in rollout().items()}  # two lanes
    result = {"lanes": [["speedaug", 0], ["noaccel", 0]]}
    imitation.save_paths(str(tmp_path / "run.json"), result, lanes, ((0.2, 0.07), (0.26, 0.13)))
    saved = np.load(tmp_path / "run_paths.npz")
    assert saved["paths"].shape == (2, 4, 2, 3) and list(saved["lanes"]) == ["speedaug 0", "noaccel 0"]
    assert (tmp_path / "run_paths.png").stat().st_size > 0


def test_scene_options_change_the_square_env_and_its_demo_file():
    """--legacy-nut and --grasp-reach build Square from a changed config, whose demos go to a file of their own;
    both are refused for another task."""
    imitation = script("experiments/imitation.py")
    default = imitation.chosen_experiment(imitation.Args())
    centre = imitation.chosen_experiment(imitation.Args(grasp_reach=0.054))
    env, centre_env = default.make_env(), centre.make_env()
    assert square.grasp_reach(centre_env) == 0.054 and square.grasp_reach(env) == pytest.approx(0.0615)
    assert experiment.default_demo_file(centre, centre_env) != experiment.default_demo_file(default, env)
    legacy = imitation.chosen_experiment(imitation.Args(legacy_nut=True, grasp_reach=0.054)).make_env()
    assert legacy.cfg.drop_height == 0.02 and legacy.cfg.grasp_reach == 0.054
    with pytest.raises(InputError, match="for --task square"):
        imitation.chosen_experiment(imitation.Args(task="can", grasp_reach=0.054))

"""experiments/imitation.py's bookkeeping: per-lane success, execution time, phases and success by initial yaw."""

import numpy as np
from conftest import script

import sajax  # noqa: F401


def test_summarise_bins_success_by_initial_yaw():
    imitation = script("experiments/imitation.py")
    yaw = np.asarray([0.1, 0.2, np.pi, 2 * np.pi - 1e-3])  # bins 0, 0, 6 and the last
    success = np.asarray([True, False, True, True])
    reached = np.asarray([[True, True], [True, False], [True, True], [False, False]])
    out = imitation.summarise(success, np.asarray([100, 400, 50, 70]), yaw, reached, ("lifted", "placed"))
    assert out["success_rate"] == 0.75 and out["execution_time"] == (100 + 50 + 70) / 3
    assert out["phases"] == {"lifted": 0.75, "placed": 0.5}
    by_yaw = out["success_by_yaw"]
    assert len(by_yaw) == imitation.YAW_BINS and by_yaw[0] == 0.5 and by_yaw[6] == 1.0 and by_yaw[-1] == 1.0
    assert np.isnan(by_yaw[1])  # no rollout started there
    assert np.isnan(imitation.summarise(np.zeros(4, bool), np.ones(4), yaw, reached, ())["execution_time"])

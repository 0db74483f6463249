"""experiments/demo_stats.py: the env config its demonstrators run in."""

import pytest

import sajax  # noqa: F401
from experiments import demo_stats
from sajax.errors import InputError


def test_demo_noise_replaces_the_task_configs_and_is_refused_where_there_is_none():
    default = demo_stats.task_config("can", demo_stats.Args())
    clean = demo_stats.task_config("can", demo_stats.Args(demo_noise=(0.0, 0.0)))
    assert default.demo_noise == (0.01, 0.17) and clean.demo_noise == (0.0, 0.0)
    assert clean.demo_noise_windows == default.demo_noise_windows
    coarse = demo_stats.task_config("square", demo_stats.Args(timestep=0.005, demo_noise=(0.0, 0.0)))
    assert coarse.panda.timestep == 0.005 and coarse.demo_noise == (0.0, 0.0)
    with pytest.raises(InputError, match="square, can"):
        demo_stats.task_config("lift", demo_stats.Args(demo_noise=(0.0, 0.0)))

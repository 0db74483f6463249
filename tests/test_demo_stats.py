"""experiments/demo_stats.py: the env config its demonstrators run in, and its accelerated replays."""

import jax
import numpy as np
import pytest
from conftest import EchoEnv, echo_plan

import sajax  # noqa: F401
from envs import scripted
from experiments import demo_stats
from sajax.errors import InputError


def test_demo_noise_replaces_the_task_configs_and_is_refused_where_there_is_none():
    default = demo_stats.task_config("can", demo_stats.Args())
    clean = demo_stats.task_config("can", demo_stats.Args(demo_noise=(0.0, 0.0)))
    assert default.demo_noise == (0.01, 0.17) and clean.demo_noise == (0.0, 0.0)
    assert clean.demo_noise_windows == default.demo_noise_windows
    coarse = demo_stats.task_config("square", demo_stats.Args(timestep=0.005, demo_noise=(0.0, 0.0)))
    assert coarse.panda.timestep == 0.005 and coarse.demo_noise == (0.0, 0.0)
    with pytest.raises(InputError, match="demo_noise: not an option of lift's env"):
        demo_stats.task_config("lift", demo_stats.Args(demo_noise=(0.0, 0.0)))


class ReachEnv(EchoEnv):
    """EchoEnv that succeeds once it has executed an action 0.1 m along x within ``deadline`` steps."""

    deadline = 15

    def step(self, state, action):
        state = super().step(state, action)
        return state.replace(done=state.done | ((action[0] >= 0.1 - 1e-6) & (state.steps <= self.deadline)))


def test_accelerated_replay_plays_the_recording_downsampled_from_its_reset():
    """--accel's replay executes the recorded actions at tempo v: the plan reaches 0.1 m in 20 steps, too late
    for ReachEnv played as recorded, in 10 at tempo 2; a key's replay starts where its recording reset."""
    keys = jax.random.split(jax.random.key(0), 4)
    _, actions, success, _ = scripted.make_recorder(ReachEnv(), echo_plan, 30)(keys)
    replay = demo_stats.make_replay(ReachEnv(), 30)
    assert not np.asarray(success).any() and not np.asarray(replay(keys, actions, 1.0)).any()
    assert np.asarray(replay(keys, actions, 2.0)).all()
    assert scripted.reset_key(keys[1]).shape == keys[1].shape and not np.array_equal(
        jax.random.key_data(scripted.reset_key(keys[1])), jax.random.key_data(keys[1]))


def test_demonstrator_options_replace_the_task_configs():
    held = demo_stats.task_config("can", demo_stats.Args(demo_settle=(9.0, 12.0), demo_drop_margin=0.07,
                                                         demo_dwell=(6.0, 8.0)))
    assert held.demo_settle == (9.0, 12.0) and held.demo_drop_margin == 0.07 and held.demo_dwell == (6.0, 8.0)
    with pytest.raises(InputError, match="demo_drop_margin: not an option of square's env"):
        demo_stats.task_config("square", demo_stats.Args(demo_drop_margin=0.07))

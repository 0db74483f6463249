"""experiments/demo_stats.py: the env config its demonstrators run in, and its accelerated replays."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import EchoEnv, echo_plan
from flax import struct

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
    assert not np.asarray(success).any() and not np.asarray(replay(keys, actions, 1.0).success).any()
    played = replay(keys, actions, 2.0)
    assert np.asarray(played.success).all() and played.grasp.shape == (4, 0)  # no grasp_offset given: none read
    assert played.reached.shape == (4, 0)  # nor phases
    assert scripted.reset_key(keys[1]).shape == keys[1].shape and not np.array_equal(
        jax.random.key_data(scripted.reset_key(keys[1])), jax.random.key_data(keys[1]))


@struct.dataclass
class Gripper:
    grip: jax.Array  # the last gripper command executed
    steps: jax.Array


class GripEnv(EchoEnv):
    """EchoEnv with a gripper that follows its command at once; ``read`` gives the steps taken as a grasp offset."""

    def reset(self, key):
        return super().reset(key).replace(physics=Gripper(grip=jnp.float32(-1.0), steps=jnp.int32(0)))

    def step(self, state, action):
        state = super().step(state, action)
        return state.replace(physics=Gripper(grip=action[6], steps=state.physics.steps + 1))


def closing_plan(key, state, speed):
    """Still, open, then the gripper closes from step 12."""
    home = jnp.asarray([0.0, 1.0, 0.0, 0.0])
    return scripted.Plan(pos=jnp.zeros((3, 3)), quat=jnp.stack([home] * 3), grip=jnp.asarray([-1.0, -1.0, 1.0]),
                         arrive=jnp.asarray([0.0, 12.0, 20.0]))


def test_the_replay_reads_the_grasp_at_the_first_chunk_start_after_the_gripper_began_to_close():
    """As imitation.py reads a policy's grasp: the gripper's command turns at step 12, so at tempo 1 the first
    chunk start (every 8 steps) that sees it closing is step 16, at tempo 2 (the turn at step 6) step 8."""
    keys = jax.random.split(jax.random.key(0), 2)
    _, actions, _, _ = scripted.make_recorder(GripEnv(), closing_plan, 30)(keys)
    replay = demo_stats.make_replay(GripEnv(), 30, lambda env, physics: physics.steps[None].astype(jnp.float32))
    np.testing.assert_array_equal(replay(keys, actions, 1.0).grasp, [[16.0], [16.0]])
    np.testing.assert_array_equal(replay(keys, actions, 2.0).grasp, [[8.0], [8.0]])
    assert np.isnan(replay(keys, actions.at[:, :, 6].set(-1.0), 1.0).grasp).all()  # never closed: NaN


def test_failed_replays_are_told_apart_by_the_phases_they_reached():
    """A phase counts where some chunk start was in it: GripEnv's 'lifted' from step 8, 'over the goal' from step
    24 (it never succeeds); replays of 1, 3 and 5 chunks end never lifted, lost on the way and over the goal."""
    keys = jax.random.split(jax.random.key(0), 3)
    _, actions, _, _ = scripted.make_recorder(GripEnv(), closing_plan, 30)(keys)
    phases = lambda env, physics: jnp.stack([physics.steps >= 8, physics.steps >= 24])  # noqa: E731
    for steps, ended in ((5, "never lifted"), (20, "lost on the way"), (40, "lost over the goal")):
        played = demo_stats.make_replay(GripEnv(), steps, phases=phases)(keys, actions, 1.0)
        failures = demo_stats.replay_failures(played)
        assert failures == {name: float(name == ended) for name in failures}, steps
    row = {"failures": failures, "grasp_offset": {"succeeded": {"x mm": 1.0, "turn deg": 2.0},
                                                  "failed": {"x mm": 3.0, "turn deg": 4.0}}}
    assert demo_stats.replay_cells(row) == "0.000 / 0.000 / 1.000 | x 1.0 / 3.0, turn 2.0 / 4.0"


def test_demonstrator_options_replace_the_task_configs():
    held = demo_stats.task_config("can", demo_stats.Args(demo_settle=(9.0, 12.0), demo_drop_margin=0.07,
                                                         demo_dwell=(6.0, 8.0), demo_hover=(8.0, 10.0)))
    assert held.demo_settle == (9.0, 12.0) and held.demo_drop_margin == 0.07 and held.demo_dwell == (6.0, 8.0)
    assert held.demo_hover == (8.0, 10.0)
    with pytest.raises(InputError, match="demo_drop_margin: not an option of square's env"):
        demo_stats.task_config("square", demo_stats.Args(demo_drop_margin=0.07))

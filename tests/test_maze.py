"""Maze invariants (reflection rule, step cap, goal, time limit) and RRT* demo validity."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs  # noqa: F401
from envs import core, maze

ENV = maze.Maze()
STEP = jax.jit(ENV.step)


def at(x, y):
    state = ENV.reset(jax.random.key(0))
    p = jnp.asarray([x, y], jnp.float32)
    return state.replace(physics=p, obs=p)


def test_free_move_lands_on_the_target():
    np.testing.assert_allclose(STEP(at(0.5, 0.5), jnp.asarray([1.2, 0.7])).physics, [1.2, 0.7], atol=1e-6)


def test_move_is_capped_at_half_the_maze_width():
    out = STEP(at(0.5, 0.5), jnp.asarray([2.9, 0.5])).physics
    np.testing.assert_allclose(out, [0.5 + ENV.cfg.max_step, 0.5], atol=1e-5)


def test_reflection_is_damped():
    # 0.2 past the wall y = 1 comes back 0.5 * 0.2 = 0.1 below it
    out = STEP(at(0.5, 0.8), jnp.asarray([0.5, 1.2])).physics
    np.testing.assert_allclose(out, [0.5, 0.9 - 1e-3], atol=2e-4)


def test_reflected_distance_is_capped():
    # 0.8 past the wall would bounce 0.4; the cap is 0.3
    out = STEP(at(0.5, 0.5), jnp.asarray([0.5, 1.8])).physics
    np.testing.assert_allclose(out, [0.5, 1.0 - 1e-3 - ENV.cfg.max_reflection], atol=2e-4)


def test_oblique_reflection_mirrors_the_normal_component():
    # 45 degrees into y = 1: half the move reaches the wall, the other half comes back mirrored and damped
    out = np.asarray(STEP(at(0.5, 0.8), jnp.asarray([0.9, 1.2])).physics)
    length = np.sqrt(0.32)
    contact = np.array([0.5, 0.8]) + (0.5 - 1e-3 / length) * np.array([0.4, 0.4])
    bounce = 0.5 * 0.5 * length / np.sqrt(2.0)  # damping x remaining distance, split over both axes
    np.testing.assert_allclose(out, contact + bounce * np.array([1.0, -1.0]), atol=1e-5)


@pytest.mark.parametrize("start,target", [((0.5, 0.5), (0.5, 5.0)), ((2.9, 0.1), (5.0, -3.0)), ((1.5, 1.5), (1.5, 2.9))])
def test_robot_never_leaves_the_maze_or_crosses_a_wall(start, target):
    out = np.asarray(STEP(at(*start), jnp.asarray(target, jnp.float32)).physics)
    assert np.all(out > 0.0) and np.all(out < 3.0)
    walls = np.asarray(ENV.cfg.walls)
    s, _ = maze.first_hit(jnp.asarray(start, jnp.float32), jnp.asarray(out - np.asarray(start), jnp.float32),
                          jnp.asarray(walls, jnp.float32))
    assert float(s) == 1.0  # the straight segment start -> result crosses no wall


def test_goal_gives_reward_and_terminates():
    state = STEP(at(2.2, 2.5), jnp.asarray([2.5, 2.5]))
    assert bool(state.done) and float(state.reward) == 1.0 and float(state.metrics["success"]) == 1.0


def test_chunk_stops_at_the_goal_and_resets():
    chunk = jnp.asarray([[2.5, 2.5], [1.0, 2.5], [0.5, 2.5]])
    state, outcome = jax.jit(lambda s, a: core.step_chunk(ENV, s, a))(at(2.2, 2.5), chunk)
    assert bool(outcome.done) and int(outcome.env_steps) == 1 and float(outcome.reward) == 1.0
    np.testing.assert_allclose(outcome.final_obs, [2.5, 2.5])
    assert int(state.steps) == 0 and float(state.obs[1]) < 1.0  # auto-reset to the start region


def test_time_limit_truncates():
    state = at(0.5, 0.5).replace(steps=jnp.int32(ENV.time_limit - 1))
    state = STEP(state, jnp.asarray([0.6, 0.5]))
    assert bool(state.truncated) and not bool(state.done)


def test_step_compiles_once():
    step = jax.jit(chex.assert_max_traces(ENV.step, n=1))
    state = ENV.reset(jax.random.key(1))
    for _ in range(3):
        state = step(state, state.obs + 0.1)


def test_rrt_demos_are_valid_and_slow():
    demos = maze.make_demos(4, seed=3, progress=False)
    for demo in demos:
        state = at(*demo["obs"][0])
        for t, action in enumerate(demo["actions"]):
            np.testing.assert_allclose(state.obs, demo["obs"][t], atol=1e-5)
            assert np.linalg.norm(action - demo["obs"][t]) <= 0.26 + 1e-6  # restricted extension step
            state = STEP(state, jnp.asarray(action))
            assert not bool(state.done) or t == len(demo["actions"]) - 1
        assert bool(state.done), "a demo must end at the goal"
        assert len(demo["actions"]) >= 20  # several times slower than the ~6 steps the cap allows


def test_path_length_accumulates_the_distance_moved():
    state = STEP(at(0.5, 0.5), jnp.asarray([1.0, 0.5]))
    state = STEP(state, jnp.asarray([1.0, 0.8]))
    np.testing.assert_allclose(state.metrics["path_length"], 0.8, atol=1e-5)


def test_frame_stack_observes_the_last_frames_oldest_first():
    """core.with_frames: the obs is the last two positions; a reset (also the auto-reset of a chunk) repeats its
    first one, as data.stack_frames pads a demo's start; the wrapped env's helpers stay reachable."""
    assert core.with_frames(ENV, 1) is ENV
    env = core.with_frames(ENV, 2)
    assert env.observation_size == 4 and env.action_size == 2 and env.cfg is ENV.cfg
    state = env.reset(jax.random.key(0))
    np.testing.assert_array_equal(state.obs, jnp.tile(state.physics, 2))
    stepped = jax.jit(env.step)(state, state.physics + 0.1)
    np.testing.assert_allclose(stepped.obs, jnp.concatenate([state.physics, stepped.physics]), atol=1e-6)
    goal = jnp.asarray(ENV.cfg.goal, jnp.float32)
    near = state.replace(physics=goal - 0.01, obs=jnp.tile(goal - 0.01, 2))
    after, outcome = jax.jit(lambda s, a: core.step_chunk(env, s, a))(near, jnp.broadcast_to(goal, (3, 2)))
    assert bool(outcome.done) and outcome.final_obs.shape == (4,)  # reached the goal, then auto-reset
    np.testing.assert_array_equal(after.obs, jnp.tile(after.physics, 2))
    with pytest.raises(ValueError, match="frames must be at least 1"):
        core.FrameStack(ENV, 0)

"""envs.brax_env: a sajax env under Brax's API and training wrappers, its divergence guard kept, and Brax's PPO
running on the maze through it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.wrappers.training import wrap
from conftest import BreaksPastX

import sajax  # noqa: F401
from envs import brax_env, maze


def test_actions_map_onto_the_box_and_bad_boxes_are_refused():
    env = brax_env.BraxEnv(maze.Maze(), (0.0, 1.0), (3.0, 2.0))
    np.testing.assert_allclose(env.action(jnp.asarray([-1.0, 1.0])), [0.0, 2.0])
    np.testing.assert_allclose(env.action(jnp.asarray([0.0, 5.0])), [1.5, 2.0])  # clipped to [-1, 1] first
    with pytest.raises(ValueError, match="low < high"):
        brax_env.BraxEnv(maze.Maze(), (0.0, 1.0), (3.0, 1.0))
    demos = [{"obs": np.zeros((2, 2)), "actions": np.asarray([[0.5, 1.0], [2.0, 1.0]])}]
    box = brax_env.BraxEnv.from_demos(maze.Maze(), demos)
    np.testing.assert_allclose([box.low, box.high], [[0.5, 0.999], [2.0, 1.001]], rtol=1e-6)


def test_a_reward_function_replaces_the_sparse_reward():
    goal = jnp.asarray([2.5, 2.5])
    env = brax_env.BraxEnv(maze.Maze(), (0.0, 0.0), (3.0, 3.0), reward_fn=lambda before, after: -jnp.linalg.norm(
        after.obs - goal))
    state = env.step(env.reset(jax.random.PRNGKey(0)), jnp.asarray([0.0, 0.0]))  # towards the box's centre
    np.testing.assert_allclose(state.reward, -np.linalg.norm(np.asarray(state.obs) - 2.5), rtol=1e-6)
    assert float(state.done) == 0.0


def test_wrapped_steps_succeed_truncate_and_cut_a_diverged_step():
    env = brax_env.BraxEnv(BreaksPastX(), (0.0, 0.0), (3.0, 3.0))
    wrapped = wrap(env, episode_length=env.episode_length)
    state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 3))  # Brax: raw uint32 keys
    step = jax.jit(wrapped.step)
    to = lambda *xy: jnp.asarray([[2 * x / 3 - 1, 2 * y / 3 - 1] for x, y in xy])  # noqa: E731 (absolute -> unit)
    stepped = step(state, to((0.9, 0.5), (0.5, 0.6), (0.5, 0.5)))
    assert np.all(np.asarray(stepped.done) == 0)
    stepped = step(stepped, to((1.2, 0.5), (0.5, 0.7), (0.5, 0.5)))  # env 0 crosses x = 1: NaN physics
    assert list(np.asarray(stepped.done)) == [1.0, 0.0, 0.0] and float(stepped.reward[0]) == 0.0
    assert list(np.asarray(stepped.metrics["diverged"])) == [1.0, 0.0, 0.0]
    assert np.isfinite(np.asarray(stepped.obs)).all()  # auto-reset from the last finite state, nothing NaN passed on
    # the time limit is Brax's EpisodeWrapper's: a truncation, not a termination
    for _ in range(env.episode_length - 2):
        stepped = step(stepped, to((0.5, 0.5), (0.5, 0.5), (0.5, 0.5)))
    assert list(np.asarray(stepped.info["truncation"])) == [0.0, 1.0, 1.0]


def test_evaluate_counts_first_episodes_and_their_lengths():
    env = brax_env.BraxEnv(maze.Maze(), (0.0, 0.0), (3.0, 3.0))
    # a policy that walks the S corridor to the goal: right along the bottom, up the right gap, left through the
    # middle, up the left gap, right along the top; absolute targets at most 0.5 away
    def walk(obs):
        x, y = obs[:, 0:1], obs[:, 1:2]
        target = jnp.select([(y < 1.0) & (x < 2.3), y < 1.3, (y < 2.0) & (x > 0.7), y < 2.3],
                            [jnp.asarray([2.5, 0.5]), jnp.asarray([2.5, 1.5]), jnp.asarray([0.5, 1.5]),
                             jnp.asarray([0.5, 2.5])], jnp.asarray([2.5, 2.5]))
        step = target - obs
        target = obs + step * jnp.minimum(1.0, 0.5 / jnp.maximum(jnp.linalg.norm(step, axis=-1, keepdims=True), 1e-6))
        return 2 * target / 3 - 1

    walked = jax.jit(lambda k: brax_env.evaluate(env, walk, k, 8))(jax.random.key(0))
    assert float(walked["success_rate"]) == 1.0 and 5 < float(walked["execution_time"]) < env.episode_length
    still = brax_env.evaluate(env, lambda obs: 2 * obs / 3 - 1, jax.random.key(0), 8)  # stays where it starts
    assert float(still["success_rate"]) == 0.0 and np.isnan(float(still["execution_time"]))


@pytest.mark.slow
def test_brax_ppo_trains_on_the_maze_through_the_adapter(tmp_path, monkeypatch):
    """python experiments/brax_ppo.py at a tiny size: Brax's PPO runs, every evaluation point is written."""
    import json

    from experiments import brax_ppo

    monkeypatch.chdir(tmp_path)  # its few demos go to runs/demos there
    brax_ppo.run(brax_ppo.Args(task="maze", seeds=1, demos=4, num_timesteps=2048, num_envs=8, batch_size=8, num_minibatches=2,
                               unroll_length=8, num_updates_per_batch=1, evals=2, eval_episodes=16,
                               out=str(tmp_path / "out")))
    results = json.load(open(tmp_path / "out" / "results.json"))
    (run,) = results["runs"]["ppo"]
    assert [p["env_steps"] for p in run["curve"]][0] == 0 and len(run["curve"]) == 2
    assert all(0.0 <= p["success_rate"] <= 1.0 for p in run["curve"])
    assert (tmp_path / "out" / "curves.png").stat().st_size > 0


def test_the_shaped_reward_is_for_the_robot_tasks(tmp_path):
    from experiments import brax_ppo
    from sajax.errors import InputError

    with pytest.raises(InputError, match="for the robot tasks"):
        brax_ppo.run(brax_ppo.Args(task="maze", reward="shaped", out=str(tmp_path)))

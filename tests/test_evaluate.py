"""evaluate(): each env's first episode counts, success and length as the env reports them, whether the
rollout stops early (every first episode over) or runs to the time limit."""

import jax
import jax.numpy as jnp
import numpy as np

import sajax  # noqa: F401  (applies the CPU XLA fix first)
from envs.core import State, finish_step
from sajax.data import Normaliser, Normalisers
from sajax.evaluate import evaluate, steps_to_goal
from sajax.policy import PolicySpec


class Countdown:
    """Ignores its actions: an episode lasts a drawn number of steps and succeeds when that number is even;
    odd ones run into the time limit. Its path_length metric is the drawn number, its subtasks that number mod 3,
    its first subtask's time that number and its second's the number where it exceeds 10 (0, never, elsewhere)."""

    observation_size, action_size, time_limit = 1, 2, 24

    def reset(self, key):
        key, draw = jax.random.split(key)
        length = jax.random.randint(draw, (), 3, 20)
        return State(physics=length, obs=jnp.zeros(1), reward=jnp.float32(0), done=jnp.bool_(False),
                     truncated=jnp.bool_(False), steps=jnp.int32(0), key=key,
                     metrics={"success": jnp.float32(0), "path_length": length.astype(jnp.float32),
                              "subtasks": (length % 3).astype(jnp.float32),
                              "subtask_times": jnp.stack([length, jnp.where(length > 10, length, 0)]).astype(jnp.float32)})

    def step(self, state, action):
        success = (state.steps + 1 == state.physics) & (state.physics % 2 == 0)
        return finish_step(self, state, state.physics, state.obs, success)


def expected(env, key, num_episodes):
    """The first episodes' outcomes, straight from the reset draws: success rate, execution time, subtasks."""
    lengths = np.asarray(jax.vmap(env.reset)(jax.random.split(jax.random.split(key)[0], num_episodes)).physics)
    success = lengths % 2 == 0
    return success.mean(), lengths[success].mean(), (lengths % 3).mean()


def tiny_policy():
    """A 2-step MLP diffusion policy for Countdown (whose actions do nothing), its params and unit normalisers."""
    policy = PolicySpec(obs_dim=1, action_dim=2, horizon=4, exec_horizon=2, denoiser="mlp", mlp_hidden=(8,),
                        denoising_steps=2, finetuned_steps=1)
    unit = lambda n: Normaliser(low=-jnp.ones(n), high=jnp.ones(n))  # noqa: E731
    return policy, policy.init(jax.random.key(0)), Normalisers(obs=unit(1), action=unit(2))


def test_first_episodes_are_counted_once():
    env, num_episodes, key = Countdown(), 64, jax.random.key(3)
    policy, params, norms = tiny_policy()
    result = jax.jit(lambda k: evaluate(policy, env, norms, params, params, k, num_episodes))(key)
    success_rate, execution_time, subtasks = expected(env, key, num_episodes)
    assert 0.2 < success_rate < 0.8  # both kinds of episode are there
    np.testing.assert_allclose(result["success_rate"], success_rate)
    np.testing.assert_allclose(result["execution_time"], execution_time, rtol=1e-6)
    np.testing.assert_allclose(result["path_length"], execution_time, rtol=1e-6)  # the metric at each first end
    np.testing.assert_allclose(result["subtasks"], subtasks, rtol=1e-6)  # over every first episode, failed ones too
    lengths = np.asarray(jax.vmap(env.reset)(jax.random.split(jax.random.split(key)[0], num_episodes)).physics)
    np.testing.assert_allclose(result["time_to_subtasks"], [lengths.mean(), lengths[lengths > 10].mean()], rtol=1e-6)
    assert np.isnan(result["lengths"]).sum() == round((1 - success_rate) * num_episodes)


def test_the_env_step_is_traced_once():
    """A robot task's evaluation takes ~40 s to trace on CPU: the policy and physics must not be traced twice."""

    class CountedCountdown(Countdown):
        traced_steps = 0

        def step(self, state, action):
            CountedCountdown.traced_steps += 1
            return super().step(state, action)

    env = CountedCountdown()
    policy, params, norms = tiny_policy()
    jax.jit(lambda k: evaluate(policy, env, norms, params, params, k, 8)).trace(jax.random.key(0))
    assert CountedCountdown.traced_steps == 1


def test_a_float32_rate_at_the_goal_reaches_it():
    rate = float(jnp.mean(jnp.arange(200) < 198))  # 198 of 200 rollouts, as evaluate() computes it
    assert rate < 0.99
    curve = [{"env_steps": 0, "failed_episodes": 0, "success_rate": rate, "execution_time": 50.0},
             {"env_steps": 9, "failed_episodes": 2, "success_rate": rate, "execution_time": 25.0}]
    assert steps_to_goal(curve, 0.99, 2.0, 50.0) == {"env_steps": 9, "failed_episodes": 2}
    assert steps_to_goal(curve, 0.995, 2.0, 50.0) is None

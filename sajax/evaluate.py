"""Evaluation: success rate, execution time and goal tracking over many parallel rollouts.

Shapes:
    E   evaluation episodes, run as E parallel envs, one episode each (chunk steps until all have ended,
        at most enough to reach the env's time limit)
    S   subtasks, for an env that counts them (the kitchen)
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import jax
import jax.numpy as jnp

from envs.core import Env
from sajax.data import Normalisers
from sajax.policy import PolicySpec
from sajax.rollout import TempoFn, act_and_step


def evaluate(policy: PolicySpec, env: Env, norms: Normalisers, frozen: Any, finetuned: Any, key: jax.Array,
             num_episodes: int = 400, deterministic: bool = True, tempo_fn: TempoFn | None = None
             ) -> dict[str, jax.Array]:
    """Success rate over ``num_episodes`` and execution time = mean length of the successful ones.

    Each env's first episode counts; what auto-reset starts after it is ignored. Envs that report a
    ``path_length`` metric also get the mean path length of the successful episodes; envs with a ``subtasks``
    metric (the kitchen), the mean count of subtasks completed per episode, over all of them, and with
    ``subtask_times`` (the step at which each episode completed its k-th subtask, 0 before), ``time_to_subtasks``:
    (S,) for each k the mean over the episodes that completed k subtasks (NaN where none did).
    """
    key_reset, key_roll = jax.random.split(key)
    state = jax.vmap(env.reset)(jax.random.split(key_reset, num_episodes))
    keys = jax.random.split(key_roll, math.ceil(env.time_limit / policy.exec_horizon))

    def chunk_step(carry):
        i, env_state, ended, success, length, metrics = carry
        env_state, step = act_and_step(policy, env, norms, frozen, finetuned, env_state, keys[i], deterministic, tempo_fn)
        newly = (step.done | step.truncated) & ~ended  # (E,) first episodes that end in this chunk

        def keep_first(new, old):
            return jnp.where(newly.reshape(newly.shape + (1,) * (new.ndim - 1)), new, old)

        return (i + 1, env_state, ended | newly, keep_first(step.done, success),
                keep_first(step.episode_length, length), jax.tree.map(keep_first, step.final_metrics, metrics))

    # Stop once every first episode has ended: when all succeed (a fine-tuned Lift policy: ~50 of 400 steps),
    # the rest of the time limit is skipped; one failing episode still runs it to the end.
    # A chunk's final_metrics are an env state's metrics, which reset and step keep in one structure (their scan
    # needs it), so the reset state gives the carry's shapes without tracing the policy and physics a second time.
    no = jnp.zeros(num_episodes, bool)
    carry = (jnp.int32(0), state, no, no, jnp.zeros(num_episodes, jnp.int32), jax.tree.map(jnp.zeros_like, state.metrics))
    _, _, ended, success, length, metrics = jax.lax.while_loop(
        lambda carry: (carry[0] < keys.shape[0]) & ~carry[2].all(), chunk_step, carry)
    length = length.astype(jnp.float32)
    successes = success.sum()
    mean_of_successes = lambda x: jnp.where(successes > 0, (x * success).sum() / jnp.maximum(successes, 1), jnp.nan)  # noqa: E731
    result = {
        "success_rate": successes / num_episodes,
        "execution_time": mean_of_successes(length),
        "lengths": jnp.where(success, length, jnp.nan),
    }
    if "path_length" in metrics:
        result["path_length"] = mean_of_successes(metrics["path_length"])
    if "subtasks" in metrics:
        result["subtasks"] = metrics["subtasks"].mean()
    if "subtask_times" in metrics:
        times = metrics["subtask_times"]  # (E, S)
        reached = (times > 0).sum(axis=0)
        result["time_to_subtasks"] = jnp.where(reached > 0, times.sum(axis=0) / jnp.maximum(reached, 1), jnp.nan)
    return result


def steps_to_goal(curve: Sequence[dict], success: float, speedup: float, reference_time: float) -> dict | None:
    """The first evaluation point with success >= ``success`` and reference_time / time >= ``speedup``.

    ``curve``: evaluation points with keys env_steps, failed_episodes, success_rate, execution_time.
    Returns that point's {env_steps, failed_episodes}, or None (N/A) when the goal is never reached.
    """
    for point in curve:
        time = point["execution_time"]
        # rates come as float32 means: 198 / 200 is 0.98999995, which must count as 0.99
        if point["success_rate"] >= success - 1e-6 and time == time and reference_time / time >= speedup:
            return {"env_steps": point["env_steps"], "failed_episodes": point["failed_episodes"]}
    return None

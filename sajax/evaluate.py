"""Evaluation: success rate, execution time and goal tracking over many parallel rollouts.

Shapes:
    E   evaluation episodes, run as E parallel envs, one episode each
    T   chunk steps, enough to reach the env's time limit
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import jax
import jax.numpy as jnp

from envs.core import Env
from sajax.policy import PolicySpec
from sajax.rollout import Normalisers, TempoFn, collect


def evaluate(policy: PolicySpec, env: Env, norms: Normalisers, frozen: Any, finetuned: Any, key: jax.Array,
             num_episodes: int = 400, deterministic: bool = True, tempo_fn: TempoFn | None = None
             ) -> dict[str, jax.Array]:
    """Success rate over ``num_episodes`` and execution time = mean length of the successful ones.

    Each env's first episode counts; what auto-reset starts after it is ignored. Envs that report a
    ``path_length`` metric also get the mean path length of the successful episodes.
    """
    key_reset, key_roll = jax.random.split(key)
    state = jax.vmap(env.reset)(jax.random.split(key_reset, num_episodes))
    num_chunks = math.ceil(env.time_limit / policy.exec_horizon)
    _, traj = collect(policy, env, norms, frozen, finetuned, state, key_roll, num_chunks, deterministic, tempo_fn)
    ended = traj.done | traj.truncated  # (T, E)
    first = jnp.argmax(ended, axis=0)
    columns = jnp.arange(num_episodes)
    success = traj.done[first, columns] & ended.any(axis=0)
    length = traj.episode_length[first, columns].astype(jnp.float32)
    successes = success.sum()
    mean_of_successes = lambda x: jnp.where(successes > 0, (x * success).sum() / jnp.maximum(successes, 1), jnp.nan)  # noqa: E731
    result = {
        "success_rate": successes / num_episodes,
        "execution_time": mean_of_successes(length),
        "lengths": jnp.where(success, length, jnp.nan),
    }
    if "path_length" in traj.final_metrics:
        result["path_length"] = mean_of_successes(traj.final_metrics["path_length"][first, columns])
    return result


def steps_to_goal(curve: Sequence[dict], success: float, speedup: float, reference_time: float) -> dict | None:
    """The first evaluation point with success >= ``success`` and reference_time / time >= ``speedup``.

    ``curve``: evaluation points with keys env_steps, failed_episodes, success_rate, execution_time.
    Returns that point's {env_steps, failed_episodes}, or None (N/A) when the goal is never reached.
    """
    for point in curve:
        time = point["execution_time"]
        if point["success_rate"] >= success and time == time and reference_time / time >= speedup:
            return {"env_steps": point["env_steps"], "failed_episodes": point["failed_episodes"]}
    return None

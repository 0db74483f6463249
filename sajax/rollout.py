"""Chunked rollouts of a diffusion policy on a batch of envs, recording the denoising chains DPPO needs.

Shapes:
    T   chunk steps per env in one rollout;  N parallel envs
    H   action horizon;  Ha executed actions per chunk;  A action dim;  Do obs dim;  Kf fine-tuned steps
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
from flax import struct

from envs.core import Env, State, step_chunk
from sajax.data import Normalisers
from sajax.policy import PolicySpec
from sajax.tempo import accel


@struct.dataclass
class Transition:
    """One chunk step of N envs; a rollout stacks T of them: every leaf is (T, N, ...)."""

    obs: jax.Array  # (Do,) normalised observation the chunk was sampled from
    chain: Any  # (C, H, A) the chunk's chain (``PolicySpec.act``), chain[-1] the normalised chunk; or a SampleFn's record
    reward: jax.Array  # () summed over the executed actions
    done: jax.Array  # () bool, success inside the chunk
    truncated: jax.Array  # () bool, time limit inside the chunk
    final_obs: jax.Array  # (Do,) normalised observation at the chunk's end, before an auto-reset
    env_steps: jax.Array  # () int32 actions executed
    episode_length: jax.Array  # () int32 length of an episode that ended here, else 0
    diverged: jax.Array  # () bool, the physics broke (NaN / inf) and the episode was cut
    tempo: jax.Array  # () the tempo the chunk was executed at (1 unless a tempo_fn chose one)
    final_metrics: dict[str, jax.Array]  # the env's episode metrics at the chunk's end, before an auto-reset


TempoFn = Callable[[jax.Array, jax.Array], jax.Array]  # (normalised obs (N, Do), key) -> tempo (N,)
# (normalised obs (N, Do), key) -> (chunks (N, H, A), record): a behaviour policy other than the policy's own
# sampling (PA-RL's best of n by Q); its record, the chains (N, C, H, A) or any pytree of (N, ...) arrays its
# learner needs, becomes Transition.chain
SampleFn = Callable[[jax.Array, jax.Array], tuple[jax.Array, Any]]


def act_and_step(policy: PolicySpec, env: Env, norms: Normalisers, frozen: Any, finetuned: Any, env_state: State,
                 key: jax.Array, deterministic: bool = False, tempo_fn: TempoFn | None = None,
                 sample_fn: SampleFn | None = None) -> tuple[State, Transition]:
    """Samples one chunk per env (N envs batched in ``env_state``), executes its first Ha actions.

    With ``tempo_fn`` (SpeedTuning) the chunk is first accelerated by the tempo it picks per env; with
    ``sample_fn`` the chunk comes from it instead of ``policy.act``.
    """
    obs = norms.obs.normalise(env_state.obs)
    key_act, key_tempo = jax.random.split(key)
    if sample_fn is None:
        chunk, chain = policy.act(frozen, finetuned, obs, key_act, deterministic=deterministic)
    else:
        chunk, chain = sample_fn(obs, key_act)
    tempo = jnp.ones(obs.shape[:1]) if tempo_fn is None else tempo_fn(obs, key_tempo)
    actions = norms.action.denormalise(accel(chunk, tempo, policy.exec_horizon))
    env_state, outcome = jax.vmap(lambda s, a: step_chunk(env, s, a))(env_state, actions)
    return env_state, Transition(obs=obs, chain=chain, reward=outcome.reward, done=outcome.done,
                                 truncated=outcome.truncated, final_obs=norms.obs.normalise(outcome.final_obs),
                                 env_steps=outcome.env_steps, episode_length=outcome.episode_length,
                                 diverged=outcome.diverged, tempo=tempo, final_metrics=outcome.final_metrics)


def collect(policy: PolicySpec, env: Env, norms: Normalisers, frozen: Any, finetuned: Any, env_state: State,
            key: jax.Array, num_steps: int, deterministic: bool = False, tempo_fn: TempoFn | None = None,
            sample_fn: SampleFn | None = None) -> tuple[State, Transition]:
    """``num_steps`` chunk steps of every env as one ``lax.scan``; returns the last env state and (T, N) data."""

    def step(env_state, step_key):
        return act_and_step(policy, env, norms, frozen, finetuned, env_state, step_key, deterministic, tempo_fn,
                            sample_fn)

    return jax.lax.scan(step, env_state, jax.random.split(key, num_steps))


def no_counts() -> dict[str, jax.Array]:
    """A fine-tuning state's iteration and ``counted``'s counters, all at zero: its start."""
    zero = jnp.int32(0)
    return {"iteration": zero, "env_steps": zero, "episodes": zero, "failed_episodes": zero, "diverged_chunks": zero}


def counted(state: Any, traj: Transition) -> Any:
    """A fine-tuning state with its counters (env_steps, episodes, failed_episodes, diverged_chunks, all since
    fine-tuning began) advanced by a rollout's (T, N) transitions."""
    ended = traj.done | traj.truncated
    return state.replace(env_steps=state.env_steps + traj.env_steps.sum(), episodes=state.episodes + ended.sum(),
                         failed_episodes=state.failed_episodes + traj.truncated.sum(),
                         diverged_chunks=state.diverged_chunks + traj.diverged.sum())


def train_metrics(state: Any, traj: Transition) -> dict[str, jax.Array]:
    """What a rollout did (its episodes, their success and length) and the ``counted`` state's counters."""
    ended = (traj.done | traj.truncated).sum()
    successes = traj.done.sum()
    return {
        "train/episodes": ended,
        "train/success_rate": successes / jnp.maximum(ended, 1),
        "train/episode_length": (traj.episode_length * traj.done).sum() / jnp.maximum(successes, 1),
        "train/env_steps": state.env_steps,
        "train/failed_episodes": state.failed_episodes,
        "train/diverged_chunks": state.diverged_chunks,
        "train/chunk_reward": traj.reward.mean(),
    }

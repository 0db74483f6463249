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
    chain: jax.Array  # (Kf + 1, H, A) fine-tuned denoising chain; chain[-1] is the normalised chunk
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


def act_and_step(policy: PolicySpec, env: Env, norms: Normalisers, frozen: Any, finetuned: Any, env_state: State,
                 key: jax.Array, deterministic: bool = False, tempo_fn: TempoFn | None = None
                 ) -> tuple[State, Transition]:
    """Samples one chunk per env (N envs batched in ``env_state``), executes its first Ha actions.

    With ``tempo_fn`` (SpeedTuning) the chunk is first accelerated by the tempo it picks per env.
    """
    obs = norms.obs.normalise(env_state.obs)
    key_act, key_tempo = jax.random.split(key)
    chunk, chain = policy.act(frozen, finetuned, obs, key_act, deterministic=deterministic)
    tempo = jnp.ones(obs.shape[:1]) if tempo_fn is None else tempo_fn(obs, key_tempo)
    actions = norms.action.denormalise(accel(chunk, tempo, policy.exec_horizon))
    env_state, outcome = jax.vmap(lambda s, a: step_chunk(env, s, a))(env_state, actions)
    return env_state, Transition(obs=obs, chain=chain, reward=outcome.reward, done=outcome.done,
                                 truncated=outcome.truncated, final_obs=norms.obs.normalise(outcome.final_obs),
                                 env_steps=outcome.env_steps, episode_length=outcome.episode_length,
                                 diverged=outcome.diverged, tempo=tempo, final_metrics=outcome.final_metrics)


def collect(policy: PolicySpec, env: Env, norms: Normalisers, frozen: Any, finetuned: Any, env_state: State,
            key: jax.Array, num_steps: int, deterministic: bool = False, tempo_fn: TempoFn | None = None
            ) -> tuple[State, Transition]:
    """``num_steps`` chunk steps of every env as one ``lax.scan``; returns the last env state and (T, N) data."""

    def step(env_state, step_key):
        return act_and_step(policy, env, norms, frozen, finetuned, env_state, step_key, deterministic, tempo_fn)

    return jax.lax.scan(step, env_state, jax.random.split(key, num_steps))

"""What every environment shares: the State dataclass, the Env protocol, and chunked auto-reset stepping.

Shapes:
    Do  observation dimension;  A action dimension;  Ha actions executed per chunk
    ... leading batch dimensions come from jax.vmap, never from the env itself
"""

from __future__ import annotations

from typing import Any, Protocol

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class State:
    physics: Any  # the env's own simulator state (a maze position, an mjx.Data)
    obs: jax.Array  # (Do,) float32
    reward: jax.Array  # () float32, the reward of the last step
    done: jax.Array  # () bool, terminated (success) at the last step
    truncated: jax.Array  # () bool, hit the time limit at the last step
    steps: jax.Array  # () int32, env steps in this episode
    key: jax.Array  # the env's own key, split for each reset
    metrics: dict[str, jax.Array]  # float32 values, () or per subtask (S,), e.g. {"success": ...}


class Env(Protocol):
    observation_size: int
    action_size: int
    time_limit: int

    def reset(self, key: jax.Array) -> State: ...

    def step(self, state: State, action: jax.Array) -> State: ...


class FrameStack:
    """An env whose observation is its last ``frames`` observations, oldest first: (frames * Do,).

    Diffusion Policy and robomimic condition on two frames, so that the policy sees where in a motion (or a
    pause) the demonstrator is, which one frame of positions cannot tell. A reset repeats its first
    observation ``frames`` times, as ``data.stack_frames`` pads the start of a demo.
    """

    def __init__(self, env: Env, frames: int):
        if frames < 1:
            raise ValueError(f"frames must be at least 1, got {frames}")
        self.env, self.frames = env, frames
        self.frame_size = env.observation_size
        self.observation_size = frames * env.observation_size
        self.action_size, self.time_limit = env.action_size, env.time_limit

    def __getattr__(self, name: str) -> Any:  # the wrapped env's task helpers (object_pose, cfg, ...)
        if name == "env":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.env, name)

    def reset(self, key: jax.Array) -> State:
        state = self.env.reset(key)
        return state.replace(obs=jnp.tile(state.obs, self.frames))

    def step(self, state: State, action: jax.Array) -> State:
        stepped = self.env.step(state, action)  # the wrapped step reads the physics, never the stacked obs
        return stepped.replace(obs=jnp.concatenate([state.obs[self.frame_size:], stepped.obs]))


def with_frames(env: Env, frames: int) -> Env:
    """``env`` observing its last ``frames`` observations (itself for one frame)."""
    return env if frames == 1 else FrameStack(env, frames)


def strongly_typed(tree: Any) -> Any:
    """Strips weak types so that jitted steps see one signature and compile once (a weak-typed leaf would
    retrace the step on its second call)."""
    return jax.tree.map(lambda x: jax.lax.convert_element_type(x, jnp.asarray(x).dtype) if hasattr(x, "dtype") else x,
                        tree)


def finish_step(env: Env, state: State, physics: Any, obs: jax.Array, success: jax.Array,
                reward: jax.Array | None = None) -> State:
    """The common tail of every step: termination on success, time-limit truncation, and the sparse reward
    (1 at success) unless the task gives its own ``reward``."""
    steps = state.steps + 1
    success = success & ~state.done
    return state.replace(
        physics=physics,
        obs=obs,
        reward=success.astype(jnp.float32) if reward is None else reward,
        done=success,
        truncated=(steps >= env.time_limit) & ~success,
        steps=steps,
        metrics={**state.metrics, "success": success.astype(jnp.float32)},
    )


@struct.dataclass
class ChunkOutcome:
    """What one executed action chunk did to one env."""

    reward: jax.Array  # () float32, summed over the executed steps
    done: jax.Array  # () bool, the episode succeeded inside the chunk
    truncated: jax.Array  # () bool, it ran out of time inside the chunk
    final_obs: jax.Array  # (Do,) the observation before any auto-reset
    env_steps: jax.Array  # () int32, actions actually executed (the rest are skipped after an episode end)
    episode_length: jax.Array  # () int32, the finished episode's length (0 if it goes on)
    diverged: jax.Array  # () bool, the physics produced NaN / inf / out-of-bound values and the episode was cut
    final_metrics: dict[str, jax.Array]  # the env's episode metrics before any auto-reset (e.g. path_length)


PHYSICS_BOUND = 1e6  # any float of the physics or observation beyond this means the simulation blew up


def healthy(state: State) -> jax.Array:
    """Whether every float leaf of the physics' vitals and the observation is finite and within PHYSICS_BOUND."""
    # a physics state may name its ``vitals`` (e.g. qpos and qvel of an mjx.Data, whose solver internals are huge)
    vitals = getattr(state.physics, "vitals", state.physics)
    leaves = [x for x in jax.tree.leaves((vitals, state.obs)) if jnp.issubdtype(x.dtype, jnp.floating)]
    return jnp.all(jnp.stack([jnp.all(jnp.abs(x) < PHYSICS_BOUND) for x in leaves]))  # False for NaN too


def _where(condition: jax.Array, a: Any, b: Any) -> Any:
    return jax.tree.map(lambda x, y: jnp.where(condition, x, y), a, b)


def step_chunk(env: Env, state: State, actions: jax.Array) -> tuple[State, ChunkOutcome]:
    """Executes actions (Ha, A) in order, stops at the episode's end, then auto-resets.

    A finished episode ignores the rest of the chunk, so no env step is counted after the end. A step
    whose physics turns NaN / inf or leaves PHYSICS_BOUND is discarded: the episode is cut at the last finite state as if by the
    time limit (so the learner bootstraps from a finite state and never sees the broken one), then reset.
    """

    def one(carry, action):
        state, reward, ended, diverged, executed = carry
        stepped = env.step(state, action)
        broken = ~healthy(stepped)
        stepped = _where(broken, state.replace(truncated=jnp.ones_like(state.truncated)), stepped)
        state = _where(ended, state, stepped)
        reward = reward + jnp.where(ended | broken, 0.0, stepped.reward)
        executed = executed + jnp.where(ended, 0, 1).astype(jnp.int32)
        diverged = diverged | (broken & ~ended)
        return (state, reward, ended | state.done | state.truncated, diverged, executed), None

    fresh = state.replace(done=jnp.zeros_like(state.done), truncated=jnp.zeros_like(state.truncated))
    init = (fresh, jnp.float32(0.0), jnp.bool_(False), jnp.bool_(False), jnp.int32(0))
    (final, reward, ended, diverged, executed), _ = jax.lax.scan(one, init, actions)
    outcome = ChunkOutcome(reward=reward, done=final.done, truncated=final.truncated, final_obs=final.obs,
                           env_steps=executed, episode_length=jnp.where(ended, final.steps, 0), diverged=diverged,
                           final_metrics=final.metrics)
    key, reset_key = jax.random.split(final.key)
    restarted = env.reset(reset_key).replace(key=key)
    next_state = _where(ended, restarted, final.replace(key=key))
    return next_state, outcome

"""Any sajax env as a ``brax.envs.Env``, so that Brax's trainers and wrappers run on it unchanged.

Shapes:
    Do  observation dim;  A action dim;  leading batch dims come from Brax's VmapWrapper

    from brax.envs.wrappers.training import wrap
    from envs import brax_env, maze
    env = brax_env.BraxEnv(maze.Maze(), low=(0, 0), high=(3, 3))
    wrapped = wrap(env, episode_length=env.episode_length)   # vmap, time limit, auto-reset: Brax's own

Actions: Brax's policies act in [-1, 1]^A; the adapter maps them affinely onto the box [low, high] of the env's
absolute actions (``from_demos``: the demonstrations' range, as the diffusion policy's action normaliser).
The episode's time limit is Brax's EpisodeWrapper's (``episode_length`` = the env's), which marks the cut as a
truncation; the adapter reports ``done`` only for a success or a diverged step. The divergence guard is
sajax's (``core.healthy``): a step whose physics turns NaN / inf is discarded, the episode ends at the last
finite state with no reward (it is a termination to Brax, so nothing is bootstrapped from the broken state),
and ``metrics["diverged"]`` counts it. ``metrics["success"]`` is 1 at the step that succeeds, so the episode sum
that Brax's wrappers report is the success rate.

Brax 0.14's PPO calls ``jax.device_put_replicated``, which jax 0.10 removed: ``restore_removed_jax_api()`` puts
an equivalent back (a call of its own, so that importing this module changes nothing in jax).
"""

from __future__ import annotations

from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env as BraxBase
from brax.envs.base import State as BraxState

from envs.core import Env, State, healthy

RewardFn = Callable[[State, State], jax.Array]  # (state before, state after) -> reward ()


class BraxEnv(BraxBase):
    """``env`` under Brax's API; ``reward_fn`` replaces its sparse reward (e.g. a shaped one), the success and
    termination stay the env's."""

    def __init__(self, env: Env, low: Sequence[float], high: Sequence[float], reward_fn: RewardFn | None = None):
        low, high = np.asarray(low, np.float32), np.asarray(high, np.float32)
        if low.shape != (env.action_size,) or high.shape != (env.action_size,) or not np.all(high > low):
            raise ValueError(f"the action box needs low < high, each of the env's action size {env.action_size}; "
                             f"got low {low.tolist()}, high {high.tolist()}")
        self.env, self.reward_fn = env, reward_fn
        self.low, self.high = jnp.asarray(low), jnp.asarray(high)

    @classmethod
    def from_demos(cls, env: Env, demos: list[dict], reward_fn: RewardFn | None = None) -> "BraxEnv":
        """The action box of ``demos``' actions (a span of zero widened by 1e-3 either side)."""
        actions = np.concatenate([d["actions"] for d in demos])
        low, high = actions.min(0), actions.max(0)
        flat = high - low < 2e-3
        return cls(env, np.where(flat, low - 1e-3, low), np.where(flat, high + 1e-3, high), reward_fn)

    @property
    def observation_size(self) -> int:
        return self.env.observation_size

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def episode_length(self) -> int:
        """The env's time limit, for Brax's EpisodeWrapper (``wrap(env, episode_length=...)``)."""
        return self.env.time_limit

    def action(self, unit: jax.Array) -> jax.Array:
        """An action in [-1, 1]^A (clipped there) as the env's absolute action."""
        return self.low + (jnp.clip(unit, -1.0, 1.0) + 1.0) * 0.5 * (self.high - self.low)

    def _metrics(self, state: State, diverged: jax.Array) -> dict[str, jax.Array]:
        # per-step values only: Brax sums metrics over the episode (an env's running totals would be summed again)
        return {"success": state.metrics["success"].astype(jnp.float32), "diverged": diverged}

    def reset(self, rng: jax.Array) -> BraxState:
        state = self.env.reset(rng)
        zero = jnp.float32(0.0)
        return BraxState(pipeline_state=state, obs=state.obs, reward=zero, done=zero, metrics=self._metrics(state, zero))

    def step(self, state: BraxState, action: jax.Array) -> BraxState:
        before = state.pipeline_state
        stepped = self.env.step(before, self.action(action))
        broken = ~healthy(stepped)
        after = jax.tree.map(lambda old, new: jnp.where(broken, old, new), before, stepped)
        reward = stepped.reward if self.reward_fn is None else self.reward_fn(before, stepped)
        reward = jnp.where(broken, 0.0, reward).astype(jnp.float32)
        done = stepped.done | broken
        # a broken step keeps the state before it, whose success is 0 (a success would have ended that episode);
        # metrics keep the keys they came with (Brax's wrappers add some, its scans need the structure fixed)
        return state.replace(pipeline_state=after, obs=after.obs, reward=reward, done=done.astype(jnp.float32),
                             metrics={**state.metrics, **self._metrics(after, broken.astype(jnp.float32))})


def evaluate(env: BraxEnv, policy, key: jax.Array, episodes: int) -> dict[str, jax.Array]:
    """Success rate and execution time (mean length of the successful episodes) of ``policy(obs (E, Do)) ->
    actions (E, A) in [-1, 1]`` over ``episodes`` first episodes run side by side, as ``sajax.evaluate`` reports
    a diffusion policy's."""
    state = jax.vmap(env.reset)(jax.random.split(key, episodes))
    step = jax.vmap(env.step)

    def one(carry, t):
        state, ended, success, length = carry
        state = step(state, policy(state.obs))
        newly = ~ended & ((state.done > 0) | (t + 1 >= env.episode_length))
        success = jnp.where(newly, state.metrics["success"] > 0, success)
        length = jnp.where(newly, t + 1, length)
        return (state, ended | newly, success, length), None

    none = jnp.zeros(episodes, bool)
    (_, _, success, length), _ = jax.lax.scan(one, (state, none, none, jnp.zeros(episodes, jnp.int32)),
                                              jnp.arange(env.episode_length))
    count = success.sum()
    return {"success_rate": count / episodes,
            "execution_time": jnp.where(count > 0, (length * success).sum() / jnp.maximum(count, 1), jnp.nan)}


def restore_removed_jax_api() -> None:
    """Defines ``jax.device_put_replicated(x, devices)`` (x stacked once per device, one slice on each) where this
    jax no longer has it, for Brax's trainers."""
    try:
        jax.device_put_replicated  # noqa: B018
        return
    except AttributeError:
        pass
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    def device_put_replicated(x, devices):
        sharding = NamedSharding(Mesh(np.asarray(devices), ("replica",)), PartitionSpec("replica"))
        return jax.device_put(jax.tree.map(lambda a: jnp.stack([jnp.asarray(a)] * len(devices)), x), sharding)

    jax.device_put_replicated = device_put_replicated

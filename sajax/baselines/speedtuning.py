"""SpeedTuning (Yuan et al. 2025) as the paper's baseline: a DQN picks the tempo of each chunk of a frozen policy.

Shapes:
    N   parallel envs;  T chunk steps per env per iteration;  C replay capacity;  B minibatch
    V   discrete tempos (1, 2, 3, 4);  Z return atoms of the distributional Q (100 on [0, 1])
    Do  observation dim

The pre-trained diffusion policy never changes; its predicted chunk (horizon 6 for the maze, 32 for the
robots, so that a tempo of 4 still has actions to skip to) is accelerated by the chosen tempo with
``accel`` and its first Ha actions are executed. The Q function is categorical (C51) over returns in
[0, 1] (sparse reward), trained from an on-device replay buffer with k-step returns over chunk steps
and a Polyak-averaged target network; exploration is epsilon-greedy.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from envs.core import Env, State
from sajax import replay
from sajax.data import Normalisers
from sajax.networks import mish
from sajax.policy import PolicySpec
from sajax.rollout import Transition, collect, counted, no_counts


@dataclasses.dataclass(frozen=True)
class SpeedTuningConfig:
    tempos: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
    num_envs: int = 50
    steps_per_iter: int = 9  # chunk steps per env per iteration
    updates_per_iter: int = 50
    batch_size: int = 256
    capacity: int = 100_000
    hidden: tuple[int, ...] = (1024, 1024, 1024, 1024)
    bins: int = 100
    backup_steps: int = 3  # k of the k-step return (the paper's for Can, Square and Kitchen; Maze and Lift: 1)
    gamma: float = 0.99
    lr: float = 3e-4
    lr_final: float = 3e-5
    decay_iters: int = 200  # the cosine learning-rate decay and the epsilon schedule span this many iterations
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    target_tau: float = 0.01


class DistributionalQ(nn.Module):
    """obs (B, Do) -> logits (B, V, Z)."""

    num_tempos: int
    bins: int
    hidden: Sequence[int]

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        h = obs
        for width in self.hidden:
            h = mish(nn.Dense(width)(h))
        return nn.Dense(self.num_tempos * self.bins)(h).reshape(obs.shape[0], self.num_tempos, self.bins)


@struct.dataclass
class TempoStep:
    """One replay row."""

    obs: jax.Array  # (Do,)
    action: jax.Array  # () tempo index
    ret: jax.Array  # () k-step discounted reward
    discount: jax.Array  # () gamma^j of the bootstrap, 0 after a success
    next_obs: jax.Array  # (Do,)


@struct.dataclass
class SpeedTuningState:
    policy_params: Any  # the frozen pre-trained policy
    params: Any
    target_params: Any
    opt_state: Any
    replay: replay.Replay  # of TempoStep rows
    env_state: State
    key: jax.Array
    iteration: jax.Array
    env_steps: jax.Array
    episodes: jax.Array
    failed_episodes: jax.Array
    diverged_chunks: jax.Array


def k_step_targets(traj: Transition, k: int, gamma: float) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(return, bootstrap discount, bootstrap obs) per (T, N) step, stopping at episode ends and the segment end."""
    T = traj.reward.shape[0]
    t = jnp.arange(T)[:, None]
    ended = traj.done | traj.truncated
    ret = jnp.zeros_like(traj.reward)
    discount = jnp.zeros_like(traj.reward)
    next_obs = traj.final_obs
    alive = jnp.ones_like(traj.reward, bool)
    for j in range(k):
        index = jnp.minimum(t + j, T - 1) * jnp.ones_like(traj.reward, jnp.int32)
        take = lambda x: jnp.take_along_axis(x, index.reshape(index.shape + (1,) * (x.ndim - 2)), axis=0)  # noqa: E731, B023
        ret = ret + jnp.where(alive, gamma**j * take(traj.reward), 0.0)
        stop = alive & (take(ended) | (j == k - 1) | (t + j >= T - 1))
        discount = jnp.where(stop, gamma ** (j + 1) * (1.0 - take(traj.done)), discount)
        next_obs = jnp.where(stop[..., None], take(traj.final_obs), next_obs)
        alive = alive & ~stop
    return ret, discount, next_obs


def make_speedtuning(cfg: SpeedTuningConfig, policy: PolicySpec, env: Env, norms: Normalisers
                     ) -> tuple[Callable, Callable, Callable]:
    """Returns pure ``init(key, policy_params)``, ``iterate(state) -> (state, metrics)`` and
    ``greedy_tempo(params) -> tempo_fn`` for evaluation."""
    tempos = jnp.asarray(cfg.tempos, jnp.float32)
    q = DistributionalQ(len(cfg.tempos), cfg.bins, cfg.hidden)
    atoms = jnp.linspace(0.0, 1.0, cfg.bins)
    optimiser = optax.adam(optax.cosine_decay_schedule(cfg.lr, cfg.decay_iters * cfg.updates_per_iter,
                                                       alpha=cfg.lr_final / cfg.lr))

    def q_mean(params, obs):
        return (jax.nn.softmax(q.apply(params, obs), axis=-1) * atoms).sum(-1)  # (B, V)

    def greedy_tempo(params) -> Callable:
        return lambda obs, key: tempos[jnp.argmax(q_mean(params, obs), axis=-1)]

    def init(key: jax.Array, policy_params: Any) -> SpeedTuningState:
        key_q, key_env, key = jax.random.split(key, 3)
        params = q.init(key_q, jnp.zeros((1, policy.obs_dim)))
        obs = jnp.zeros(policy.obs_dim)
        row = TempoStep(obs=obs, action=jnp.int32(0), ret=jnp.float32(0), discount=jnp.float32(0), next_obs=obs)
        return SpeedTuningState(policy_params=policy_params, params=params, target_params=params,
                                opt_state=optimiser.init(params), replay=replay.empty(row, cfg.capacity),
                                env_state=jax.vmap(env.reset)(jax.random.split(key_env, cfg.num_envs)), key=key,
                                **no_counts())

    def loss_fn(params, target_params, batch: TempoStep):
        obs, action, ret, discount, next_obs = batch.obs, batch.action, batch.ret, batch.discount, batch.next_obs
        next_action = jnp.argmax(q_mean(params, next_obs), axis=-1)  # double DQN: online picks, target values
        next_probs = jax.nn.softmax(q.apply(target_params, next_obs), axis=-1)
        next_probs = jnp.take_along_axis(next_probs, next_action[:, None, None], axis=1)[:, 0]  # (B, Z)
        shifted = jnp.clip(ret[:, None] + discount[:, None] * atoms[None, :], 0.0, 1.0)  # (B, Z)
        position = shifted * (cfg.bins - 1)
        lower = jnp.floor(position).astype(jnp.int32)
        upper = jnp.minimum(lower + 1, cfg.bins - 1)
        weight_upper = position - lower
        target = jax.vmap(lambda lo, up, wu, p: jnp.zeros(cfg.bins).at[lo].add(p * (1.0 - wu)).at[up].add(p * wu))(
            lower, upper, weight_upper, next_probs)
        logits = jnp.take_along_axis(q.apply(params, obs), action[:, None, None], axis=1)[:, 0]
        return -(jax.lax.stop_gradient(target) * jax.nn.log_softmax(logits)).sum(-1).mean()

    def iterate(state: SpeedTuningState) -> tuple[SpeedTuningState, dict[str, jax.Array]]:
        key, key_roll, key_eps, key_batch = jax.random.split(state.key, 4)
        progress = jnp.minimum(state.iteration / cfg.decay_iters, 1.0)
        epsilon = cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * progress

        def explore(obs, step_key):
            key_coin, key_random = jax.random.split(step_key)
            random = jax.random.randint(key_random, obs.shape[:1], 0, len(cfg.tempos))
            greedy = jnp.argmax(q_mean(state.params, obs), axis=-1)
            return tempos[jnp.where(jax.random.uniform(key_coin, obs.shape[:1]) < epsilon, random, greedy)]

        env_state, traj = collect(policy, env, norms, state.policy_params, state.policy_params, state.env_state,
                                  key_roll, cfg.steps_per_iter, tempo_fn=explore)
        ret, discount, next_obs = k_step_targets(traj, cfg.backup_steps, cfg.gamma)
        action = jnp.argmin(jnp.abs(traj.tempo[..., None] - tempos), axis=-1)
        flat = lambda x: x.reshape((-1,) + x.shape[2:])  # noqa: E731
        buffer = replay.add(state.replay, jax.tree.map(flat, TempoStep(obs=traj.obs, action=action, ret=ret,
                                                                        discount=discount, next_obs=next_obs)))

        def update(carry, update_key):
            params, target_params, opt_state = carry
            loss, grads = jax.value_and_grad(loss_fn)(params, target_params,
                                                      replay.sample(buffer, update_key, cfg.batch_size))
            updates, opt_state = optimiser.update(grads, opt_state, params)
            params = optax.apply_updates(params, updates)
            target_params = optax.incremental_update(params, target_params, cfg.target_tau)
            return (params, target_params, opt_state), loss

        (params, target_params, opt_state), loss = jax.lax.scan(
            update, (state.params, state.target_params, state.opt_state),
            jax.random.split(key_batch, cfg.updates_per_iter))
        state = counted(state.replace(params=params, target_params=target_params, opt_state=opt_state, replay=buffer,
                                      env_state=env_state, key=key, iteration=state.iteration + 1), traj)
        return state, {"losses/q": loss.mean(), "train/epsilon": epsilon, "train/mean_tempo": traj.tempo.mean()}

    return init, iterate, greedy_tempo

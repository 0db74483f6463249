"""DPPO fine-tuning of a pre-trained diffusion policy under sparse reward.

Shapes:
    N   parallel envs;  T chunk steps per env per iteration;  R = T * N chunk samples
    Kf  fine-tuned denoising steps;  P = R * Kf (chunk, denoising step) pairs;  M minibatch of pairs
    H   action horizon;  A action dim;  Do obs dim

One iteration = rollout (T chunk steps of N envs, on device) -> GAE over chunk steps -> ``epochs`` passes of
minibatches over the P pairs, each a ``dppo_loss`` gradient step. The whole iteration is one pure function,
so ``jax.vmap`` runs seeds (and methods) side by side.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from envs.core import Env, State
from sajax import diffusion, losses
from sajax.data import Normalisers
from sajax.errors import InputError
from sajax.networks import Critic
from sajax.policy import PolicySpec
from sajax.rollout import Transition, collect, counted, no_counts, train_metrics

# the loss's knobs that make_finetune fills from the PolicySpec (the policy's, whatever DPPOConfig.loss holds)
POLICY_LOSS_FIELDS = ("finetuned_steps", "exec_horizon", "min_std")


@dataclasses.dataclass(frozen=True)
class DPPOConfig:
    num_envs: int = 50
    steps_per_iter: int = 9  # chunk steps per env per iteration (env steps = this * exec horizon * envs)
    epochs: int = 10
    minibatch_size: int = 450  # (chunk, denoising step) pairs per gradient step
    actor_lr: float = 1e-5
    critic_lr: float = 1e-3
    max_grad_norm: float = 1.0
    gamma: float = 0.99
    gae_lambda: float = 0.95
    critic_warmup_iters: int = 0  # first iterations update only the critic
    loss: losses.DPPOLossConfig = losses.DPPOLossConfig()  # clip schedule, gamma_denoise, value weight

    def minibatches(self, finetuned_steps: int) -> int:
        pairs = self.num_envs * self.steps_per_iter * finetuned_steps
        if pairs < self.minibatch_size:
            raise InputError(f"minibatch_size {self.minibatch_size} exceeds the {pairs} (chunk, denoising step) "
                             f"pairs of an iteration (num_envs * steps_per_iter * finetuned_steps)")
        return pairs // self.minibatch_size


@struct.dataclass
class FinetuneState:
    frozen: Any  # pre-trained denoiser params: the first K - Kf denoising steps
    params: dict[str, Any]  # {"actor": fine-tuned copy, "critic": V(s)}
    opt_state: Any
    env_state: State  # (N,) envs, carried across iterations
    key: jax.Array
    iteration: jax.Array
    env_steps: jax.Array  # counters since fine-tuning began
    episodes: jax.Array
    failed_episodes: jax.Array  # episodes that ended without success (time limit or diverged physics)
    diverged_chunks: jax.Array  # chunks cut by NaN / inf physics


def make_finetune(cfg: DPPOConfig, policy: PolicySpec, env: Env, norms: Normalisers
                  ) -> tuple[Callable[[jax.Array, Any], FinetuneState], Callable]:
    """Returns pure ``init(key, pretrained_params)`` and ``iterate(state) -> (state, metrics)``."""
    critic = Critic()
    schedule = policy.schedule
    num_minibatches = cfg.minibatches(policy.finetuned_steps)
    loss_cfg = dataclasses.replace(cfg.loss, **{name: getattr(policy, name) for name in POLICY_LOSS_FIELDS})
    group = lambda lr: optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(lr))  # noqa: E731
    optimiser = optax.multi_transform({"actor": group(cfg.actor_lr), "critic": group(cfg.critic_lr)},
                                      {"actor": "actor", "critic": "critic"})
    loss_fn = jax.value_and_grad(losses.dppo_loss, has_aux=True)

    def init(key: jax.Array, pretrained: Any) -> FinetuneState:
        key_critic, key_env, key = jax.random.split(key, 3)
        params = {"actor": pretrained, "critic": critic.init(key_critic, jnp.zeros((1, policy.obs_dim)))}
        env_state = jax.vmap(env.reset)(jax.random.split(key_env, cfg.num_envs))
        return FinetuneState(frozen=pretrained, params=params, opt_state=optimiser.init(params), env_state=env_state,
                             key=key, **no_counts())

    def advantages(params, traj: Transition, last_obs: jax.Array):
        value = lambda obs: critic.apply(params["critic"], obs)  # noqa: E731
        return losses.gae(traj.reward, value(traj.obs), traj.done, traj.truncated, value(last_obs), cfg.gamma,
                          cfg.gae_lambda, final_values=value(traj.final_obs))

    def iterate(state: FinetuneState) -> tuple[FinetuneState, dict[str, jax.Array]]:
        key, key_roll, key_perm = jax.random.split(state.key, 3)
        env_state, traj = collect(policy, env, norms, state.frozen, state.params["actor"], state.env_state,
                                  key_roll, cfg.steps_per_iter)
        advantage, target = advantages(state.params, traj, norms.obs.normalise(env_state.obs))
        flat = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), traj)  # (R, ...)
        old_log_prob = diffusion.chain_log_prob(policy.denoise, state.params["actor"], schedule, flat.obs, flat.chain,
                                                min_std=policy.min_std, exec_horizon=policy.exec_horizon)  # (R, Kf)
        num_pairs = old_log_prob.size
        learn_actor = state.iteration >= cfg.critic_warmup_iters

        def minibatch(carry, pair_index):
            params, opt_state = carry
            row, k = pair_index // policy.finetuned_steps, pair_index % policy.finetuned_steps
            batch = losses.DenoisingBatch(obs=flat.obs[row], x_prev=flat.chain[row, k], x_next=flat.chain[row, k + 1],
                                          k=k, old_log_prob=old_log_prob[row, k], advantage=advantage.reshape(-1)[row],
                                          target_return=target.reshape(-1)[row])
            (_, metrics), grads = loss_fn(params, batch, denoise=policy.denoise, value_fn=critic.apply,
                                          schedule=schedule, cfg=loss_cfg)
            grads = {"actor": jax.tree.map(lambda g: g * learn_actor, grads["actor"]), "critic": grads["critic"]}
            updates, opt_state = optimiser.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), metrics

        order = jax.vmap(lambda k: jax.random.permutation(k, num_pairs))(jax.random.split(key_perm, cfg.epochs))
        order = order[:, : num_minibatches * cfg.minibatch_size].reshape(-1, cfg.minibatch_size)
        (params, opt_state), metrics = jax.lax.scan(minibatch, (state.params, state.opt_state), order)

        state = counted(state.replace(params=params, opt_state=opt_state, env_state=env_state, key=key,
                                      iteration=state.iteration + 1), traj)
        metrics = {**jax.tree.map(jnp.mean, metrics), **train_metrics(state, traj),
                   "train/updates_per_env_step": num_minibatches * cfg.epochs / jnp.maximum(traj.env_steps.sum(), 1)}
        return state, metrics

    return init, iterate

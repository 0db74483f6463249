"""PA-RL fine-tuning (Mark et al., "Policy Agnostic RL") as the SpeedAug paper runs it: actions chosen by a
critic among the policy's own samples, and distilled back into the policy by supervised learning.

Shapes:
    N   parallel envs;  T chunk steps per env per iteration;  R = T * N transitions;  Cap replay capacity
    n   chunks sampled per observation;  k best of them kept
    Bq  critic batch;  Bp policy batch
    H   action horizon;  Ha executed actions per chunk;  A action dim;  Do obs dim
    C   chain length: Kf + 1 for a DDPM policy, F + 1 for a flow (``PolicySpec.act``)

One iteration, one pure function (``jax.vmap`` runs seeds and methods side by side, as ``dppo.make_finetune``):
    1. rollout with the behaviour policy pi_opt: n chunks from pi per observation, the best k by Q (optionally
       moved up Q's gradient), one of them drawn with probabilities softmax(Q / temperature);
    2. its R transitions (the chosen chunk with its chain) into an on-device replay buffer;
    3. critic_utd * R gradient steps of Q and V on batches Bq of the buffer:
           L_Q = (r + gamma' V(s') - Q(s, a))^2,  gamma' = gamma per chunk step, 0 after a success,
           L_V = (Q_target(s, a) - V(s))^2,  Q_target Polyak-averaged; a separate V spares sampling pi at s';
    4. policy_utd * R distillation steps of the buffer's chosen chunks into pi, batches Bp:
           DDPM: the step-wise BC loss -log N(a^{k-1} | mu(s, a^k), sigma_k^2) on the chosen chunk's fine-tuned
                 chain, sigma_k floored at min_std as in its sampling (DPPO's denoising MDP, imitated instead of
                 policy-gradient; the first K - Kf steps stay frozen);
           flow: the flow-matching velocity loss on the chosen chunk, optionally minus dpo_weight times a DPO
                 term that prefers the best sample over the worst against the pre-trained flow.
Q sees the observation and the executed part of the chunk (Ha x A), which is all the env step does with it.
The distilled policy pi is what evaluation runs (deterministically, like DPPO's); pi_opt only collects data.
The chunks distilled are the ones pi_opt chose when it collected them (resampling pi_opt at every distillation
batch would cost n x K network passes per row).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from envs.core import Env, State
from sajax import diffusion, flow, replay
from sajax.data import Normalisers
from sajax.errors import InputError
from sajax.networks import Critic
from sajax.policy import PolicySpec
from sajax.rollout import collect, counted, no_counts, train_metrics


@dataclasses.dataclass(frozen=True)
class PARLConfig:
    """The paper's PA-RL hyperparameters (its table "PA-RL Hyperparameters", simulation column) where it gives them."""

    num_envs: int = 50
    steps_per_iter: int = 9  # chunk steps per env per iteration
    samples: int = 5  # n
    best: int = 5  # k: the paper keeps all n
    temperature: float = 0.04  # of the softmax over the best k's Q; 0: argmax
    local_steps: int = 0  # gradient ascent steps on Q per kept chunk (the paper: disabled)
    local_lr: float = 0.01
    q_hidden: tuple[int, ...] = (1024, 1024, 1024)
    v_hidden: tuple[int, ...] = (256, 256, 256)
    critic_batch: int = 256
    critic_lr: float = 3e-4
    critic_utd: int = 8  # critic gradient steps per transition collected
    policy_batch: int = 1024
    policy_lr: float = 1e-5
    policy_utd: int = 1  # distillation gradient steps per transition collected
    max_grad_norm: float = 1.0
    gamma: float = 0.99  # per chunk step
    target_tau: float = 0.005  # Polyak rate of Q_target
    capacity: int = 100_000  # transitions in the replay buffer
    dpo_weight: float = 0.0  # flow only: the DPO term's weight alpha (the paper's robot runs: 0.01-0.1, then 0)
    dpo_beta: float = 1.0  # the DPO term's inverse temperature

    def __post_init__(self):
        if not 1 <= self.best <= self.samples:
            raise InputError(f"PA-RL keeps the best k of n samples: need 1 <= k <= n, got k={self.best}, n={self.samples}")
        if self.temperature < 0 or self.local_steps < 0 or self.critic_utd < 0 or self.policy_utd < 0:
            raise InputError("temperature, local_steps, critic_utd and policy_utd must be >= 0")


@struct.dataclass
class ChosenStep:
    """One replay row: a transition of the behaviour policy."""

    obs: jax.Array  # (Do,) normalised
    chain: jax.Array  # (C, H, A) the chosen chunk's chain; chain[-1] is the chunk (moved by local ascent if on)
    worst: jax.Array  # (H, A) the lowest-Q sample of the n (the DPO term's rejected chunk)
    reward: jax.Array  # () summed over the executed actions
    discount: jax.Array  # () gamma, 0 after a success
    next_obs: jax.Array  # (Do,) normalised, before an auto-reset


@struct.dataclass
class PARLState:
    frozen: Any  # the pre-trained policy: DDPM's first K - Kf steps, the DPO term's reference
    params: dict[str, Any]  # {"actor": the distilled policy, "q": Q(s, a), "v": V(s)}
    q_target: Any
    opt_state: dict[str, Any]  # {"actor": ..., "critic": ...}
    replay: replay.Replay  # of ChosenStep rows
    env_state: State
    key: jax.Array
    iteration: jax.Array
    env_steps: jax.Array  # counters since fine-tuning began
    episodes: jax.Array
    failed_episodes: jax.Array
    diverged_chunks: jax.Array


def select(q_values: jax.Array, best: int, temperature: float, key: jax.Array) -> jax.Array:
    """pi_opt's choice among n samples per observation: q_values (n, N) -> the chosen sample's index (N,), drawn
    from softmax(Q / temperature) over the best ``best`` (the highest Q where temperature is 0)."""
    top_q, top = jax.lax.top_k(q_values.T, best)  # (N, k), descending
    if temperature == 0:
        return top[:, 0]
    pick = jax.random.categorical(key, top_q / temperature, axis=-1)
    return jnp.take_along_axis(top, pick[:, None], axis=1)[:, 0]


def critic_losses(q_params: Any, v_params: Any, q_target: Any, batch: ChosenStep, q_fn: Callable, v_fn: Callable
                  ) -> tuple[jax.Array, dict[str, jax.Array]]:
    """L_Q + L_V on a batch of replay rows (the module docstring's equations)."""
    chunk = batch.chain[:, -1]
    target = batch.reward + batch.discount * jax.lax.stop_gradient(v_fn(v_params, batch.next_obs))
    q_loss = jnp.mean((target - q_fn(q_params, batch.obs, chunk)) ** 2)
    v_loss = jnp.mean((jax.lax.stop_gradient(q_fn(q_target, batch.obs, chunk)) - v_fn(v_params, batch.obs)) ** 2)
    return q_loss + v_loss, {"losses/q": q_loss, "losses/v": v_loss}


def stepwise_bc_loss(policy: PolicySpec, params: Any, obs: jax.Array, chain: jax.Array, key: jax.Array) -> jax.Array:
    """-log N(chain[k + 1] | mu(obs, chain[k]), max(sigma, min_std)^2) at one fine-tuned step k per row, drawn
    uniformly; averaged over the whole chunk (H x A), unclipped."""
    finetuned = chain.shape[1] - 1
    k = jax.random.randint(key, obs.shape[:1], 0, finetuned)
    rows = jnp.arange(obs.shape[0])
    log_prob = diffusion.step_log_prob(policy.denoise, params, policy.schedule, obs, chain[rows, k], chain[rows, k + 1],
                                       finetuned - 1 - k, min_std=policy.min_std, exec_horizon=policy.horizon,
                                       clip=False)
    return -jnp.mean(log_prob)


def flow_distillation_loss(policy: PolicySpec, params: Any, reference: Any, obs: jax.Array, chosen: jax.Array,
                           worst: jax.Array, key: jax.Array, dpo_weight: float, dpo_beta: float) -> jax.Array:
    """The velocity loss on the chosen chunks, minus ``dpo_weight`` times Diffusion-DPO's log sigma(-beta
    [(L(best) - L_ref(best)) - (L(worst) - L_ref(worst))]) (the same noise and tau for all four)."""
    key_tau, key_noise = jax.random.split(key)
    tau = jax.random.uniform(key_tau, obs.shape[:1])
    noise = jax.random.normal(key_noise, chosen.shape)
    error = lambda p, a: flow.velocity_error(policy.denoise, p, a, obs, noise, tau)  # noqa: E731
    best = error(params, chosen)
    loss = jnp.mean(best)
    if dpo_weight:
        margin = (best - error(reference, chosen)) - (error(params, worst) - error(reference, worst))
        loss = loss - dpo_weight * jnp.mean(jax.nn.log_sigmoid(-dpo_beta * margin))
    return loss


def make_parl(cfg: PARLConfig, policy: PolicySpec, env: Env, norms: Normalisers
              ) -> tuple[Callable[[jax.Array, Any], PARLState], Callable]:
    """Returns pure ``init(key, pretrained_params)`` and ``iterate(state) -> (state, metrics)``."""
    q_net, v_net = Critic(cfg.q_hidden), Critic(cfg.v_hidden)
    executed = policy.exec_horizon * policy.action_dim

    def q_fn(params, obs, chunk):
        return q_net.apply(params, jnp.concatenate([obs, chunk[:, :policy.exec_horizon].reshape(-1, executed)], -1))

    v_fn = v_net.apply
    group = lambda lr: optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(lr))  # noqa: E731
    actor_opt, critic_opt = group(cfg.policy_lr), group(cfg.critic_lr)
    transitions = cfg.num_envs * cfg.steps_per_iter
    if transitions > cfg.capacity:
        raise InputError(f"an iteration's {transitions} transitions exceed the replay capacity {cfg.capacity}")
    stepwise = policy.kind == "ddpm" and cfg.local_steps == 0  # local ascent moves the chunk off its chain

    def init(key: jax.Array, pretrained: Any) -> PARLState:
        key_q, key_v, key_env, key = jax.random.split(key, 4)
        obs = jnp.zeros((1, policy.obs_dim))
        q_params = q_net.init(key_q, jnp.zeros((1, policy.obs_dim + executed)))
        critic = {"q": q_params, "v": v_net.init(key_v, obs)}
        chunk, chain = jax.eval_shape(lambda: policy.act(pretrained, pretrained, obs, key))  # (1, H, A), (1, C, H, A)
        row = ChosenStep(obs=obs[0], chain=jnp.zeros(chain.shape[1:]), worst=jnp.zeros(chunk.shape[1:]),
                         reward=jnp.float32(0), discount=jnp.float32(0), next_obs=obs[0])
        return PARLState(frozen=pretrained, params={"actor": pretrained, **critic}, q_target=q_params,
                         opt_state={"actor": actor_opt.init(pretrained), "critic": critic_opt.init(critic)},
                         replay=replay.empty(row, cfg.capacity),
                         env_state=jax.vmap(env.reset)(jax.random.split(key_env, cfg.num_envs)), key=key,
                         **no_counts())

    def ascend(q_params, obs, chunks):
        """``local_steps`` steps of a <- clip(a + local_lr * dQ/da) on chunks (k, N, H, A)."""
        grad = jax.grad(lambda c, o: q_fn(q_params, o, c).sum())

        def step(c, _):
            return jnp.clip(c + cfg.local_lr * jax.vmap(grad, in_axes=(0, None))(c, obs), -1.0, 1.0), None

        return jax.lax.scan(step, chunks, None, length=cfg.local_steps)[0]

    def behaviour(state: PARLState):
        """pi_opt as a ``rollout.SampleFn``: the chosen chunks, and as their record (chain, the lowest-Q sample)."""

        def sample(obs, key):
            key_samples, key_pick = jax.random.split(key)
            chunks, chains = jax.vmap(lambda k: policy.act(state.frozen, state.params["actor"], obs, k))(
                jax.random.split(key_samples, cfg.samples))  # (n, N, H, A), (n, N, C, H, A)
            q = jax.vmap(lambda c: q_fn(state.params["q"], obs, c))(chunks)  # (n, N)
            rows = jnp.arange(obs.shape[0])
            worst = chunks[jnp.argmin(q, axis=0), rows]
            if cfg.local_steps:
                top = jax.lax.top_k(q.T, cfg.best)[1].T  # (k, N)
                chunks = ascend(state.params["q"], obs, chunks[top, rows])
                chains = chains[top, rows].at[:, :, -1].set(chunks)
                q = jax.vmap(lambda c: q_fn(state.params["q"], obs, c))(chunks)
            choice = select(q, cfg.best, cfg.temperature, key_pick)
            return chunks[choice, rows], (chains[choice, rows], worst)

        return sample

    def critic_step(buffer: replay.Replay, carry, key):
        params, q_target, opt_state = carry
        batch = replay.sample(buffer, key, cfg.critic_batch)
        critic = {"q": params["q"], "v": params["v"]}
        (_, metrics), grads = jax.value_and_grad(
            lambda c: critic_losses(c["q"], c["v"], q_target, batch, q_fn, v_fn), has_aux=True)(critic)
        updates, opt_state = critic_opt.update(grads, opt_state, critic)
        critic = optax.apply_updates(critic, updates)
        q_target = optax.incremental_update(critic["q"], q_target, cfg.target_tau)
        return ({**params, **critic}, q_target, opt_state), metrics

    def distillation_loss(actor, frozen, batch: ChosenStep, key):
        if stepwise:
            return stepwise_bc_loss(policy, actor, batch.obs, batch.chain, key)
        if policy.kind == "flow":
            return flow_distillation_loss(policy, actor, frozen, batch.obs, batch.chain[:, -1], batch.worst, key,
                                          cfg.dpo_weight, cfg.dpo_beta)
        return policy.bc_loss(actor, batch.chain[:, -1], batch.obs, key)

    def policy_step(frozen, buffer: replay.Replay, carry, key):
        actor, opt_state = carry
        key_batch, key_loss = jax.random.split(key)
        batch = replay.sample(buffer, key_batch, cfg.policy_batch)
        loss, grads = jax.value_and_grad(distillation_loss)(actor, frozen, batch, key_loss)
        updates, opt_state = actor_opt.update(grads, opt_state, actor)
        return (optax.apply_updates(actor, updates), opt_state), loss

    def iterate(state: PARLState) -> tuple[PARLState, dict[str, jax.Array]]:
        key, key_roll, key_critic, key_policy = jax.random.split(state.key, 4)
        env_state, traj = collect(policy, env, norms, state.frozen, state.params["actor"], state.env_state, key_roll,
                                  cfg.steps_per_iter, sample_fn=behaviour(state))
        flat = lambda x: x.reshape((-1,) + x.shape[2:])  # noqa: E731
        chain, worst = traj.chain
        rows = ChosenStep(obs=flat(traj.obs), chain=flat(chain), worst=flat(worst),
                          reward=flat(traj.reward), discount=flat(cfg.gamma * (1.0 - traj.done)),
                          next_obs=flat(traj.final_obs))
        buffer = replay.add(state.replay, rows)
        # the buffer and the frozen params are closed over, not carried: a scan's carry may be copied every step
        (params, q_target, critic_opt_state), critic_metrics = jax.lax.scan(
            functools.partial(critic_step, buffer), (state.params, state.q_target, state.opt_state["critic"]),
            jax.random.split(key_critic, cfg.critic_utd * transitions))
        (actor, actor_opt_state), bc_loss = jax.lax.scan(
            functools.partial(policy_step, state.frozen, buffer), (params["actor"], state.opt_state["actor"]),
            jax.random.split(key_policy, cfg.policy_utd * transitions))
        state = counted(state.replace(params={**params, "actor": actor}, q_target=q_target,
                                      opt_state={"actor": actor_opt_state, "critic": critic_opt_state}, replay=buffer,
                                      env_state=env_state, key=key, iteration=state.iteration + 1), traj)
        metrics = {**jax.tree.map(jnp.mean, critic_metrics), "losses/bc": bc_loss.mean(), **train_metrics(state, traj),
                   "train/q": q_fn(params["q"], rows.obs, rows.chain[:, -1]).mean()}
        return state, metrics

    return init, iterate

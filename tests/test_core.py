"""Core algorithms against independent float64 NumPy references written here."""

import dataclasses
import math

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import sajax  # noqa: F401  (applies the CPU XLA fix first)
from sajax import diffusion, losses, networks, tempo
from sajax.policy import PolicySpec

# ---------------------------------------------------------------- references (plain NumPy, float64)


def ref_accel(chunk, v, horizon):
    out = []
    for i in range(horizon):
        x = min((i + 1) * v - 1.0, len(chunk) - 1)
        lo, hi = math.floor(x), math.ceil(x)
        out.append(chunk[lo] + (x - lo) * (chunk[hi] - chunk[lo]))
    return np.stack(out)


def ref_cosine(K, s=0.008):
    x = np.linspace(0, K + 1, K + 1)
    abar = np.cos(((x / (K + 1)) + s) / (1 + s) * np.pi / 2) ** 2
    abar = abar / abar[0]
    return np.clip(1 - abar[1:] / abar[:-1], 0, 0.999)


def ref_gae(rewards, values, dones, truncs, last_value, final_values, gamma, lam):
    T, N = rewards.shape
    adv = np.zeros((T, N))
    for n in range(N):
        running = 0.0
        for t in reversed(range(T)):
            if dones[t, n]:
                next_v, running = 0.0, 0.0
            elif truncs[t, n]:
                next_v, running = final_values[t, n], 0.0
            else:
                next_v = last_value[n] if t == T - 1 else values[t + 1, n]
            delta = rewards[t, n] + gamma * next_v - values[t, n]
            running = delta + gamma * lam * running
            adv[t, n] = running
    return adv, adv + values


# ---------------------------------------------------------------- accel


@pytest.mark.parametrize("v", [1.0, 2.0, 3.0, 1.5, 2.37])
def test_accel_matches_reference(v):
    chunk = np.random.default_rng(0).normal(size=(40, 3))
    np.testing.assert_allclose(tempo.accel(jnp.asarray(chunk, jnp.float32), v, 16), ref_accel(chunk, v, 16), atol=1e-5)


def test_accel_clamps_at_the_end_of_the_demo():
    chunk = np.arange(10.0)[:, None] * np.ones((1, 2))
    out = np.asarray(tempo.accel(jnp.asarray(chunk, jnp.float32), 3.0, 6))
    np.testing.assert_allclose(out[:, 0], [2, 5, 8, 9, 9, 9])


def test_accel_batched_per_sample_tempo():
    rng = np.random.default_rng(1)
    chunks, tempos = rng.normal(size=(5, 24, 2)), rng.uniform(1, 3, size=5)
    got = tempo.accel(jnp.asarray(chunks, jnp.float32), jnp.asarray(tempos, jnp.float32), 8)
    want = np.stack([ref_accel(c, v, 8) for c, v in zip(chunks, tempos)])
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert jax.vmap(lambda c, v: tempo.accel(c, v, 8))(jnp.asarray(chunks), jnp.asarray(tempos)).shape == (5, 8, 2)


def test_sample_tempo_range_and_validation():
    v = tempo.sample_tempo(jax.random.key(0), (1000,), 3.0)
    assert float(v.min()) >= 1.0 and float(v.max()) <= 3.0 and 1.9 < float(v.mean()) < 2.1
    with pytest.raises(ValueError, match="v_max must be >= 1"):
        tempo.sample_tempo(jax.random.key(0), (2,), 0.5)


# ---------------------------------------------------------------- diffusion


def test_cosine_schedule_values():
    sched = diffusion.cosine_schedule(20)
    betas = ref_cosine(20)
    np.testing.assert_allclose(sched.betas, betas, rtol=1e-5, atol=1e-7)
    abar = np.cumprod(1 - betas)
    abar_prev = np.concatenate([[1.0], abar[:-1]])
    np.testing.assert_allclose(sched.posterior_variance, betas * (1 - abar_prev) / (1 - abar), rtol=1e-4, atol=1e-8)
    np.testing.assert_allclose(sched.mean_coef_x0, betas * np.sqrt(abar_prev) / (1 - abar), rtol=1e-4)


def test_q_sample_and_posterior_recover_x0_direction():
    sched = diffusion.cosine_schedule(20)
    x0 = jnp.full((2, 4, 2), 0.5)
    noise = jnp.zeros_like(x0)
    t = jnp.array([0, 10])
    xt = diffusion.q_sample(sched, x0, t, noise)
    np.testing.assert_allclose(xt[1], np.sqrt(float(sched.alphas_cumprod[10])) * 0.5 * np.ones((4, 2)), rtol=1e-5)
    mean, _ = diffusion.posterior_mean_std(sched, xt, t, noise)  # eps = true noise: x0 is recovered exactly
    abar, abar_prev, beta = (np.asarray(a, np.float64)[10] for a in
                             (sched.alphas_cumprod, sched.alphas_cumprod_prev, sched.betas))
    ref = beta * np.sqrt(abar_prev) / (1 - abar) * 0.5 + (1 - abar_prev) * np.sqrt(1 - beta) / (1 - abar) * float(xt[1, 0, 0])
    np.testing.assert_allclose(mean[1], ref * np.ones((4, 2)), rtol=1e-4)


def test_step_log_prob_of_known_gaussian():
    """A zero denoiser makes the step mean analytic; compare with a float64 Gaussian log-density."""
    sched = diffusion.cosine_schedule(20)
    rng = np.random.default_rng(2)
    x_prev = rng.uniform(-0.5, 0.5, size=(3, 4, 2))
    x_next = x_prev + rng.normal(scale=0.2, size=x_prev.shape)
    t = np.array([0, 4, 9])
    zero = lambda p, x, t_, o: jnp.zeros_like(x)  # noqa: E731
    got = diffusion.step_log_prob(zero, None, sched, jnp.zeros((3, 1)), jnp.asarray(x_prev, jnp.float32),
                                  jnp.asarray(x_next, jnp.float32), jnp.asarray(t), min_std=0.05, exec_horizon=2)
    abar = np.asarray(sched.alphas_cumprod, np.float64)
    abar_prev = np.concatenate([[1.0], abar[:-1]])
    beta = 1 - abar / abar_prev
    want = []
    for b in range(3):
        k = t[b]
        x0 = np.clip(x_prev[b] / np.sqrt(abar[k]), -1, 1)
        mean = beta[k] * np.sqrt(abar_prev[k]) / (1 - abar[k]) * x0 + (1 - abar_prev[k]) * np.sqrt(1 - beta[k]) / (1 - abar[k]) * x_prev[b]
        std = max(np.sqrt(max(beta[k] * (1 - abar_prev[k]) / (1 - abar[k]), 1e-20)), 0.05)
        lp = -0.5 * ((x_next[b] - mean) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
        want.append(np.clip(lp, -5, 2)[:2].mean())
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4)


def test_chain_log_prob_columns_are_the_steps_of_the_chain():
    sched = diffusion.cosine_schedule(20)
    net = networks.MLPDenoiser(action_dim=2, hidden=(32,))
    obs = jnp.ones((4, 3))
    params = net.init(jax.random.key(0), jnp.zeros((4, 4, 2)), jnp.zeros((4,), jnp.int32), obs)
    actions, chain = diffusion.sample_chain(net.apply, params, params, sched, obs, jax.random.key(1),
                                            horizon=4, action_dim=2, finetuned_steps=10)
    assert chain.shape == (4, 11, 4, 2)
    np.testing.assert_array_equal(actions, chain[:, -1])
    assert float(jnp.abs(actions).max()) <= 1.0
    lp = diffusion.chain_log_prob(net.apply, params, sched, obs, chain, min_std=0.05, exec_horizon=2)
    k = 3
    single = diffusion.step_log_prob(net.apply, params, sched, obs, chain[:, k], chain[:, k + 1],
                                     jnp.full((4,), 10 - 1 - k), min_std=0.05, exec_horizon=2)
    np.testing.assert_allclose(lp[:, k], single, rtol=1e-5)


def test_frozen_steps_use_frozen_params():
    """With every step fine-tuned the frozen params are unused; with Kf < K they change the action."""
    sched = diffusion.cosine_schedule(20)
    net = networks.MLPDenoiser(action_dim=2, hidden=(16,))
    obs = jnp.ones((2, 3))
    p1 = net.init(jax.random.key(0), jnp.zeros((2, 4, 2)), jnp.zeros((2,), jnp.int32), obs)
    p2 = net.init(jax.random.key(5), jnp.zeros((2, 4, 2)), jnp.zeros((2,), jnp.int32), obs)
    sample = lambda frozen, kf: diffusion.sample_chain(net.apply, frozen, p1, sched, obs, jax.random.key(1),  # noqa: E731
                                                       horizon=4, action_dim=2, finetuned_steps=kf)[0]
    np.testing.assert_array_equal(sample(p1, 20), sample(p2, 20))
    assert not np.allclose(sample(p1, 10), sample(p2, 10))


def test_deterministic_final_step_adds_no_noise():
    sched = diffusion.cosine_schedule(20)
    zero = lambda p, x, t, o: jnp.zeros_like(x)  # noqa: E731
    run = lambda key: diffusion.sample_chain(zero, None, None, sched, jnp.zeros((1, 1)), key, horizon=2,  # noqa: E731
                                             action_dim=1, finetuned_steps=1, deterministic=True)[1]
    chain = run(jax.random.key(0))
    # the final step adds no noise: its output is exactly the posterior mean of its input
    mean, _ = diffusion.posterior_mean_std(sched, chain[:, 0], jnp.zeros((1,), jnp.int32), jnp.zeros_like(chain[:, 0]))
    np.testing.assert_allclose(chain[:, 1], jnp.clip(mean, -1, 1), rtol=1e-6)


# ---------------------------------------------------------------- GAE


def test_gae_against_python_loop():
    rng = np.random.default_rng(3)
    T, N = 12, 5
    rewards = rng.normal(size=(T, N))
    values = rng.normal(size=(T, N))
    dones = rng.uniform(size=(T, N)) < 0.15
    truncs = (rng.uniform(size=(T, N)) < 0.15) & ~dones
    truncs[4, 0] = dones[4, 0] = True  # termination wins over truncation
    last_value, final_values = rng.normal(size=N), rng.normal(size=(T, N))
    got_adv, got_ret = losses.gae(*(jnp.asarray(a, jnp.float32) for a in (rewards, values, dones, truncs, last_value)),
                                  0.99, 0.95, final_values=jnp.asarray(final_values, jnp.float32))
    want_adv, want_ret = ref_gae(rewards, values, dones, truncs & ~dones, last_value, final_values, 0.99, 0.95)
    np.testing.assert_allclose(got_adv, want_adv, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(got_ret, want_ret, rtol=1e-4, atol=1e-4)


def test_gae_pays_a_faster_success_more():
    """The speed incentive: a sparse reward of 1 on success and gamma per chunk make the return of the first
    chunk gamma^(k-1) for a success in chunk k; without a critic (values 0, lambda 1) the faster episode's is
    larger, and one that never succeeds within the rollout earns what the critic bootstraps (here 0)."""
    T, gamma = 8, 0.99
    rewards, dones = np.zeros((T, 3), np.float32), np.zeros((T, 3), bool)
    for env, chunk in ((0, 2), (1, 5)):  # successes in the 3rd and the 6th chunk; env 2 never succeeds
        rewards[chunk, env], dones[chunk, env] = 1.0, True
    zeros = jnp.zeros((T, 3))
    _, returns = losses.gae(jnp.asarray(rewards), zeros, jnp.asarray(dones), jnp.zeros((T, 3), bool), jnp.zeros(3),
                            gamma, 1.0, final_values=zeros)
    np.testing.assert_allclose(returns[0], [gamma ** 2, gamma ** 5, 0.0], rtol=1e-6)


# ---------------------------------------------------------------- DPPO loss


def test_clip_schedule_endpoints():
    eps = losses.clip_schedule(jnp.arange(10), 10)
    np.testing.assert_allclose([eps[0], eps[-1]], [1e-3, 1e-2], rtol=1e-5)
    assert np.all(np.diff(np.asarray(eps)) > 0)
    np.testing.assert_allclose(losses.clip_schedule(jnp.zeros(1), 1), [1e-3])  # Kf = 1 has no division by zero


def _loss_setup(ratio_shift, advantage_sign):
    """A denoiser that is a single scalar bias b: log-prob is a smooth function of b, so the ratio is set by b."""
    sched = diffusion.cosine_schedule(20)
    denoise = lambda p, x, t, o: jnp.zeros_like(x) + p  # noqa: E731
    B = 8
    rng = np.random.default_rng(4)
    x_prev = jnp.asarray(rng.uniform(-0.3, 0.3, size=(B, 4, 2)), jnp.float32)
    x_next = x_prev * 0.9
    k = jnp.full((B,), 9)
    cfg = losses.DPPOLossConfig(finetuned_steps=10, exec_horizon=2, normalise_advantage=False)
    old = diffusion.step_log_prob(denoise, jnp.float32(0.0), sched, jnp.zeros((B, 1)), x_prev, x_next,
                                  9 - k, min_std=cfg.min_std, exec_horizon=2)
    batch = losses.DenoisingBatch(obs=jnp.zeros((B, 1)), x_prev=x_prev, x_next=x_next, k=k,
                                  old_log_prob=old - ratio_shift, advantage=jnp.full((B,), advantage_sign),
                                  target_return=jnp.zeros((B,)))
    loss = lambda actor: losses.dppo_loss({"actor": actor, "critic": None}, batch, denoise=denoise,  # noqa: E731
                                          value_fn=lambda p, o: jnp.zeros(o.shape[:1]), schedule=sched, cfg=cfg)
    return loss


def test_ppo_gradient_is_zero_outside_the_clip_range():
    # ratio = exp(0.05) > 1 + 0.01 with a positive advantage: the clipped objective is flat
    grad = jax.grad(lambda a: _loss_setup(0.05, 1.0)(a)[0])(jnp.float32(0.0))
    assert float(grad) == 0.0
    _, metrics = _loss_setup(0.05, 1.0)(jnp.float32(0.0))
    assert float(metrics["diag/clipfrac"]) == 1.0


def test_ppo_gradient_sign_inside_the_clip_range():
    loss = _loss_setup(0.0, 1.0)
    grad = float(jax.grad(lambda a: loss(a)[0])(jnp.float32(0.0)))
    assert grad != 0.0
    # a gradient step must raise the ratio (and so the log-prob) of positively-advantaged samples
    step = -1e-3 * np.sign(grad)
    _, m0 = loss(jnp.float32(0.0))
    _, m1 = loss(jnp.float32(step))
    assert float(m1["diag/ratio"]) > float(m0["diag/ratio"])
    neg = _loss_setup(0.0, -1.0)
    assert np.sign(float(jax.grad(lambda a: neg(a)[0])(jnp.float32(0.0)))) == -np.sign(grad)


def test_loss_metrics_keys_and_value_loss():
    loss, metrics = _loss_setup(0.0, 1.0)(jnp.float32(0.0))
    assert set(metrics) >= {"losses/pg", "losses/v", "diag/approx_kl", "diag/clipfrac", "diag/explained_variance"}
    np.testing.assert_allclose(metrics["losses/v"], 0.0)
    np.testing.assert_allclose(metrics["diag/approx_kl"], 0.0, atol=1e-6)


# ---------------------------------------------------------------- networks, vmap, recompilation


@pytest.mark.parametrize("channels,horizon", [((40, 80), 4), ((40, 80), 16), ((64, 128), 16)])
def test_unet_shapes(channels, horizon):
    # shapes only: traced, not run (run eagerly, op by op, each U-Net took ~20 s of the suite on the 2-core CPU)
    net = networks.ConditionalUnet1D(action_dim=7, channels=channels)
    x, t, obs = jnp.zeros((3, horizon, 7)), jnp.zeros((3,), jnp.int32), jnp.zeros((3, 23))
    params = jax.eval_shape(net.init, jax.random.key(0), x, t, obs)
    assert jax.eval_shape(net.apply, params, x, t, obs).shape == (3, horizon, 7)


@pytest.mark.parametrize("kernel,stride,transpose,horizon", [(5, 1, False, 16), (1, 1, False, 8), (4, 1, False, 8),
                                                         (3, 2, False, 16), (3, 2, False, 5), (4, 2, True, 8),
                                                         (4, 2, True, 3)])
def test_conv1d_matches_flax_convolutions(kernel, stride, transpose, horizon):
    """networks.Conv1D (a matmul over stacked windows) gives nn.Conv's / nn.ConvTranspose's results with the same
    parameters: the U-Net's convs, its stride-2 downsampling (padding 1) and its transposed upsampling."""
    x = jax.random.normal(jax.random.key(0), (2, horizon, 6))
    ours = networks.Conv1D(5, kernel, stride=stride, transpose=transpose)
    params = ours.init(jax.random.key(1), x)
    if transpose:
        flax_conv = nn.ConvTranspose(5, (kernel,), strides=(stride,), padding="SAME")
    else:
        flax_conv = nn.Conv(5, (kernel,), strides=(stride,), padding="SAME" if stride == 1 else ((1, 1),))
    expected = flax_conv.apply(params, x)
    np.testing.assert_allclose(ours.apply(params, x), expected, atol=1e-5)
    assert jax.tree.map(jnp.shape, flax_conv.init(jax.random.key(1), x)) == jax.tree.map(jnp.shape, params)


def test_mlp_obs_encoder_feeds_the_obs_through_its_widths():
    """PolicySpec.mlp_obs_dims: the obs passes Dense layers of those widths before the main MLP; () feeds it as is."""
    x, t, obs = jnp.zeros((3, 16, 7)), jnp.zeros((3,), jnp.int32), jnp.ones((3, 23))
    spec = PolicySpec(obs_dim=23, action_dim=7, denoiser="mlp", mlp_hidden=(64,), mlp_obs_dims=(32, 8))
    params = spec.module.init(jax.random.key(0), x, t, obs)["params"]
    assert params["Dense_0"]["kernel"].shape == (23, 32) and params["Dense_1"]["kernel"].shape == (32, 8)
    assert params["Dense_2"]["kernel"].shape == (16 * 7 + 8 + 16, 64)  # x_t, the obs embedding, the time embedding
    assert spec.module.apply({"params": params}, x, t, obs).shape == (3, 16, 7)
    plain = dataclasses.replace(spec, mlp_obs_dims=()).module.init(jax.random.key(0), x, t, obs)["params"]
    assert plain["Dense_0"]["kernel"].shape == (16 * 7 + 23 + 16, 64)


def test_critic_and_vmap_over_seeds():
    critic = networks.Critic()
    params = jax.vmap(lambda k: critic.init(k, jnp.zeros((1, 5))))(jax.random.split(jax.random.key(0), 4))
    out = jax.vmap(critic.apply, in_axes=(0, None))(params, jnp.ones((6, 5)))
    assert out.shape == (4, 6)
    assert not np.allclose(out[0], out[1])


def test_jitted_functions_compile_once():
    @jax.jit
    @chex.assert_max_traces(n=1)
    def f(chunk, v):
        return tempo.accel(chunk, v, 8)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def g(r, v, d, tr, lv, fv):
        return losses.gae(r, v, d, tr, lv, 0.99, 0.95, final_values=fv)

    for i in range(3):
        f(jnp.ones((5, 24, 2)) * i, jnp.full((5,), 1.0 + i))
        g(*(jnp.ones((4, 3)) * i for _ in range(4)), jnp.ones(3), jnp.ones((4, 3)))

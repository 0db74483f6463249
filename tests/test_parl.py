"""The flow-matching policy and PA-RL: float64 NumPy references for the flow loss and sampler, PA-RL's choice among
samples, its critic and distillation losses, and PA-RL runs on a tiny maze that resume as they would have gone on."""

import dataclasses
import os
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tiny_maze import SPEC, tiny_task

import sajax  # noqa: F401
from sajax import cli, diffusion, flow, parl, replay, runconfig
from sajax.errors import InputError


def linear_velocity(params, a, t, obs):
    """v = W a + t * u + obs @ M: a stand-in denoiser, every input used."""
    return a @ params["W"] + (t[:, None, None] * params["u"]) + (obs @ params["M"])[:, None, :]


def test_velocity_error_is_the_squared_distance_to_a_minus_eps():
    rng = np.random.default_rng(0)
    params = {"W": rng.normal(size=(2, 2)), "u": rng.normal(size=2), "M": rng.normal(size=(3, 2))}
    a, eps, obs, tau = rng.normal(size=(5, 4, 2)), rng.normal(size=(5, 4, 2)), rng.normal(size=(5, 3)), rng.uniform(size=5)
    a_tau = tau[:, None, None] * a + (1 - tau[:, None, None]) * eps
    v = a_tau @ params["W"] + tau[:, None, None] * flow.TIME_SCALE * params["u"] + (obs @ params["M"])[:, None, :]
    expected = ((v - (a - eps)) ** 2).mean(axis=(1, 2))
    got = flow.velocity_error(linear_velocity, jax.tree.map(jnp.asarray, params), jnp.asarray(a), jnp.asarray(obs),
                              jnp.asarray(eps), jnp.asarray(tau))
    np.testing.assert_allclose(got, expected, rtol=1e-5)


def test_euler_sampler_runs_tau_from_0_to_1_and_lands_on_the_flow_target():
    """The exact conditional flow to a point, v = (target - a) / (1 - tau), reaches the target in F Euler steps
    (its last step has dtau = 1 - tau) whatever the noise: the sampler's time runs 0 .. 1 - 1/F at TIME_SCALE."""
    target = jnp.asarray([[0.3, -0.7]] * 4)

    def to_target(params, a, t, obs):
        return (target[None] - a) / (1.0 - t / flow.TIME_SCALE)[:, None, None]

    chunk, path = flow.euler_sample(to_target, None, jnp.zeros((6, 1)), jax.random.key(0), horizon=4, action_dim=2,
                                    steps=5)
    assert chunk.shape == (6, 4, 2) and path.shape == (6, 6, 4, 2)
    np.testing.assert_allclose(chunk, np.broadcast_to(target, (6, 4, 2)), atol=1e-5)
    np.testing.assert_allclose(path[:, -1], chunk)
    tau = np.arange(6) / 5  # the straight line from the noise: a_tau = tau * target + (1 - tau) * eps
    np.testing.assert_allclose(path, tau[None, :, None, None] * target + (1 - tau[None, :, None, None]) * path[:, :1],
                               atol=1e-5)


def test_select_draws_from_the_softmax_of_the_best_k():
    q = jnp.asarray([[0.0, 0.5], [0.1, 0.2], [0.3, -1.0], [0.2, 0.0]])  # (n = 4, N = 2)
    assert list(parl.select(q, 3, 0.0, jax.random.key(0))) == [2, 0]  # argmax
    picks = jax.vmap(lambda k: parl.select(q, 2, 0.1, k))(jax.random.split(jax.random.key(1), 20_000))
    # row 0: the best two are 0.3 (index 2) and 0.2 (index 3); row 1: 0.5 (index 0) and 0.2 (index 1)
    for row, (first, second), (q1, q2) in ((0, (2, 3), (0.3, 0.2)), (1, (0, 1), (0.5, 0.2))):
        assert set(np.unique(picks[:, row])) <= {first, second}
        expected = 1.0 / (1.0 + np.exp((q2 - q1) / 0.1))
        assert abs(np.mean(picks[:, row] == first) - expected) < 0.015, (row, np.mean(picks[:, row] == first), expected)


def test_critic_losses_match_the_papers_equations():
    rng = np.random.default_rng(1)
    obs, next_obs, chunk = rng.normal(size=(6, 3)), rng.normal(size=(6, 3)), rng.normal(size=(6, 4, 2))
    reward, discount = rng.uniform(size=6), 0.99 * (rng.uniform(size=6) > 0.3)
    q_fn = lambda p, o, c: o @ p[:3] + c[:, :2].reshape(-1, 4) @ p[3:]  # noqa: E731 (Q sees the executed part)
    v_fn = lambda p, o: o @ p  # noqa: E731
    qp, qt, vp = rng.normal(size=7), rng.normal(size=7), rng.normal(size=3)
    batch = parl.ChosenStep(obs=obs, chain=np.stack([chunk * 0, chunk], 1), worst=chunk, reward=reward,
                            discount=discount, next_obs=next_obs)
    total, metrics = parl.critic_losses(qp, vp, qt, jax.tree.map(jnp.asarray, batch), q_fn, v_fn)
    q = obs @ qp[:3] + chunk[:, :2].reshape(-1, 4) @ qp[3:]
    q_target = obs @ qt[:3] + chunk[:, :2].reshape(-1, 4) @ qt[3:]
    expected_q = np.mean((reward + discount * (next_obs @ vp) - q) ** 2)
    expected_v = np.mean((q_target - obs @ vp) ** 2)
    np.testing.assert_allclose([metrics["losses/q"], metrics["losses/v"], total],
                               [expected_q, expected_v, expected_q + expected_v], rtol=1e-5)


def test_stepwise_bc_is_the_unclipped_gaussian_likelihood_of_the_chain():
    """DDPM distillation: -log N(chain[k+1] | mu(chain[k]), max(sigma_t, min_std)^2) over the whole chunk, at t =
    Kf-1-k, with k drawn per row; checked against DDPM's posterior computed here in numpy."""
    spec = dataclasses.replace(SPEC, denoising_steps=6, finetuned_steps=3, min_std=0.1)
    sched = diffusion.cosine_schedule(6)
    policy = types.SimpleNamespace(denoise=lambda p, x, t, o: p * x, schedule=sched, min_std=0.1, horizon=spec.horizon)
    rng = np.random.default_rng(2)
    obs, chain = rng.normal(size=(5, 2)), rng.normal(size=(5, 4, spec.horizon, 2)) * 0.5
    key = jax.random.key(3)
    got = parl.stepwise_bc_loss(policy, 0.3, jnp.asarray(obs), jnp.asarray(chain), key)
    k = np.asarray(jax.random.randint(key, (5,), 0, 3))
    t = 2 - k
    abar, abar_prev, beta = (np.asarray(x)[t][:, None, None] for x in (sched.alphas_cumprod, sched.alphas_cumprod_prev,
                                                                       sched.betas))
    x_t, x_next = chain[np.arange(5), k], chain[np.arange(5), k + 1]
    x0 = np.clip((x_t - np.sqrt(1 - abar) * 0.3 * x_t) / np.sqrt(abar), -1, 1)
    mean = beta * np.sqrt(abar_prev) / (1 - abar) * x0 + (1 - abar_prev) * np.sqrt(1 - beta) / (1 - abar) * x_t
    std = np.maximum(np.sqrt(np.clip(beta * (1 - abar_prev) / (1 - abar), 1e-20, None)), 0.1)
    log_prob = -0.5 * ((x_next - mean) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
    np.testing.assert_allclose(got, -log_prob.mean(), rtol=1e-5)


def test_flow_distillation_adds_the_dpo_term():
    rng = np.random.default_rng(4)
    params = {"W": jnp.asarray(rng.normal(size=(2, 2))), "u": jnp.asarray(rng.normal(size=2)),
              "M": jnp.asarray(rng.normal(size=(3, 2)))}
    policy = types.SimpleNamespace(denoise=linear_velocity)
    obs, chosen, worst = (jnp.asarray(rng.normal(size=s)) for s in ((5, 3), (5, 4, 2), (5, 4, 2)))
    key = jax.random.key(5)
    plain = parl.flow_distillation_loss(policy, params, params, obs, chosen, worst, key, 0.0, 1.0)
    key_tau, key_noise = jax.random.split(key)
    tau, noise = jax.random.uniform(key_tau, (5,)), jax.random.normal(key_noise, chosen.shape)
    error = lambda p, a: flow.velocity_error(linear_velocity, p, a, obs, noise, tau)  # noqa: E731
    np.testing.assert_allclose(plain, error(params, chosen).mean(), rtol=1e-5)
    # against itself the margin is 0: the DPO term adds alpha * log 2
    same = parl.flow_distillation_loss(policy, params, params, obs, chosen, worst, key, 0.1, 1.0)
    np.testing.assert_allclose(same, plain + 0.1 * np.log(2.0), rtol=1e-5)
    reference = jax.tree.map(lambda x: 0.9 * x, params)
    margin = (error(params, chosen) - error(reference, chosen)) - (error(params, worst) - error(reference, worst))
    dpo = parl.flow_distillation_loss(policy, params, reference, obs, chosen, worst, key, 0.1, 2.0)
    np.testing.assert_allclose(dpo, plain + 0.1 * np.mean(np.logaddexp(0.0, 2.0 * np.asarray(margin))), rtol=1e-5)


def test_replay_buffer_wraps_around():
    buffer = replay.empty({"x": jnp.zeros(2), "n": jnp.int32(0)}, 5)
    for start in (0, 3):
        buffer = replay.add(buffer, {"x": jnp.ones((3, 2)) * jnp.arange(start, start + 3)[:, None],
                                     "n": jnp.arange(start, start + 3)})
    assert int(buffer.size) == 5 and int(buffer.pointer) == 1
    assert list(buffer.rows["n"]) == [5, 1, 2, 3, 4]  # row 5 overwrote the oldest, row 0
    assert set(np.asarray(replay.sample(buffer, jax.random.key(0), 64)["n"])) == {1, 2, 3, 4, 5}


def test_flow_with_dppo_and_bad_parl_sizes_are_refused():
    with pytest.raises(InputError, match="--policy flow needs --algo parl"):
        runconfig.resolve(tiny_task(), runconfig.Args(policy="flow"))
    with pytest.raises(InputError, match="best k of n"):
        parl.PARLConfig(samples=3, best=4)


TINY_PARL = parl.PARLConfig(num_envs=8, steps_per_iter=4, q_hidden=(32, 32), v_hidden=(32, 32), critic_batch=32,
                            policy_batch=32, critic_utd=2, capacity=256, policy_lr=1e-4, dpo_weight=0.05)
ARGV = ["--algo", "parl", "--method", "speedaug", "noaccel", "--seeds", "1", "--eval-every", "1", "--eval-episodes",
        "16", "--demos", "4", "--no-progress"]


@pytest.fixture(scope="module")
def parl_runs(tmp_path_factory):
    """Tiny maze PA-RL runs: DDPM for 3 iterations whole and as 1 + a resume to 3; a flow policy for 2."""
    root = tmp_path_factory.mktemp("parl")
    task = dataclasses.replace(tiny_task(), parl=TINY_PARL)
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(root)  # the demos go to runs/demos there
        whole = cli.main(task, ARGV + ["--iterations", "3", "--out", str(root / "whole")])
        cli.main(task, ARGV + ["--iterations", "1", "--out", str(root / "cut")])
        resumed = cli.main(task, ["--resume", str(root / "cut"), "--iterations", "3"])
        flow_run = cli.main(task, ARGV + ["--policy", "flow", "--iterations", "2", "--out", str(root / "flow")])
    return root, whole, resumed, flow_run


def curves(results):
    return {m: [r["curve"] for r in runs] for m, runs in results["runs"].items()}


@pytest.mark.slow
def test_a_parl_run_resumes_as_it_would_have_gone_on(parl_runs):
    root, whole, resumed, _ = parl_runs
    assert curves(resumed) == curves(whole)
    assert [p["iteration"] for p in whole["runs"]["speedaug"][0]["curve"]] == [0, 1, 2, 3]
    config = runconfig.RunConfig.load(str(root / "whole"))
    assert config.algo == "parl" and config.parl == TINY_PARL and config.policy.kind == "ddpm"
    assert os.path.isdir(root / "whole" / "checkpoints" / "parl")
    header = open(root / "whole" / "log.csv").readline().strip().split(",")
    rows = [dict(zip(header, line.strip().split(","))) for line in open(root / "whole" / "log.csv").readlines()[1:]]
    assert all(np.isfinite(float(r["losses/bc"])) and np.isfinite(float(r["losses/q"])) for r in rows if r["losses/q"])


@pytest.mark.slow
def test_a_flow_policy_pretrains_and_fine_tunes_with_parl(parl_runs):
    root, whole, _, flow_run = parl_runs
    config = runconfig.RunConfig.load(str(root / "flow"))
    assert config.policy.kind == "flow" and config.algo == "parl"
    for method in ("speedaug", "noaccel"):
        curve = flow_run["runs"][method][0]["curve"]
        assert [p["iteration"] for p in curve] == [0, 1, 2] and all(0.0 <= p["success_rate"] <= 1.0 for p in curve)
    assert curves(flow_run) != curves(whole)

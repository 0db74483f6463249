"""DemoSpeedup's entropy and segmentation, SpeedTuning's k-step targets and DQN iteration."""

import jax
import jax.numpy as jnp
import numpy as np

import sajax  # noqa: F401
from envs import maze
from sajax import data
from sajax.baselines import demospeedup, speedtuning
from sajax.policy import PolicySpec
from sajax.rollout import Transition


def test_kde_entropy_tracks_the_gaussian_entropy():
    rng = np.random.default_rng(0)
    for sigma in (0.05, 0.3):
        x = jnp.asarray(rng.normal(scale=sigma, size=(400, 2)), jnp.float32)
        exact = 0.5 * 2 * np.log(2 * np.pi * np.e * sigma**2)
        assert abs(float(demospeedup.kde_entropy(x)) - exact) < 0.35
    assert demospeedup.kde_entropy(jnp.asarray(rng.normal(scale=0.05, size=(64, 2)))) < \
        demospeedup.kde_entropy(jnp.asarray(rng.normal(scale=0.3, size=(64, 2))))


def test_segments_get_precise_and_casual_tempos():
    cfg = demospeedup.DemoSpeedupConfig(min_cluster_size=3, entropy_threshold=1.0, v_low=2.0, v_high=3.0)
    entropy = np.concatenate([np.full(10, -1.0), np.full(10, 3.0)]) + np.random.default_rng(1).normal(0, 0.05, 20)
    tempo = demospeedup.segment_tempos(entropy, cfg)
    np.testing.assert_array_equal(tempo, [2.0] * 10 + [3.0] * 10)


def ref_k_step(reward, done, trunc, final_obs, k, gamma):
    T, N = reward.shape
    ret, disc, nxt = np.zeros((T, N)), np.zeros((T, N)), np.zeros(final_obs.shape)
    for n in range(N):
        for t in range(T):
            total = 0.0
            for j in range(k):
                i = t + j
                total += gamma**j * reward[i, n]
                if done[i, n] or trunc[i, n] or j == k - 1 or i == T - 1:
                    disc[t, n] = 0.0 if done[i, n] else gamma ** (j + 1)
                    nxt[t, n] = final_obs[i, n]
                    break
            ret[t, n] = total
    return ret, disc, nxt


def test_k_step_targets_against_a_loop():
    rng = np.random.default_rng(2)
    T, N, k = 7, 4, 3
    reward = rng.uniform(size=(T, N)).astype(np.float32)
    done = rng.uniform(size=(T, N)) < 0.2
    trunc = (rng.uniform(size=(T, N)) < 0.2) & ~done
    final_obs = rng.normal(size=(T, N, 2)).astype(np.float32)
    zeros = jnp.zeros((T, N))
    traj = Transition(obs=jnp.zeros((T, N, 2)), chain=jnp.zeros((T, N, 1)), reward=jnp.asarray(reward),
                      done=jnp.asarray(done), truncated=jnp.asarray(trunc), final_obs=jnp.asarray(final_obs),
                      env_steps=zeros, episode_length=zeros, diverged=zeros.astype(bool), tempo=zeros,
                      final_metrics={})
    got = speedtuning.k_step_targets(traj, k, 0.9)
    want = ref_k_step(reward, done, trunc, final_obs, k, 0.9)
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, w, rtol=1e-5, atol=1e-6)


def test_speedtuning_iteration_learns_without_nan():
    spec = PolicySpec(obs_dim=2, action_dim=2, horizon=6, exec_horizon=2, denoiser="mlp", mlp_hidden=(32,))
    ds = data.ChunkDataset.from_demos(maze.make_demos(3, progress=False))
    cfg = speedtuning.SpeedTuningConfig(num_envs=8, steps_per_iter=4, updates_per_iter=5, batch_size=16,
                                        capacity=256, hidden=(32, 32), bins=11)
    init, iterate, greedy = speedtuning.make_speedtuning(cfg, spec, maze.Maze(), ds.normalisers)
    state = init(jax.random.key(0), spec.init(jax.random.key(1)))
    step = jax.jit(iterate)
    for _ in range(3):
        state, metrics = step(state)
    assert np.isfinite(float(metrics["losses/q"]))
    assert int(state.replay.size) == 3 * 8 * 4 and int(state.env_steps) > 0
    tempo = greedy(state.params)(jnp.zeros((5, 2)), jax.random.key(0))
    assert set(np.asarray(tempo).tolist()) <= set(cfg.tempos)


def test_all_baselines_run_through_the_pipeline(tmp_path, monkeypatch):
    import dataclasses
    import json

    from sajax import dppo, experiment, pipeline, pretrain, runconfig

    monkeypatch.chdir(tmp_path)
    small = PolicySpec(obs_dim=2, action_dim=2, horizon=4, exec_horizon=2, denoiser="mlp", mlp_hidden=(32, 32))
    task = dataclasses.replace(
        experiment.load("maze"), policy=small, pretrain=pretrain.PretrainConfig(steps=100, steps_per_call=50, batch_size=32),
        dppo=dppo.DPPOConfig(num_envs=8, steps_per_iter=4, minibatch_size=64, epochs=1),
        demospeedup=demospeedup.DemoSpeedupConfig(samples=8),
        speedtuning=speedtuning.SpeedTuningConfig(num_envs=8, steps_per_iter=4, updates_per_iter=4, batch_size=32,
                                                  capacity=512, hidden=(32,), bins=11))
    args = runconfig.Args(method=("noaccel", "demospeedup", "speedtuning"), seeds=1, iterations=2, eval_every=1,
                         eval_episodes=8, demos=4, out=str(tmp_path / "out"), progress=False)
    results = pipeline.run(task, runconfig.resolve(task, args))
    assert set(results["runs"]) == {"noaccel", "demospeedup", "speedtuning"}
    assert 0.0 <= results["demospeedup"]["0"]["precise_fraction"] <= 1.0
    for method in results["runs"]:
        assert [p["iteration"] for p in results["runs"][method][0]["curve"]] == [0, 1, 2]
    saved = json.load(open(tmp_path / "out" / "results.json"))
    assert saved["runs"]["speedtuning"][0]["final"]["env_steps"] > 0

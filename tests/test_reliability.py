"""Resumable runs, the physics divergence guard, determinism."""

import csv
import dataclasses
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import ROOT, BreaksPastX
from tiny_maze import SPEC, tiny_task

import sajax  # noqa: F401
from envs import core, maze
from sajax import cli, data, dppo, experiment, pipeline, pretrain, runconfig
from sajax.checkpoint import Checkpointer
from sajax.errors import InputError
from sajax.policy import PolicySpec


def at(env, x, y):
    p = jnp.asarray([x, y], jnp.float32)
    return env.reset(jax.random.key(0)).replace(physics=p, obs=p)


def test_nan_physics_is_cut_and_reset_not_passed_on():
    env = BreaksPastX()
    state, outcome = jax.jit(lambda s, a: core.step_chunk(env, s, a))(at(env, 0.8, 0.5),
                                                                       jnp.asarray([[0.9, 0.5], [1.2, 0.5]]))
    assert bool(outcome.diverged) and bool(outcome.truncated) and not bool(outcome.done)
    np.testing.assert_allclose(outcome.final_obs, [0.9, 0.5])  # the last finite state
    assert float(outcome.reward) == 0.0 and int(state.steps) == 0  # reset
    assert np.isfinite(np.asarray(state.obs)).all()


def test_diverged_envs_are_counted_and_the_update_stays_finite():
    env = BreaksPastX()
    demos = maze.make_demos(3, progress=False)
    ds = data.ChunkDataset.from_demos(demos)
    cfg = dppo.DPPOConfig(num_envs=8, steps_per_iter=4, minibatch_size=64, epochs=1)
    init, iterate = dppo.make_finetune(cfg, SPEC, env, ds.normalisers)
    state = init(jax.random.key(0), SPEC.init(jax.random.key(1)))
    step = jax.jit(iterate)
    for _ in range(3):
        state, metrics = step(state)
    assert all(np.isfinite(float(v)) for v in metrics.values())
    assert np.isfinite(np.asarray(jax.tree.leaves(state.params)[0])).all()
    # untrained policies wander; force a divergence to be sure the counter moves
    forced = state.env_state.replace(physics=state.env_state.physics.at[:, 0].set(0.99),
                                     obs=state.env_state.obs.at[:, 0].set(0.99))
    state, _ = step(state.replace(env_state=forced))
    assert int(state.diverged_chunks) > 0


def test_pretraining_resumes_bitwise(tmp_path):
    ds = data.ChunkDataset.from_demos(maze.make_demos(3, progress=False))
    cfg = pretrain.PretrainConfig(steps=40, steps_per_call=20, batch_size=16)
    keys, lo, hi = jax.random.split(jax.random.key(0), 2), jnp.ones(2), jnp.asarray([1.0, 3.0])
    full, _ = pretrain.pretrain(cfg, SPEC, ds, keys, lo, hi, progress=False,
                                checkpointer=Checkpointer(str(tmp_path / "a")), checkpoint_every_s=0)
    # a crash after the first call: keep only that checkpoint, then resume
    shutil.copytree(tmp_path / "a" / "1", tmp_path / "b" / "1")  # checkpoints are numbered by jitted call
    resumed, log = pretrain.pretrain(cfg, SPEC, ds, keys, lo, hi, progress=False,
                                     checkpointer=Checkpointer(str(tmp_path / "b")))
    assert [row["step"] for row in log] == [20, 40]
    for a, b in zip(jax.tree.leaves(full.ema_params), jax.tree.leaves(resumed.ema_params)):
        np.testing.assert_array_equal(a, b)


def test_pretraining_saves_on_its_interval_and_after_the_last_call(tmp_path):
    ds = data.ChunkDataset.from_demos(maze.make_demos(3, progress=False))
    cfg = pretrain.PretrainConfig(steps=60, steps_per_call=20, batch_size=16)
    keys, ones = jax.random.split(jax.random.key(0), 2), jnp.ones(2)
    for every_s, saved in ((3600, ["3"]), (0, ["2", "3"])):  # the manager keeps the latest two
        out = tmp_path / str(every_s)
        pretrain.pretrain(cfg, SPEC, ds, keys, ones, ones, progress=False, checkpointer=Checkpointer(str(out)),
                          checkpoint_every_s=every_s)
        assert sorted(os.listdir(out)) == saved


# every flag a resumed run must keep without being told: the evaluation interval is not the default's
TINY_ARGV = ["--method", "speedaug", "noaccel", "--seeds", "1", "--iterations", "4", "--eval-every", "2",
             "--eval-episodes", "16", "--demos", "4", "--no-progress"]


def killed_run(out, delay_s: float) -> int:
    """Runs the tiny experiment's command line in a child process and SIGKILLs it ``delay_s`` after its
    iteration-2 checkpoint appears (or lets it finish first); the child's exit status."""
    child = subprocess.Popen([sys.executable, os.path.join(ROOT, "tests", "tiny_maze.py"), *TINY_ARGV, "--out", str(out)],
                             cwd=out.parent, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not (out / "checkpoints" / "dppo" / "2").exists() and child.poll() is None:
        time.sleep(0.02)
    time.sleep(delay_s)
    child.send_signal(signal.SIGKILL)
    return child.wait()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("resume")
    cwd = os.getcwd()
    os.chdir(root)
    try:
        task = tiny_task()
        whole = cli.main(task, TINY_ARGV + ["--out", str(root / "whole")])
        delay_s = random.uniform(0.0, 1.0)  # a random point of the last iterations (or after the end)
        status = killed_run(root / "killed", delay_s)
        assert status in (0, -signal.SIGKILL), status
        # as if killed after the pre-trained policies' evaluation: only the iteration-0 checkpoint is left
        shutil.copytree(root / "killed", root / "killed0")
        for step in os.listdir(root / "killed0" / "checkpoints" / "dppo"):
            if step != "0":
                shutil.rmtree(root / "killed0" / "checkpoints" / "dppo" / step)
        resumed = cli.main(task, ["--resume", str(root / "killed")])  # no other flag
        # a run continues under its config.json, whatever its experiment file says meanwhile (here fine-tuning's
        # learning rate, which would change every curve point after iteration 0)
        edited = dataclasses.replace(task, dppo=dataclasses.replace(task.dppo, actor_lr=10 * task.dppo.actor_lr))
        resumed_from_0 = cli.main(edited, ["--resume", str(root / "killed0")])
    finally:
        os.chdir(cwd)
    return root, whole, resumed, resumed_from_0, f"killed {delay_s:.2f} s after its iteration-2 checkpoint"


def log_rows(log_path):
    return list(csv.DictReader(open(log_path)))


def without_wall_clock(rows):
    return [{k: v for k, v in row.items() if k != "finetune_s"} for row in rows]


def curves(results):
    return {m: [r["curve"] for r in runs] for m, runs in results["runs"].items()}


@pytest.mark.slow
def test_interrupted_and_resumed_run_matches_the_uninterrupted_one(runs):
    """Killed at a random point and resumed with no other flag, or resumed from its iteration-0 checkpoint: the
    curves and log.csv are the uninterrupted run's. (Each resumed run also repeats the uninterrupted one's
    pre-training and iterations in another process, from the same seed: same seed, same results.)"""
    root, whole, resumed, resumed_from_0, when = runs
    for out, results in (("killed", resumed), ("killed0", resumed_from_0)):
        assert curves(results) == curves(whole), (out, when)
        rows = log_rows(root / out / "log.csv")
        assert without_wall_clock(rows) == without_wall_clock(log_rows(root / "whole" / "log.csv")), (out, when)
        # the wall clock adds up over the kill and resume: it never goes back
        clock = [float(row["finetune_s"]) for row in rows if row["method"] == "speedaug"]
        assert clock == sorted(clock) and clock[0] > 0, (out, clock)


@pytest.mark.slow
def test_a_used_output_directory_is_not_overwritten(runs):
    root = runs[0]
    with pytest.raises(InputError, match="--resume"):
        task = tiny_task()
        pipeline.run(task, runconfig.resolve(task, runconfig.Args(seeds=1, iterations=2, out=str(root / "whole"),
                                                                  progress=False)))


def test_resume_keeps_the_saved_loop_lengths_unless_given(tmp_path):
    task = tiny_task()
    runconfig.resolve(task, runconfig.Args(iterations=7, eval_every=5, out=str(tmp_path))).save()
    saved = runconfig.resumed(runconfig.Args(resume=str(tmp_path)))
    assert (saved.iterations, saved.eval_every, saved.out) == (7, 5, str(tmp_path))
    given = runconfig.resumed(runconfig.Args(resume=str(tmp_path), iterations=9, eval_every=3, progress=False))
    assert (given.iterations, given.eval_every, given.progress) == (9, 3, False)


def test_resume_refuses_flags_it_would_ignore(tmp_path):
    runconfig.resolve(tiny_task(), runconfig.Args(out=str(tmp_path))).save()
    with pytest.raises(SystemExit, match=r"--vmax, --seeds cannot change"):
        cli.main(tiny_task(), ["--resume", str(tmp_path), "--seeds", "4", "--vmax", "2"])


def test_resume_with_another_task_is_refused(tmp_path):
    runconfig.resolve(tiny_task(), runconfig.Args(out=str(tmp_path))).save()
    with pytest.raises(SystemExit, match="is a maze run"):
        cli.main(experiment.load("lift"), ["--resume", str(tmp_path)])


def test_cli_reports_bad_input_in_one_line(tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(tiny_task(), ["--vmax", "0.5", "--out", str(tmp_path / "x")])
    message = str(exit_info.value.code)
    assert message.startswith("error: --vmax must be >= 1") and "\n" not in message


def test_resume_of_a_non_run_directory_is_refused(tmp_path):
    with pytest.raises(SystemExit, match="not a sajax run directory"):
        cli.main(tiny_task(), ["--resume", str(tmp_path)])


def test_demo_dimensions_must_match_the_env(tmp_path):
    path = str(tmp_path / "wrong.hdf5")
    demos = [{"obs": np.zeros((4, 3), np.float32), "actions": np.zeros((4, 2), np.float32)}]
    data.save_demos(path, demos, ("robot_pos",), (3,))
    task = tiny_task()
    with pytest.raises(data.DemoFileError, match="obs dim 3 .* env has 2"):
        experiment.load_or_make_demos(task, task.make_env(), demo_file=path)


def test_a_crash_while_writing_keeps_the_previous_file(tmp_path):
    from sajax import io

    path = str(tmp_path / "results.json")
    io.write_json(path, {"complete": True})
    with pytest.raises(RuntimeError), io.atomic_path(path) as tmp:
        open(tmp, "w").write('{"half": ')
        raise RuntimeError("killed mid-write")
    assert json.load(open(path)) == {"complete": True}
    assert os.listdir(tmp_path) == ["results.json"]  # no temporary file left behind


@pytest.mark.parametrize("kwargs,message", [
    ({"horizon": 4, "exec_horizon": 6}, "exec_horizon must be in"),
    ({"finetuned_steps": 30}, "finetuned_steps must be in"),
    ({"denoiser": "transformer"}, "denoiser must be"),
    ({"horizon": 5, "exec_horizon": 2, "denoiser": "unet"}, "divisible"),
])
def test_policy_settings_are_validated(kwargs, message):
    with pytest.raises(InputError, match=message):
        PolicySpec(obs_dim=2, action_dim=2, **kwargs)


def test_unknown_method_and_bad_tempo_are_refused():
    with pytest.raises(InputError, match="unknown method"):
        pretrain.tempo_range("fast")
    with pytest.raises(InputError, match="accel needs v >= 1"):
        pretrain.tempo_range("accel", v=0.5)

"""A tiny maze experiment end to end: demos -> pre-training -> DPPO -> evaluation -> result files."""

import dataclasses
import json
import os

import pytest
from conftest import maze_task

import sajax  # noqa: F401
from envs import maze
from sajax import pipeline


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("maze")
    cwd = os.getcwd()
    os.chdir(root)  # the default demo file goes under ./runs/demos
    try:
        # Wide demo clearance: the pre-trained policy already succeeds, so 8 iterations show the speed-up alone
        # (at the default 0.08 the first iterations go to fixing clipped corners).
        wide = dataclasses.replace(maze.default_config(), demo_clearance=0.25)
        task = dataclasses.replace(maze_task(), make_env=lambda: maze.Maze(wide),
                                   make_demos=lambda num, seed: maze.make_demos(num, seed, wide))
        # no --iterations: the task's default number runs (and config.json saves it)
        task = dataclasses.replace(task, pretrain=dataclasses.replace(task.pretrain, steps=1500), iterations=8)
        args = pipeline.Args(method=("noaccel",), seeds=1, eval_every=4, eval_episodes=100, demos=40,
                             out=str(root / "out"), progress=False)
        results = pipeline.run(task, args)
    finally:
        os.chdir(cwd)
    return root, results


@pytest.mark.slow
def test_outputs_are_written(tiny_run):
    root, results = tiny_run
    for name in ("results.json", "log.csv", "curves.png", "summary.md", "config.json"):
        assert os.path.getsize(root / "out" / name) > 0
    assert json.load(open(root / "out" / "results.json"))["runs"]["noaccel"][0]["seed"] == 0
    assert os.path.exists(root / "runs" / "demos" / "maze.hdf5")
    curve = results["runs"]["noaccel"][0]["curve"]
    assert [p["iteration"] for p in curve] == [0, 4, 8]
    assert json.load(open(root / "out" / "config.json"))["args"]["iterations"] == 8
    assert curve[-1]["env_steps"] > curve[1]["env_steps"] > 0
    timings = results["timings"]
    assert timings["dppo/pretrain_s"] > 0 and timings["dppo/finetune_s"] > 0
    assert f"dppo/finetune {timings['dppo/finetune_s']:.0f} s" in open(root / "out" / "summary.md").read()


@pytest.mark.slow
def test_fine_tuning_makes_the_policy_faster(tiny_run):
    _, results = tiny_run
    curve = results["runs"]["noaccel"][0]["curve"]
    start, end = curve[0], curve[-1]
    assert start["success_rate"] >= 0.9, "the pre-trained policy should already solve the maze"
    assert end["success_rate"] >= start["success_rate"] - 0.05
    assert end["execution_time"] < start["execution_time"] - 0.5


def test_bad_arguments_fail_early():
    with pytest.raises(ValueError, match="--vmax must be >= 1"):
        pipeline.Args(vmax=0.5).validate()
    with pytest.raises(ValueError, match="--iterations and --eval-every must be >= 1"):
        pipeline.Args(iterations=0).validate()
    with pytest.raises(ValueError, match="give each method once"):
        pipeline.Args(method=("speedaug", "speedaug")).validate()


def test_minibatch_larger_than_an_iteration_is_rejected():
    task = maze_task()
    cfg = dataclasses.replace(task.dppo, num_envs=2, steps_per_iter=2)
    with pytest.raises(ValueError, match="minibatch_size"):
        cfg.minibatches(task.policy.finetuned_steps)

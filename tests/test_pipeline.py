"""A tiny maze experiment end to end: demos -> pre-training -> DPPO -> evaluation -> result files."""

import dataclasses
import json
import os

import h5py
import numpy as np
import pytest

import sajax  # noqa: F401
from envs import maze
from sajax import cli, data, experiment, pipeline, runconfig
from sajax.errors import InputError
from sajax.experiment import env_settings


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("maze")
    cwd = os.getcwd()
    os.chdir(root)  # the default demo file goes under ./runs/demos
    try:
        # Wide demo clearance: the pre-trained policy already succeeds, so the iterations show the speed-up alone
        # (at the default 0.08 the first iterations go to fixing clipped corners).
        wide = dataclasses.replace(maze.default_config(), demo_clearance=0.25)
        task = dataclasses.replace(experiment.load("maze"), make_env=lambda: maze.Maze(wide),
                                   make_demos=lambda env, num, seed, progress: maze.make_demos(num, seed, env.cfg, progress=progress))
        # no --iterations: the task's default number runs (and config.json saves it)
        task = dataclasses.replace(task, pretrain=dataclasses.replace(task.pretrain, steps=1500), iterations=24)
        args = runconfig.Args(method=("noaccel",), seeds=1, eval_every=12, eval_episodes=100, demos=40,
                             out=str(root / "out"), progress=False)
        results = pipeline.run(task, runconfig.resolve(task, args))
    finally:
        os.chdir(cwd)
    return root, results


@pytest.mark.slow
def test_outputs_are_written(tiny_run):
    root, results = tiny_run
    for name in ("results.json", "log.csv", "curves.png", "summary.md", "config.json"):
        assert os.path.getsize(root / "out" / name) > 0
    assert json.load(open(root / "out" / "results.json"))["runs"]["noaccel"][0]["seed"] == 0
    assert list((root / "runs" / "demos").glob("maze_*.hdf5"))
    curve = results["runs"]["noaccel"][0]["curve"]
    assert [p["iteration"] for p in curve] == [0, 12, 24]
    assert json.load(open(root / "out" / "config.json"))["iterations"] == 24
    assert curve[-1]["env_steps"] > curve[1]["env_steps"] > 0
    timings = results["timings"]
    assert timings["dppo/pretrain_s"] > 0 and timings["dppo/finetune_s"] > 0 and timings["demos_s"] > 0
    assert timings["total_s"] > timings["demos_s"] + timings["dppo/pretrain_s"] + timings["dppo/finetune_s"]
    assert f"dppo/finetune {timings['dppo/finetune_s']:.0f} s" in open(root / "out" / "summary.md").read()


@pytest.mark.slow
def test_fine_tuning_makes_the_policy_faster(tiny_run):
    """24 No-Accel iterations take 1 step or more off the pre-trained 28. Measured on an AMD EPYC, 4 seeds
    (lanes) of this run: 28.3 -> 24.0, 28.1 -> 25.6, 28.3 -> 25.3, 27.9 -> 24.4, none faster after 8 iterations
    (the critic is still learning). Another CPU's floats take another path through these few updates, as another
    seed does, so the margin is set against the spread over seeds, not one seed's number."""
    _, results = tiny_run
    curve = results["runs"]["noaccel"][0]["curve"]
    start, end = curve[0], curve[-1]
    assert start["success_rate"] >= 0.9, "the pre-trained policy should already solve the maze"
    assert end["success_rate"] >= start["success_rate"] - 0.05
    assert end["execution_time"] < start["execution_time"] - 1.0, curve


def test_bad_arguments_fail_early():
    with pytest.raises(ValueError, match="--vmax must be >= 1"):
        runconfig.Args(vmax=0.5).validate()
    with pytest.raises(ValueError, match="--iterations and --eval-every must be >= 1"):
        runconfig.Args(iterations=0).validate()
    with pytest.raises(ValueError, match="give each method once"):
        runconfig.Args(method=("speedaug", "speedaug")).validate()
    with pytest.raises(ValueError, match="--actor-lr must be > 0"):
        runconfig.Args(actor_lr=0.0).validate()


def test_demos_only_makes_the_demo_file_and_stops(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    made = cli.main(experiment.load("maze"), ["--demos-only", "--demos", "6", "--out", "out", "--no-progress"])
    fingerprint = experiment.demo_fingerprint(experiment.load("maze"), experiment.load("maze").make_env())
    assert made == {"demo_file": os.path.join("runs", "demos", f"maze_{fingerprint}.hdf5"), "demos": 6}
    assert len(data.load_demos(made["demo_file"], experiment.load("maze").obs_keys)) == 6
    assert not os.path.exists("out")  # no run started


@pytest.mark.parametrize("name", ["maze", "lift", "can", "square", "kitchen"])
def test_every_experiment_task_fits_its_env(name):
    """Each experiments/<task>_dppo.py's Task agrees with its env: the policy's and the demo file's sizes, and an
    iteration holds a minibatch. What the Lift and Can runs share with Square's end-to-end smoke test is the
    pipeline; this is the part of them that is their own (Lift's end-to-end run: make smoke)."""
    task = experiment.load(name)
    env = task.make_env()
    assert (task.policy.obs_dim, task.policy.action_dim) == (env.observation_size, env.action_size)
    assert sum(task.obs_splits) == env.observation_size and len(task.obs_splits) == len(task.obs_keys)
    assert task.dppo.minibatches(task.policy.finetuned_steps) >= 1
    assert task.iterations >= 1 and all(0 < success <= 1 and speedup >= 1 for success, speedup in task.goals)


def test_minibatch_larger_than_an_iteration_is_rejected():
    task = experiment.load("maze")
    cfg = dataclasses.replace(task.dppo, num_envs=2, steps_per_iter=2)
    with pytest.raises(ValueError, match="minibatch_size"):
        cfg.minibatches(task.policy.finetuned_steps)


def test_physics_options_change_the_env_and_its_demos(tmp_path, monkeypatch):
    """--timestep / --max-contact-points rebuild a robot task's env; missing demos are made in that env and go
    to their own file: the file name carries a fingerprint of the env's config, so demos of another timestep
    (another physics' motions) or scene are never picked up, while the contact cap (exact) shares them."""
    lift_task = experiment.load("lift")
    assert experiment.with_physics(lift_task) is lift_task
    seen = []

    def fake_demos(env, num, seed, progress):  # records the env it is given; demos of the env's sizes
        seen.append(env)
        return [{"obs": np.zeros((5, env.observation_size), np.float32),
                 "actions": np.zeros((5, env.action_size), np.float32)} for _ in range(num)]

    task = dataclasses.replace(lift_task, make_demos=fake_demos)
    monkeypatch.chdir(tmp_path)
    config = runconfig.resolve(task, runconfig.Args(timestep=0.005, max_contact_points=16, demos=2))
    env = config.make_env()
    assert len(runconfig.demos(task, config, env)) == 2 and seen == [env]  # made in the run's env
    made = config.demo_file
    assert made == experiment.default_demo_file(task, env)
    assert os.path.exists(made) and made.startswith(os.path.join("runs", "demos", "lift_"))
    assert data.load_demos(made) and json.loads(h5py.File(made)["data"].attrs["env_args"])["fingerprint"] in made
    default_env = lift_task.make_env()
    assert experiment.default_demo_file(lift_task, default_env) != made  # another timestep
    capped = experiment.with_physics(lift_task, max_contact_points=16).make_env()
    assert experiment.demo_fingerprint(task, capped) == experiment.demo_fingerprint(task, default_env)  # exact cap
    newer = dataclasses.replace(task, demonstrator_version=task.demonstrator_version + 1)
    assert experiment.default_demo_file(newer, env) != made  # a changed demonstrator: its own demos
    assert experiment.default_demo_file(task, env, smoke=True).endswith("_smoke.hdf5")  # 4 demos
    assert env.robot.mj_model.opt.timestep == 0.005 and env.cfg.panda.substeps == 10
    assert env.cfg.panda.max_contact_points == 16
    with pytest.raises(InputError, match="timestep must divide"):
        experiment.with_physics(lift_task, timestep=0.003)
    with pytest.raises(InputError, match="maze has none"):
        experiment.with_physics(experiment.load("maze"), timestep=0.005)


def test_a_gpu_sized_robot_run_says_so_at_once_on_a_cpu():
    """The user's `python experiments/lift_dppo.py` on a CPU: the run says it is sized for a GPU and points to
    --smoke; a --smoke run and the maze, CPU-sized, say nothing."""
    lift, maze = experiment.load("lift"), experiment.load("maze")

    def notice(task, **flags):
        config = runconfig.resolve(task, runconfig.Args(**flags))
        return runconfig.gpu_sized_notice(config, config.make_env())

    assert "sized for a GPU (6 lanes x 1024 envs x 120 iterations" in notice(lift) and "--smoke" in notice(lift)
    assert runconfig.resolve(lift, runconfig.Args(actor_lr=1e-4)).dppo.actor_lr == 1e-4  # --actor-lr
    assert runconfig.resolve(lift, runconfig.Args()).dppo.actor_lr == lift.dppo.actor_lr
    assert runconfig.resolve(lift, runconfig.Args(finetuned_steps=20)).policy.finetuned_steps == 20  # --finetuned-steps
    assert runconfig.resolve(lift, runconfig.Args()).policy.finetuned_steps == lift.policy.finetuned_steps
    with pytest.raises(ValueError, match=r"finetuned_steps must be in \[1, 20\]"):
        runconfig.resolve(lift, runconfig.Args(finetuned_steps=21))
    assert notice(lift, smoke=True) is None and notice(maze) is None


def test_auto_impl_is_warp_on_an_nvidia_gpu_for_robots_only(monkeypatch):
    """--impl auto (the default) resolves to MJX-JAX on this CPU; on an NVIDIA GPU with warp-lang, to MuJoCo Warp
    for a robot task unless --max-contact-points asks for MJX-JAX's cap, and to MJX-JAX for the maze."""
    lift, maze = experiment.load("lift"), experiment.load("maze")
    assert not runconfig.on_nvidia_gpu() and runconfig.resolved_impl(lift, runconfig.Args()) == "jax"
    monkeypatch.setattr(runconfig, "on_nvidia_gpu", lambda: True)
    assert runconfig.resolved_impl(lift, runconfig.Args()) == "warp"
    assert runconfig.resolved_impl(lift, runconfig.Args(max_contact_points=32)) == "jax"
    assert runconfig.resolved_impl(maze, runconfig.Args()) == "jax"


def test_impl_option_sizes_warp_for_the_largest_call():
    """--impl warp steps a robot task on MuJoCo Warp, with contact slots for the most envs a call steps: every
    lane's training envs or evaluation rollouts (here 2 methods x 3 seeds x 400 rollouts), or the demo batch."""
    lift_task = experiment.load("lift")
    args = runconfig.Args(impl="warp", num_envs=64)
    worlds = runconfig.most_envs_per_call(lift_task, args)
    assert worlds == 2 * 3 * 400
    assert runconfig.most_envs_per_call(lift_task, runconfig.Args(num_envs=64, eval_episodes=4, seeds=1)) == 2 * 200
    backend = experiment.with_physics(lift_task, impl="warp", worlds=worlds).make_env().robot.backend
    assert backend.impl == "warp" and backend.worlds == worlds
    with pytest.raises(InputError, match="worlds >= 1"):
        experiment.with_physics(lift_task, impl="warp")
    with pytest.raises(InputError, match="MuJoCo Warp keeps every contact"):  # Warp reads no contact cap
        experiment.with_physics(lift_task, max_contact_points=32, impl="warp", worlds=worlds)
    with pytest.raises(InputError, match="unknown Warp graph mode"):  # benchmarks/run.py --warp-graph-mode
        experiment.with_physics(lift_task, impl="warp", worlds=worlds, warp_graph_mode="staged")


def test_compile_ahead_is_what_the_first_call_runs():
    import jax
    import jax.numpy as jnp

    compiles = []

    def count(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            compiles.append(duration)

    double = jax.jit(lambda x: 2.0 * jnp.sin(x))
    for thread in pipeline.compile_ahead([(double, (jax.ShapeDtypeStruct((3, 5), jnp.float32),))]):
        thread.join()
    x = jnp.ones((3, 5), jnp.float32)
    jax.monitoring.register_event_duration_secs_listener(count)
    try:
        out = double(x)
    finally:
        jax.monitoring.unregister_event_duration_listener(count)
    assert compiles == [], "the call compiled again"
    np.testing.assert_allclose(out, 2.0 * np.sin(1.0), rtol=1e-6)
    with pytest.warns(RuntimeWarning, match="compiling ahead failed"):
        for thread in pipeline.compile_ahead([(jax.jit(lambda x: x @ x), (jax.ShapeDtypeStruct((2, 3), jnp.float32),))]):
            thread.join()


@pytest.fixture(scope="module")
def frozen_runs(tmp_path_factory):
    """One tiny maze run with the actor frozen (lr 0), twice: on the CPU path and on the GPU path (fine-tuning's
    programs compiled while pre-training runs)."""
    root = tmp_path_factory.mktemp("frozen")
    task = experiment.load("maze")
    task = dataclasses.replace(task, pretrain=dataclasses.replace(task.pretrain, steps=400), iterations=2,
                               dppo=dataclasses.replace(task.dppo, actor_lr=0.0, num_envs=8, steps_per_iter=4, minibatch_size=64))
    runs = {}
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(root)  # the default demo file goes under ./runs/demos
        for ahead in (False, True):
            patch.setattr(pipeline, "compiles_ahead", lambda ahead=ahead: ahead)
            args = runconfig.Args(method=("noaccel",), seeds=1, eval_every=1, eval_episodes=40, demos=10,
                                  out=str(root / f"ahead_{ahead}"), progress=False)
            runs[ahead] = pipeline.run(task, runconfig.resolve(task, args))
    return root, runs


def log_rows(path) -> list[dict]:
    """log.csv's rows less the wall clock."""
    import csv

    with open(path) as f:
        return [{k: v for k, v in row.items() if not k.endswith("_s")} for row in csv.DictReader(f)]


@pytest.mark.slow
def test_compiling_ahead_changes_no_result(frozen_runs):
    """The GPU path gives the CPU path's results: the evaluations and every logged loss and diagnostic of the
    fine-tuning iterations (the critic learns and the actor's losses are computed, though its lr is 0)."""
    root, frozen_runs = frozen_runs
    np.testing.assert_equal(frozen_runs[True]["runs"], frozen_runs[False]["runs"])  # NaN as NaN
    rows = log_rows(root / "ahead_True" / "log.csv")
    assert rows == log_rows(root / "ahead_False" / "log.csv") and rows and rows[-1]["losses/v"] != ""
    # the wait for the background compiles after pre-training is reported where they ran, and only there
    assert frozen_runs[True]["timings"]["compile_wait_s"] >= 0 and "compile_wait_s" not in frozen_runs[False]["timings"]


@pytest.mark.slow
def test_every_evaluation_rolls_out_from_the_same_initial_states(frozen_runs):
    """With the actor frozen, every evaluation point gives the pre-trained point's numbers: the points differ
    only by what fine-tuning changed, never by the initial states drawn."""
    curve = frozen_runs[1][False]["runs"]["noaccel"][0]["curve"]
    assert 0.0 < curve[0]["success_rate"] < 1.0  # some initial states succeed and some fail: the test can tell
    assert [(p["success_rate"], p["execution_time"]) for p in curve] == [(curve[0]["success_rate"],
                                                                          curve[0]["execution_time"])] * 3


def test_smoke_size_builds_its_env_from_a_changed_config():
    """--smoke shortens episodes through the env's config, keeping the physics options, and modifies no env."""
    task = experiment.with_physics(experiment.load("square"), timestep=0.005)
    env = experiment.smoke_sized(task).make_env()
    assert env.time_limit == env.cfg.time_limit == 40 and env.cfg.panda.timestep == 0.005
    assert task.make_env().time_limit == 400


def test_env_option_sets_config_fields_typed_like_their_values():
    """--env FIELD=VALUE changes the run's env config (and so its demo file), reading VALUE as the field's
    type; a bad name, value or form is refused in one line."""
    can = experiment.load("can")
    config = runconfig.resolve(can, runconfig.Args(env=("demo_hover=0,0", "demo_drop_margin=0.07", "time_limit=300")))
    cfg = config.env.config
    assert cfg.demo_hover == (0.0, 0.0) and cfg.demo_drop_margin == 0.07 and cfg.time_limit == 300
    assert isinstance(cfg.time_limit, int) and config.make_env().time_limit == 300
    assert config.demo_file != runconfig.resolve(can, runconfig.Args()).demo_file
    square = experiment.load("square")  # grasp_reach: None by default
    assert experiment.env_fields(square, ["grasp_reach=0.054"]) == {"grasp_reach": 0.054}
    assert experiment.env_fields(square, ["grasp_reach=none"]) == {"grasp_reach": None}
    for bad, message in (("demo_hover", "give FIELD=VALUE"), ("hover=1,2", "not an option of can's env"),
                         ("demo_hover=a,b", "expected a value like"), ("time_limit=1.5", "expected a value like"),
                         ("panda=1", "nested"), ("demo_noise_windows=0,3", "nested")):
        with pytest.raises(InputError, match=message):
            runconfig.resolve(can, runconfig.Args(env=(bad,)))


def test_dppo_option_sets_dppo_config_fields_nested_ones_dotted():
    """--dppo FIELD=VALUE changes the run's DPPO config (read as the field's type, after --num-envs); a bad
    name, value, form or a config given a value is refused in one line."""
    can = experiment.load("can")
    config = runconfig.resolve(can, runconfig.Args(num_envs=256, dppo=(
        "steps_per_iter=24", "critic_warmup_iters=2", "loss.clip_max=0.02", "loss.normalise_advantage=false")))
    assert config.dppo == dataclasses.replace(
        can.dppo, num_envs=256, steps_per_iter=24, critic_warmup_iters=2,
        loss=dataclasses.replace(can.dppo.loss, clip_max=0.02, normalise_advantage=False))
    assert isinstance(config.dppo.steps_per_iter, int)
    assert runconfig.resolve(can, runconfig.Args(num_envs=256, dppo=("num_envs=128",))).dppo.num_envs == 128
    for bad, message in (("steps_per_iter", "give FIELD=VALUE"), ("steps=24", "DPPOConfig has no field 'steps'"),
                         ("loss.clip=1", "DPPOLossConfig has no field 'clip'"), ("gamma.x=1", "is a value"),
                         ("loss=1", "set its fields instead"), ("steps_per_iter=2.5", "expected a value like"),
                         ("loss.normalise_advantage=yes", "true or false"),
                         ("minibatch_size=100000000", "exceeds"), ("loss.min_std=0.1", "come from the policy")):
        with pytest.raises(InputError, match=message):
            runconfig.resolve(can, runconfig.Args(dppo=(bad,)))
    with pytest.raises(InputError, match="--algo parl does not use"):
        runconfig.resolve(experiment.load("maze"), runconfig.Args(algo="parl", dppo=("epochs=2",)))


@pytest.mark.parametrize("name, flags", [("maze", {}), ("maze", {"algo": "parl", "policy": "flow"}), ("square", {"smoke": True}),
                                         ("lift", {"timestep": 0.005, "max_contact_points": 16, "vmax": 2.5}),
                                         ("can", {"env": ("demo_hover=0,0",), "dppo": ("steps_per_iter=24", "loss.clip_max=0.02")})])
def test_a_run_config_reads_back_as_it_was_written(tmp_path, name, flags):
    """config.json holds the whole run (env config included): what --resume reads back is what ran."""
    config = runconfig.resolve(experiment.load(name), runconfig.Args(out=str(tmp_path), **flags))
    config.save()
    assert runconfig.RunConfig.load(str(tmp_path)) == config
    assert env_settings(config.make_env()) == env_settings(config.env.make())


def test_a_corrupt_config_is_refused_in_one_line(tmp_path):
    config = runconfig.resolve(experiment.load("maze"), runconfig.Args(out=str(tmp_path)))
    config.save()
    saved = json.load(open(tmp_path / "config.json"))
    json.dump({**saved, "dppo": {**saved["dppo"], "actor_learning_rate": 1e-5}}, open(tmp_path / "config.json", "w"))
    with pytest.raises(InputError, match="not the config of a run of this sajax version"):
        runconfig.RunConfig.load(str(tmp_path))

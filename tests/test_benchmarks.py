"""benchmarks/run.py at a CPU size: the JSON holds every part it measured, each row is printed, the plot is drawn."""

import json
import os

import pytest
from conftest import script


@pytest.mark.slow
def test_maze_benchmark_writes_json_and_plot(tmp_path, capsys):
    bench = script("benchmarks/run.py")
    out = tmp_path / "bench.json"
    bench.main(["--tasks", "maze", "--envs", "8", "16", "--denoisers", "mlp", "--out", str(out)])
    maze = json.load(open(out))["tasks"]["maze"]
    assert [r["envs"] for r in maze["env"]] == [8, 16] and all(r["steps_per_s"] > 0 for r in maze["env"])
    assert [r["envs"] for r in maze["dppo_mlp"]] == [8, 16]
    assert all(r["env_steps_per_s"] > 0 and r["updates_per_iteration"] >= 1 for r in maze["dppo_mlp"])
    assert all(r["rollout_s"] > 0 and "update_s" in r for r in maze["dppo_mlp"])  # the iteration's split
    assert [r["seeds"] for r in maze["pretrain_mlp"]] == [1, 4]
    assert os.path.getsize(tmp_path / "bench.png") > 0
    # every row is printed as it is measured (a time-capped GPU run keeps its table): 2 + 2 sizes, 2 seed counts
    printed = capsys.readouterr().out.splitlines()
    assert sum(line.lstrip().startswith(("8 envs", "16 envs")) for line in printed) == 4
    assert sum(line.lstrip().startswith(("x1 seeds", "x4 seeds")) for line in printed) == 2


def test_physics_options_reach_the_benchmarked_scene():
    """--max-contact-points and --timestep rebuild a robot task's env with them (and leave the maze, which has
    neither); --skip raw leaves out the raw physics beside the env step."""
    from conftest import experiment_task
    from mujoco.mjx._src.collision_driver import make_condim

    bench = script("benchmarks/run.py")
    (key, measure, _), = bench.parts("square", experiment_task("square"), ["raw", "dppo", "pretrain"], ["mlp"], [16],
                                     max_contact_points=32, timestep=0.005)
    env = measure.args[0]
    assert key == "env" and len(make_condim(env.robot.mj_model)) == 64 and not measure.keywords["raw"]
    assert env.robot.mj_model.opt.timestep == 0.005 and env.cfg.panda.substeps == 10
    (_, measure, _), = bench.parts("maze", experiment_task("maze"), ["dppo", "pretrain"], ["mlp"], [16],
                                   max_contact_points=32, timestep=0.005)
    assert not hasattr(measure.args[0], "robot") and measure.keywords["raw"]


def test_warp_raw_physics_matches_mjx_jax():
    """--warp's raw physics (MuJoCo Warp, here on Warp's CPU device) steps Square from the same resets as
    Panda.raw_physics_step does through MJX-JAX, to the same state: the GPU comparison is of the same work."""
    import jax
    import numpy as np
    from conftest import experiment_task

    from envs import square

    bench = script("benchmarks/run.py")
    (_, measure, _), = bench.parts("square", experiment_task("square"), ["dppo", "pretrain"], ["mlp"], [2], warp=True)
    assert measure.keywords["warp"]
    env, num_envs, steps = square.Square(), 2, 2
    run, joints = bench.warp_raw_physics(env, num_envs, steps)
    (warp_qpos, _), = run(joints)
    physics = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), num_envs)).physics
    step = jax.jit(jax.vmap(env.robot.raw_physics_step))
    for _ in range(steps):
        physics = step(physics)
    jax_qpos, start = np.asarray(physics.data.qpos), np.asarray(joints[0])
    assert np.abs(jax_qpos - start).max() > 0.01  # the arm sags and the nut settles: there is motion to compare
    np.testing.assert_allclose(warp_qpos[:, :9], jax_qpos[:, :9], atol=1e-4)  # arm and fingers
    np.testing.assert_allclose(warp_qpos, jax_qpos, atol=3e-3)  # the nut too

"""benchmarks/run.py at a CPU size: the JSON holds every part it measured, each row is printed, the plot is drawn."""

import json
import os
import sys
import types

import jax.numpy as jnp
import pytest

from benchmarks import run as bench


@pytest.mark.slow
def test_maze_benchmark_writes_json_and_plot(tmp_path, capsys):
    out = tmp_path / "bench.json"
    bench.main(["--tasks", "maze", "--envs", "8", "--denoisers", "mlp", "--parl", "--out", str(out)])
    maze = json.load(open(out))["tasks"]["maze"]
    assert [r["envs"] for r in maze["env"]] == [8] and all(r["steps_per_s"] > 0 for r in maze["env"])
    assert [r["envs"] for r in maze["dppo_mlp"]] == [8]
    assert all(r["env_steps_per_s"] > 0 and r["updates_per_iteration"] >= 1 for r in maze["dppo_mlp"])
    assert all(r["rollout_s"] > 0 and "update_s" in r for r in maze["dppo_mlp"])  # the iteration's split
    assert [r["envs"] for r in maze["parl_mlp"]] == [8] and maze["parl_mlp"][0]["env_steps_per_s"] > 0
    assert maze["parl_mlp"][0]["critic_steps_per_iteration"] == 8 * 9  # the maze's UTD 1 on 9 chunk steps per env
    assert [r["seeds"] for r in maze["pretrain_mlp"]] == [1, 4]
    assert all(r["save_s"] > 0 and r["state_mb"] > 0 for r in maze["pretrain_mlp"])  # what a checkpoint costs
    assert os.path.getsize(tmp_path / "bench.png") > 0
    # every row is printed as it is measured (a time-capped GPU run keeps its table): env, DPPO, PA-RL; 2 seed counts
    printed = capsys.readouterr().out.splitlines()
    assert sum(line.lstrip().startswith("8 envs") for line in printed) == 3
    assert sum(line.lstrip().startswith(("x1 seeds", "x4 seeds")) for line in printed) == 2


def test_physics_options_reach_the_benchmarked_scene():
    """--max-contact-points and --timestep rebuild a robot task's env with them (and leave the maze, which has
    neither); --skip raw leaves out the raw physics beside the env step."""
    from mujoco.mjx._src.collision_driver import make_condim

    from sajax import experiment

    (key, measure, _), = bench.parts("square", experiment.load("square"), ["raw", "dppo", "pretrain"], ["mlp"], [16],
                                     max_contact_points=32, timestep=0.005)
    env = measure.args[0]
    assert key == "env" and len(make_condim(env.robot.mj_model)) == 8 + 32 and not measure.keywords["raw"]  # condim 3, 4
    assert env.robot.mj_model.opt.timestep == 0.005 and env.cfg.panda.substeps == 10
    (_, measure, _), = bench.parts("maze", experiment.load("maze"), ["dppo", "pretrain"], ["mlp"], [16],
                                   max_contact_points=32, timestep=0.005)
    assert not hasattr(measure.args[0], "robot") and measure.keywords["raw"]


def test_the_kitchen_is_benchmarked_with_its_own_actions_and_raw_physics():
    """--tasks kitchen: its env step driven by joint targets near the robot's joints, beside its raw physics."""
    import jax

    from sajax import experiment

    (key, measure, sizes), = bench.parts("kitchen", experiment.load("kitchen"), ["dppo", "pretrain"], ["mlp"], [8])
    env = measure.args[0]
    assert key == "env" and sizes == [8] and measure.keywords["raw"] and measure.keywords["action_fn"] is bench.kitchen_action
    assert bench.raw_physics(env) == env.raw_physics_step and not bench.on_warp(env)
    state = jax.eval_shape(env.reset, jax.random.key(0))
    action = jax.eval_shape(lambda s, k: bench.kitchen_action(env, s, k), state, jax.random.key(1))
    assert action.shape == (env.action_size,)


def test_impl_option_reaches_the_benchmarked_scene():
    """--impl warp builds each robot task's env on MuJoCo Warp, with contact slots for the largest env count."""
    from sajax import experiment

    (_, measure, _), = bench.parts("square", experiment.load("square"), ["dppo", "pretrain"], ["mlp"], [2, 4],
                                   impl="warp")
    backend = measure.args[0].robot.backend
    assert backend.impl == "warp" and backend.worlds == 4


DPPO_ROW = {"envs": 8, "env_steps_per_s": 100.0, "iteration_s": 1.0, "rollout_s": 0.9, "update_s": 0.1,
            "compile_s": 5.0, "updates_per_iteration": 100}


def test_warp_graphs_counts_what_warp_holds_and_timed_reports_the_captures_per_warm_call(monkeypatch):
    """The benchmark's check that MuJoCo Warp replays its CUDA graphs instead of capturing one every call (no
    CUDA here: Warp's call registry and the count are stand-ins)."""
    monkeypatch.delitem(sys.modules, "warp._src.jax.ffi", raising=False)
    assert bench.warp_graphs() is None
    *_, graphs = bench.timed(lambda x: x + 1, jnp.zeros(()), repeats=2, warp=True)
    assert graphs == {} and bench.format_row("dppo_mlp", {**DPPO_ROW, **graphs}).endswith("100)")

    def call(size, cap):
        return types.SimpleNamespace(graph_cache_size=size, graph_cache_max=cap)

    warp_ffi = types.SimpleNamespace(_FFI_CALLABLE_REGISTRY={"step": call(3, 32), "kinematics": call(1, None)})
    monkeypatch.setitem(sys.modules, "warp._src.jax.ffi", warp_ffi)
    assert bench.warp_graphs() == (4, False)
    warp_ffi._FFI_CALLABLE_REGISTRY["step"] = call(32, 32)
    assert bench.warp_graphs() == (33, True)

    counts = iter([(2, False), (8, True)])  # after the first call, after the warm ones
    monkeypatch.setattr(bench, "warp_graphs", lambda: next(counts))
    assert bench.timed(lambda x: x + 1, jnp.zeros(()), repeats=3)[3] == {}  # MJX-JAX's rows: no count
    *_, graphs = bench.timed(lambda x: x + 1, jnp.zeros(()), repeats=3, warp=True)
    assert graphs == {"warp_graphs_per_call": 2.0, "warp_graph_cache_full": True}
    assert bench.format_row("dppo_mlp", {**DPPO_ROW, **graphs}).endswith(
        "[Warp graphs captured per call: iteration 2.0 (a cache full)]")


def test_warp_graphs_reads_names_the_installed_warp_has():
    """warp_graphs reads Warp's private call registry: a Warp release that renames it should fail here, not print
    no counts on the GPU."""
    warp_ffi = pytest.importorskip("warp._src.jax.ffi")
    assert isinstance(warp_ffi._FFI_CALLABLE_REGISTRY, dict)
    assert {"graph_cache_size", "graph_cache_max"} <= set(dir(warp_ffi.FfiCallable))

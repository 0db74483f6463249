"""Franka Kitchen: the derived scene, subtask scoring on edited states, and (make smoke) the physics at rest."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

import sajax  # noqa: F401
from envs import kitchen


@pytest.fixture(scope="module")
def env():
    return kitchen.Kitchen()


def test_scene_is_the_kitchen_with_few_contacts(env):
    model = env.mj_model
    assert (model.nq, model.nv, model.nu, model.neq) == (30, 29, 9, 5)
    assert model.nmesh == 0  # every colliding geom is a primitive MJX collides fast
    colliding = [i for i in range(model.ngeom) if model.geom_contype[i] or model.geom_conaffinity[i]]
    assert not [i for i in colliding if model.geom_type[i] == mujoco.mjtGeom.mjGEOM_CYLINDER]
    data = mjx.make_data(env.model)
    assert data._impl.contact.dist.shape[0] < 600  # the original's geometry, cylinders made capsules: 7,445
    # the subtask table: every joint index is an object's, every goal a position those joints can take
    for name, (joints, goal) in kitchen.SUBTASKS.items():
        assert all(kitchen.ROBOT_JOINTS <= j < model.nq for j in joints) and len(joints) == len(goal), name


def with_qpos(state, values: dict[int, float]):
    data = state.physics.data
    qpos = data.qpos
    for index, value in values.items():
        qpos = qpos.at[index].set(value)
    return data.replace(qpos=qpos)


def goal_qpos(*names):
    return {j: g for name in names for j, g in zip(*kitchen.SUBTASKS[name])}


@pytest.fixture(scope="module")
def start(env):
    return jax.jit(env.reset)(jax.random.key(0))


def test_score_counts_each_subtask_once_and_succeeds_at_four(env, start):
    state = start
    assert state.obs.shape == (39,) and env.observation_size == 39
    assert float(env.subtask_distance(state.physics).min()) > kitchen.COMPLETION_DISTANCE  # nothing done at the start
    first = env.score(state, with_qpos(state, goal_qpos("microwave", "light switch")))
    assert float(first.reward) == 2 and float(first.metrics["subtasks"]) == 2 and not bool(first.done)
    # still at the goal a step later: no second reward; within the distance but not at the goal still counts
    again = env.score(first, first.physics.data)
    assert float(again.reward) == 0 and float(again.metrics["subtasks"]) == 2
    near = {19: 0.37 - 0.29}  # the slide door 0.29 from its goal (0.37): complete
    third = env.score(again, with_qpos(again, {**goal_qpos("microwave", "light switch"), **near}))
    assert float(third.reward) == 1
    # a completed subtask undone stays counted; the fourth completes the episode
    fourth = env.score(third, with_qpos(third, {22: 0.0, **goal_qpos("hinge cabinet")}))
    assert float(fourth.reward) == 1 and float(fourth.metrics["subtasks"]) == 4
    # the step at which the k-th subtask completed: two at once at step 1, the third at 3, the fourth at 4
    np.testing.assert_array_equal(fourth.metrics["subtask_times"], [1, 1, 3, 4, 0, 0, 0])
    assert bool(fourth.done) and float(fourth.metrics["success"]) == 1 and not bool(fourth.truncated)


def test_time_limit_and_config_checks(env, start):
    state = start.replace(steps=jnp.int32(kitchen.KitchenConfig().time_limit - 1))
    assert bool(env.score(state, state.physics.data).truncated)
    with pytest.raises(ValueError, match="subtasks_to_succeed"):
        kitchen.KitchenConfig(subtasks_to_succeed=8)
    # the kettle's pose joins the table padded to its seven joints; a one-joint subtask ignores the padding
    keys = list(kitchen.SUBTASKS)
    assert np.asarray(env.subtask_mask).sum(axis=1).tolist() == [len(kitchen.SUBTASKS[k][0]) for k in keys]


def test_a_staged_push_walks_the_straight_line_in_equal_steps():
    """_push(stages=k) puts k waypoints evenly on the line from start to end, splitting the push's duration, so
    that the joint servos' arc between far waypoints cannot carry the hand off a handle (the slide cabinet's)."""
    site = jnp.array([0.1, 0.6, 2.6])
    one, six = (kitchen._push(site, (-0.05, 0.0, 0.0), (0.25, 0.0, 0.0), jnp.float32(30.0), jnp.float32(24.0), stages=k)
                for k in (1, 6))
    pushed = np.asarray(six.pos[2:8]) - np.asarray(site)
    np.testing.assert_allclose(pushed[:, 0], np.linspace(0.0, 0.25, 6), atol=1e-6)
    np.testing.assert_allclose(pushed[:, 1:], 0.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(six.steps[2:8]), 4.0)
    # the same approach, end and back-off as in one stage, and the same total time
    np.testing.assert_allclose(np.asarray(six.pos)[[0, 1, 7, 8]], np.asarray(one.pos)[[0, 1, 2, 3]], atol=1e-6)
    assert float(six.steps.sum()) == pytest.approx(float(one.steps.sum()))


@pytest.mark.extended  # the kitchen's physics compiles for about a minute on the CPU: make smoke
def test_holding_still_keeps_the_kitchen_at_rest(env, start):
    """Holding the start's joints for 20 steps: the arm stays within its servo's sag, the kettle stands on the
    stove (2 mm lower than on the original's geometry, whose 1 mm contact margins it no longer has), nothing
    completes, and the same steps with MuJoCo's C engine end where MJX's do."""
    state = start
    step = jax.jit(env.step)
    hold = state.obs[:9]
    for _ in range(20):
        state = step(state, hold)
    qpos = np.asarray(state.physics.data.qpos)
    assert float(state.metrics["subtasks"]) == 0 and float(state.reward) == 0
    assert np.abs(qpos[:7] - np.asarray(hold[:7])).max() < 0.05
    assert abs(qpos[25] - 1.618) < 0.003 and np.abs(qpos[23:25] - np.array([-0.27, 0.35])).max() < 0.005
    data = mujoco.MjData(env.mj_model)
    data.qpos[:] = np.asarray(start.physics.data.qpos)
    data.ctrl[:] = np.asarray(hold)
    for _ in range(20 * env.cfg.substeps):
        mujoco.mj_step(env.mj_model, data)
    assert np.abs(data.qpos - qpos).max() < 2e-3


@pytest.mark.extended  # its inverse kinematics compiles for about half a minute on the CPU: make smoke
def test_demo_plan_reaches_its_waypoints(env, start):
    """The demonstrator's plan: four distinct subtasks, arrivals in order, and joint targets whose forward
    kinematics put the hand at the planned waypoints (the inverse kinematics converged)."""
    import functools

    plan = jax.jit(functools.partial(kitchen.demo_plan, env))(jax.random.key(3), start)  # microwave, slide among them
    assert plan.qpos.shape == (1 + kitchen.SUBTASKS_PER_DEMO * kitchen.WAYPOINTS, 9)
    assert np.all(np.diff(np.asarray(plan.arrive)) >= 0) and 150 < float(plan.arrive[-1]) < 600
    order = np.asarray(plan.subtasks)
    assert len(set(order.tolist())) == kitchen.SUBTASKS_PER_DEMO
    # the waypoints' positions depend on the scene only, not on the drawn durations
    every = kitchen.subtask_waypoints(env, jax.random.key(0), start.physics.data, 1.0)
    wanted = np.asarray(every.pos[order]).reshape(-1, 3)
    data = mujoco.MjData(env.mj_model)
    reached = []
    for q in np.asarray(plan.qpos[1:, :7]):
        data.qpos[:] = kitchen.INIT_QPOS
        data.qpos[:7] = q
        mujoco.mj_kinematics(env.mj_model, data)
        reached.append(data.site_xpos[env.hand_site].copy())
    error = np.linalg.norm(np.asarray(reached) - wanted, axis=1)
    assert np.median(error) < 0.005 and error.max() < 0.03, np.round(error, 3)  # the microwave's swing: 2.5 cm


# make smoke only: 46 min on the idle 2-core CPU (2026-12-21), most of it the three evaluations'
# 4 rollouts x 160 control steps x 40 physics steps and the compiling of the recorder, fine-tuning and evaluation
@pytest.mark.extended
def test_kitchen_experiment_smoke(tmp_path, monkeypatch):
    """python experiments/kitchen_dppo.py --smoke, in process: one-subtask scripted demos, pre-training, DPPO,
    evaluation, with the subtasks completed per episode in every evaluation point and the summary."""
    from sajax import data, experiment, pipeline, runconfig

    monkeypatch.chdir(tmp_path)
    kitchen_experiment = experiment.load("kitchen")
    args = runconfig.Args(method=("speedaug",), seeds=1, smoke=True, out=str(tmp_path / "out"), progress=False)
    results = pipeline.run(kitchen_experiment, runconfig.resolve(kitchen_experiment, args))
    curve = results["runs"]["speedaug"][0]["curve"]
    assert [p["iteration"] for p in curve] == [0, 1, 2] and all(0 <= p["subtasks"] <= 1 for p in curve)
    assert all(len(p["time_to_subtasks"]) == len(kitchen.SUBTASKS) for p in curve)
    assert "final subtasks" in (tmp_path / "out" / "summary.md").read_text()
    (demo_file,) = (tmp_path / "runs" / "demos").glob("kitchen_*_smoke.hdf5")
    demos = data.load_demos(str(demo_file), kitchen.OBS_KEYS)
    assert len(demos) == 4 and all(d["obs"].shape[1] == 39 and d["actions"].shape[1] == 9 for d in demos)

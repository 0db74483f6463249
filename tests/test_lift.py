"""The Panda, its OSC controller and gripper, the Lift port and its scripted demonstrator (CPU-sized)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import EchoEnv, echo_plan

import sajax  # noqa: F401
from envs import lift, panda, rotations, scripted
from sajax import data

NUM = 4  # envs per batch: every jitted function below compiles once for this size


@pytest.fixture(scope="module")
def env():
    return lift.Lift()


@pytest.fixture(scope="module")
def batches(env):
    """``get(timestep) -> (env, (states, step))``: a batch per physics timestep (robosuite's 0.002 s and the
    coarser preset), each compiled once, when a test first asks for it."""
    made = {}

    def get(timestep: float):
        if timestep not in made:
            e = env if timestep == env.cfg.panda.timestep else env.with_physics(timestep=timestep)
            states = jax.jit(jax.vmap(e.reset))(jax.random.split(jax.random.PRNGKey(0), NUM))
            made[timestep] = e, (states, jax.jit(jax.vmap(e.step)))
        return made[timestep]

    return get


@pytest.fixture(scope="module")
def batch(batches):
    return batches(0.002)[1]


def hold_action(env, states, gripper):
    """Stay where the eef is, pointing down, with the gripper command given."""
    down = rotations.quat_to_axis_angle(jnp.asarray(env.robot.home_quat))
    return jnp.concatenate([states.obs[:, 10:13], jnp.broadcast_to(down, (NUM, 3)), jnp.full((NUM, 1), gripper)], axis=1)


def test_reset_matches_robosuite_lift(env, batch):
    states, _ = batch
    obs = np.asarray(states.obs)
    assert obs.shape == (NUM, 19) and np.isfinite(obs).all()
    half = np.asarray(states.physics.geom_size[:, env.cube_geom])
    assert ((half >= 0.020) & (half <= 0.022)).all()
    cube = obs[:, :3]
    assert (np.abs(cube[:, :2]) <= 0.03).all()
    np.testing.assert_allclose(cube[:, 2], 0.80 + half[:, 2], atol=1e-6)  # resting on the table top
    np.testing.assert_allclose(np.linalg.norm(obs[:, 3:7], axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(obs[:, 7:10], obs[:, 10:13] - cube, atol=1e-6)  # gripper_to_cube = eef - cube
    np.testing.assert_allclose(obs[:, 17:19], [[0.04, -0.04]] * NUM, atol=1e-6)  # open gripper
    assert len(set(np.round(half[:, 0], 6))) == NUM, "cube sizes are drawn per episode"


@pytest.mark.parametrize("timestep", [0.002, 0.005])
def test_osc_reaches_random_targets(batches, timestep):
    env, (states, step) = batches(timestep)
    key_pos, key_yaw = jax.random.split(jax.random.PRNGKey(1))
    target_pos = states.obs[:, 10:13] + jax.random.uniform(key_pos, (NUM, 3), minval=-0.1, maxval=0.1)
    yaw = jax.random.uniform(key_yaw, (NUM,), minval=-0.4, maxval=0.4)
    target_quat = rotations.quat_mul(rotations.yaw_quat(yaw), jnp.asarray(env.robot.home_quat))
    action = jnp.concatenate([target_pos, rotations.quat_to_axis_angle(target_quat), -jnp.ones((NUM, 1))], axis=1)
    for _ in range(30):  # 1.5 s
        states = step(states, action)
    assert np.isfinite(np.asarray(states.physics.data.qpos)).all()
    pos_error = np.linalg.norm(np.asarray(states.obs[:, 10:13] - target_pos), axis=1)
    assert (pos_error < 0.01).all(), pos_error
    reached = rotations.xyzw_to_wxyz(states.obs[:, 13:17])
    angle = 2 * np.arccos(np.clip(np.abs(np.sum(np.asarray(reached * target_quat), axis=1)), 0, 1))
    assert (angle < 0.05).all(), angle


@pytest.mark.parametrize("timestep", [0.002, 0.005])
def test_gripper_ramps_and_closes(batches, timestep):
    env, (states, step) = batches(timestep)
    hold = hold_action(env, states, 1.0)
    states = step(states, hold)
    # 0.25 per control step at either timestep (robosuite: 0.01 per substep, 25 substeps)
    np.testing.assert_allclose(np.asarray(states.physics.grip), -1.0 + 25 * 0.01, atol=1e-5)
    for _ in range(9):
        states = step(states, hold)
    np.testing.assert_allclose(np.asarray(states.physics.grip), 1.0)
    assert (np.asarray(states.obs[:, 17]) < 0.005).all(), "an empty gripper closes fully"


def test_coarser_timestep_keeps_control_at_20hz(env):
    """PandaConfig.at_timestep: fewer, longer physics steps per control step, the gripper as fast per second."""
    coarse = env.with_physics(timestep=0.005)
    assert coarse.robot.mj_model.opt.timestep == 0.005 and env.robot.mj_model.opt.timestep == 0.002
    cfg = coarse.cfg.panda
    assert cfg.substeps == 10 and cfg.timestep * cfg.substeps == pytest.approx(0.05)
    assert cfg.gripper_speed * cfg.substeps == pytest.approx(25 * 0.01)
    assert panda.PandaConfig().at_timestep(0.002) == panda.PandaConfig()
    for bad in (0.003, 0.0, -0.005):
        with pytest.raises(ValueError, match="timestep must divide"):
            panda.PandaConfig().at_timestep(bad)


def test_lifted_cube_succeeds_and_ends_the_episode(env, batch):
    states, step = batch
    data_ = states.physics.data
    qpos = data_.qpos.at[:, env.object_qpos + 2].set(0.95)  # the cube held high: any step now sees z > 0.84
    states = states.replace(physics=states.physics.replace(data=data_.replace(qpos=qpos, qvel=jnp.zeros_like(data_.qvel))))
    stepped = step(states, hold_action(env, states, -1.0))
    assert np.asarray(stepped.done).all() and (np.asarray(stepped.reward) == 1.0).all()


@pytest.fixture(scope="module")
def demos(env):
    return scripted.make_demos(env, functools.partial(lift.demo_plan, env), 6, seed=0, max_steps=100, batch=6,
                               progress=False)


def test_scripted_demos_succeed_and_are_smooth(env, demos, tmp_path):
    demos, stats = demos
    assert stats["success_rate"] >= 0.95, stats
    assert 35 <= stats["mean_length"] <= 60, stats  # robomimic's proficient-human Lift demos: ~48 steps
    for demo in demos:
        assert demo["obs"].shape == (len(demo["actions"]), 19) and demo["actions"].shape[1] == 7
        jumps = np.abs(np.diff(demo["actions"][:, :6], axis=0)).max()
        assert jumps < 0.3, "targets move smoothly: an axis-angle sign flip near pi would jump by ~6"
        assert demo["obs"][-1, 2] <= 0.84 < demo["obs"][-1, 2] + 0.02  # recorded up to the step that lifts it
    path = str(tmp_path / "lift.hdf5")
    data.save_demos(path, demos, panda.OBS_KEYS, lift.OBS_SPLITS, {"env_name": "lift"})
    loaded = data.load_demos(path, panda.OBS_KEYS)
    np.testing.assert_array_equal(loaded[0]["obs"], demos[0]["obs"])



@pytest.mark.extended  # the pipeline of Square's smoke run: make smoke, not make test (its Task: test_pipeline)
def test_lift_experiment_runs_end_to_end(tmp_path, monkeypatch):
    """experiments/lift_dppo.py's task with --smoke: demos -> pre-training -> DPPO -> evaluation -> files."""
    import json

    from sajax import experiment, pipeline, runconfig

    monkeypatch.chdir(tmp_path)
    args = runconfig.Args(method=("speedaug", "noaccel"), seeds=1, smoke=True, out=str(tmp_path / "out"), progress=False)
    results = pipeline.run(experiment.load("lift"), runconfig.resolve(experiment.load("lift"), args))
    assert [p.name for p in (tmp_path / "runs" / "demos").iterdir()][0].endswith("_smoke.hdf5")  # never the full run's file
    saved = json.load(open(tmp_path / "out" / "results.json"))
    for method in ("speedaug", "noaccel"):
        curve = saved["runs"][method][0]["curve"]
        assert [p["iteration"] for p in curve] == [0, 1, 2]
        assert curve[-1]["env_steps"] == 2 * 4 * 2 * 8  # iterations x envs x chunks x executed actions
        assert 0.0 <= curve[-1]["success_rate"] <= 1.0
    assert results["runs"]["speedaug"][0]["final"]["diverged_chunks"] == 0


def test_execution_noise_displaces_what_runs_not_what_is_recorded():
    """make_recorder's noise (DART): the env executes the plan's targets displaced by a smooth offset of about
    the asked size; the recorded actions are the plan's own, the same as without noise."""
    keys = jax.random.split(jax.random.key(0), 8)
    clean = scripted.make_recorder(EchoEnv(), echo_plan, 30)(keys)
    noisy = scripted.make_recorder(EchoEnv(), echo_plan, 30, noise=(0.01, 0.1))(keys)
    np.testing.assert_allclose(noisy[1], clean[1], atol=1e-6)  # recorded: the plan
    np.testing.assert_allclose(clean[0][:, 1:], clean[1][:, :-1], atol=1e-6)  # executed = recorded without noise
    executed, recorded = np.asarray(noisy[0][:, 1:]), np.asarray(noisy[1][:, :-1])
    moved = np.linalg.norm(executed[..., :3] - recorded[..., :3], axis=-1)
    assert 0.004 < moved.mean() < 0.03 and moved.max() <= 2 * 0.01 * np.sqrt(3) + 1e-6
    turn = rotations.quat_mul(rotations.axis_angle_to_quat(jnp.asarray(executed[..., 3:6])),
                              rotations.quat_conj(rotations.axis_angle_to_quat(jnp.asarray(recorded[..., 3:6]))))
    yaw = np.abs(np.asarray(rotations.yaw_of(turn)))
    assert 0.03 < yaw.mean() < 0.15 and yaw.max() <= 0.2 + 1e-4  # about world z, clipped at two stds
    np.testing.assert_allclose(executed[..., 6], recorded[..., 6])  # the gripper command is never displaced
    steps = np.abs(np.diff(executed[..., :3] - recorded[..., :3], axis=1)).max()
    assert steps <= 4 * 0.01 / scripted.NOISE_KNOT_STEPS + 1e-6  # smooth: linear between knots 2 stds apart at most


def test_execution_noise_runs_only_inside_its_windows():
    """noise_windows: a window (a, b) is full from waypoint a until NOISE_KNOT_STEPS before waypoint b, ramps up
    over the NOISE_KNOT_STEPS before a and down over those before b; where windows overlap the larger weight
    holds; a window that is not a pair of the plan's waypoints in order is refused."""
    k = scripted.NOISE_KNOT_STEPS
    arrive = jnp.asarray([0.0, 3.0 * k, 6.0 * k])
    t = jnp.arange(7 * k, dtype=jnp.float32)
    middle = np.asarray(scripted.noise_weight(arrive, t, ((1, 2),)))
    expected = np.interp(np.asarray(t), [0, 2 * k, 3 * k, 5 * k, 6 * k, 7 * k], [0, 0, 1, 1, 0, 0])
    np.testing.assert_allclose(middle, expected, atol=1e-6)
    first = np.asarray(scripted.noise_weight(arrive, t, ((0, 1),)))  # full from the start: nothing before it
    np.testing.assert_allclose(first, np.interp(np.asarray(t), [0, 2 * k, 3 * k], [1, 1, 0]), atol=1e-6)
    both = np.asarray(scripted.noise_weight(arrive, t, ((0, 1), (1, 2))))
    np.testing.assert_allclose(both, np.maximum(first, middle), atol=1e-6)
    assert float(scripted.noise_weight(arrive, t[0], None)) == 1.0
    for bad in ((1, 1), (2, 1), (0, 3)):
        with pytest.raises(ValueError, match="noise window"):
            scripted.noise_weight(arrive, t, (bad,))
    # the recorder executes it: displaced until NOISE_KNOT_STEPS before the plan's second waypoint (step 20), not after
    keys = jax.random.split(jax.random.key(1), 4)
    obs, actions, _, _ = scripted.make_recorder(EchoEnv(), echo_plan, 30, noise=(0.01, 0.1), noise_windows=((0, 1),))(keys)
    moved = np.linalg.norm(np.asarray(obs[:, 1:, :3] - actions[:, :-1, :3]), axis=-1)  # step t's displacement
    assert moved[:, :10].mean() > 0.004 and np.allclose(moved[:, 20:], 0.0, atol=1e-6)

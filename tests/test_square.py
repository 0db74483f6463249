"""The Square (nut assembly) port and its scripted demonstrator (CPU-sized)."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import success_with_object_at

import sajax  # noqa: F401
from envs import panda, rotations, square

NUM = 4


@pytest.fixture(scope="module")
def env():
    return square.Square()


@pytest.fixture(scope="module")
def states(env):
    return jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), NUM))


def test_reset_matches_robosuite_square(env, states):
    obs = np.asarray(states.obs)
    assert obs.shape == (NUM, 23) and np.isfinite(obs).all()
    nut = obs[:, :3]
    assert ((nut[:, 0] >= -0.115) & (nut[:, 0] <= -0.11)).all() and ((nut[:, 1] >= 0.11) & (nut[:, 1] <= 0.225)).all()
    np.testing.assert_allclose(nut[:, 2], 0.82 + 0.01 + 0.06, atol=1e-6)  # robosuite: its lower face 6 cm up, falling
    # the nut's pose in the eef frame maps back to its world pose
    eef_pos, eef_quat = obs[:, 14:17], rotations.xyzw_to_wxyz(jnp.asarray(obs[:, 17:21]))
    back = np.einsum("nij,nj->ni", np.asarray(rotations.quat_to_mat(eef_quat)), obs[:, 7:10]) + eef_pos
    np.testing.assert_allclose(back, nut, atol=1e-5)


def test_success_needs_the_nut_on_the_peg_and_released(env, states):
    success_with_nut_at = success_with_object_at(env, states)

    assert np.asarray(success_with_nut_at([0.23, 0.10, 0.83])).all()  # around the peg, on the table
    assert not np.asarray(success_with_nut_at([0.23, 0.14, 0.83])).any()  # 4 cm off in y
    assert not np.asarray(success_with_nut_at([0.23, 0.10, 0.90])).any()  # still above the peg's base
    eef = np.asarray(states.obs[:, 14:17])
    assert not np.asarray(success_with_nut_at(eef[0] + [0.0, 0.0, -0.01])).all()  # held: the eef is on it


@pytest.mark.slow
def test_square_experiment_smoke(tmp_path, monkeypatch):
    """python experiments/square_dppo.py --smoke, in process: scripted demos, pre-training, DPPO, evaluation."""
    from sajax import data, experiment, pipeline, runconfig

    monkeypatch.chdir(tmp_path)
    args = runconfig.Args(method=("speedaug", "noaccel"), seeds=1, smoke=True, out=str(tmp_path / "out"), progress=False)
    results = pipeline.run(experiment.load("square"), runconfig.resolve(experiment.load("square"), args))
    assert os.path.getsize(tmp_path / "out" / "summary.md") > 0
    assert [p["iteration"] for p in results["runs"]["noaccel"][0]["curve"]] == [0, 1, 2]
    (demo_file,) = (tmp_path / "runs" / "demos").glob("square_*_smoke.hdf5")
    demos = data.load_demos(str(demo_file), panda.OBS_KEYS)
    lengths = [len(d["actions"]) for d in demos]
    assert len(demos) == 4 and 110 <= np.mean(lengths) <= 190, lengths  # robomimic's Square demos: ~151 steps
    for demo in demos:
        assert np.abs(np.diff(demo["actions"][:, :6], axis=0)).max() < 0.3  # smooth targets, no axis-angle flips
    # square_stages.py reads the run back from its config.json and pre-training checkpoint alone
    from conftest import script

    lanes, env, policy, params, _, steps = script("experiments/square_stages.py").pretrained_lanes(str(tmp_path / "out"),
                                                                                                 None)
    assert lanes == [("speedaug", 0), ("noaccel", 0)] and steps == 100 and env.time_limit == 40
    assert jax.tree.leaves(params)[0].shape[0] == 2 and policy.denoiser == "mlp"


@pytest.mark.slow
def test_demonstrator_stages_are_nested(env):
    """experiments/square_stages.py --demonstrator: each stage is reached by no more episodes than the one before,
    and at its demo pace the demonstrator gets through all of them (the demos themselves: the smoke test above)."""
    from conftest import script

    stages = script("experiments/square_stages.py")
    # few episodes: on CPU the recorder's 260 steps cost seconds per episode (plus 15 s compiling)
    reached = stages.demonstrator_stages(env, 1.0, 4, jax.random.key(0))
    values = [reached[name] for name in stages.STAGES]
    assert values == sorted(values, reverse=True) and values[-1] > 0, reached


def test_contact_cap_is_exact_while_few_contacts_touch(env):
    """PandaConfig.max_contact_points: MJX's 104 Square contacts (8 of condim 3, 96 of condim 4: the nut's and the
    finger pads') become 8 + 32, and with the nut settling on the table (20 touching contacts) the capped physics
    follows the uncapped one."""
    from mujoco.mjx._src.collision_driver import make_condim

    cfg = square.default_config()
    capped = env.with_physics(max_contact_points=32)
    assert len(make_condim(env.robot.mj_model)) == 104 and len(make_condim(capped.robot.mj_model)) == 40
    with pytest.raises(ValueError, match="max_contact_points"):
        panda.load_scene(os.path.join(panda.ASSETS, "square.xml"), cfg.panda.base_pos, max_contact_points=0)

    def settle(e):  # 5 control steps holding the eef where it is: the nut falls 6 cm and lands
        def run(key):  # the same key gives both envs the same start (the data's contact arrays differ in size)
            state = e.reset(key)
            hold = jnp.concatenate([e.robot.eef_pos(state.physics),
                                    rotations.quat_to_axis_angle(jnp.asarray(e.robot.home_quat)), -jnp.ones(1)])
            return jax.lax.fori_loop(0, 5, lambda _, s: e.step(s, hold), state).obs
        return jax.jit(run)(jax.random.PRNGKey(3))

    settled = np.asarray(settle(env))
    np.testing.assert_allclose(settled[2], 0.82 + 0.01, atol=2e-3)  # landed: its boxes' contacts carry it
    np.testing.assert_allclose(np.asarray(settle(capped)), settled, atol=1e-5)


def test_phases_follow_the_nut_from_the_table_to_the_peg(env):
    """square.PHASES, as experiments/imitation.py and square_stages.py tally them: resting, falling from where
    reset drops it (not lifted), lifted off to the side, lifted over the peg, down around the peg."""
    rest, peg = 0.82 + square.NUT_HALF_HEIGHT, (0.23, 0.10)
    path = jnp.asarray([[-0.11, 0.17, rest], [-0.11, 0.17, rest + env.cfg.drop_height], [-0.11, 0.17, rest + 0.1],
                        [*peg, rest + 0.1], [*peg, rest + 0.005]])
    np.testing.assert_array_equal(np.asarray(square.phases(env, path)),
                                  [[False, False, False], [False, False, False], [True, False, False], [True, True, False],
                                   [False, False, True]])


def test_robosuite_nut_material_and_the_legacy_one(env):
    """SquareConfig.nut_material reaches every box of the nut: robosuite's density 100 makes a 16 g nut,
    the earlier scene's density 1000 one ten times heavier."""
    nut = env.object_body
    model = env.robot.mj_model
    assert model.body_mass[nut] == pytest.approx(0.0158, rel=0.03)
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == nut]
    assert len(geoms) == 5 and all(model.geom_condim[g] == 4 for g in geoms)
    np.testing.assert_allclose(model.geom_friction[geoms], [[0.95, 0.3, 0.1]] * 5)
    heavy = square.Square(square.SquareConfig(nut_material=(("density", "1000"),), drop_height=0.02))
    assert heavy.robot.mj_model.body_mass[nut] == pytest.approx(10 * model.body_mass[nut], rel=1e-4)
    with pytest.raises(ValueError, match="no body"):
        panda.load_scene(os.path.join(panda.ASSETS, "square.xml"), env.cfg.panda.base_pos, geom_attributes={"bolt": {}})

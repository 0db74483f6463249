"""The Square (nut assembly) port and its scripted demonstrator (CPU-sized)."""

import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import success_with_object_at

import sajax  # noqa: F401
from envs import panda, rotations, scripted, square
from experiments import square_stages

GRASP = scripted.PICK_AND_PLACE.index("at grasp")  # the demonstrator's plan's waypoint at its grasp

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


def test_stages_are_tallied_nested_from_the_nuts_paths(env):
    """square_stages.reached_stages: each stage counts the episodes whose nut got there while alive (a success
    also counts as in the success region, which it may leave between two reads); a stage is reached by no more
    episodes than the one before. (The demonstrator gets through every stage: its demos succeed, the smoke run.)"""
    rest, peg = 0.82 + square.NUT_HALF_HEIGHT, (0.23, 0.10)
    side, over, around = [-0.11, 0.17, rest + 0.1], [*peg, rest + 0.1], [*peg, rest + 0.005]
    table = [-0.11, 0.17, rest]
    paths = np.asarray([[table, side, over, around],  # placed
                        [table, side, over, over],  # held over the peg to the end
                        [table, side, over, over],  # lifted, then ended: over the peg only in the next episode
                        [table, table, table, table],  # never lifted
                        [table, side, over, table]])  # succeeded between two reads, its last read elsewhere
    alive = np.ones((4, 5), bool)
    alive[2:, 2] = False
    reached = square_stages.reached_stages(env, jnp.asarray(paths.swapaxes(0, 1), jnp.float32), alive,
                                           np.asarray([True, False, False, False, True]))
    assert reached == {"lifted": 0.8, "over the peg, lifted": 0.6, "in the success region": 0.4, "success": 0.4}
    values = list(reached.values())
    assert values == sorted(values, reverse=True)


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


def test_the_demonstrator_grasps_the_handle_clear_of_the_ring(env, states):
    """demo_plan closes on the middle of the handle's part outside the ring, so that the pads keep clear of
    the ring's side by as much as they stay inside the handle's end (at the handle's centre they kept
    1.25 mm, and a 10 deg or 10 mm grasp error put a pad on the ring: square.grasp_reach)."""
    model = env.robot.mj_model
    ring, handle, pad = model.geom("nut_side_px"), model.geom("nut_handle"), model.geom("left_pad")
    reach = square.grasp_reach(env)
    clear_of_ring = reach - pad.size[0] - (ring.pos[0] + ring.size[0])
    assert clear_of_ring > 0.008 and np.isclose(clear_of_ring, handle.pos[0] + handle.size[0] - reach - pad.size[0])
    state = jax.tree.map(lambda x: x[0], states)
    plan = square.demo_plan(env, jax.random.key(0), state)
    nut_pos, nut_quat = env.object_pose(state.physics)
    yaw = rotations.yaw_of(nut_quat)
    along, across = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
    np.testing.assert_allclose(plan.pos[GRASP, :2] - nut_pos[:2], reach * along, atol=1e-6)
    # square_stages.py --grasp-errors: the grasp displaced and turned as asked, the rest of the plan kept
    displaced = square.demo_plan(env, jax.random.key(0), state, grasp_error=jnp.array([0.01, 0.002, 0.003, 0.1]))
    np.testing.assert_allclose(displaced.pos[GRASP] - plan.pos[GRASP], [*(0.01 * along + 0.002 * across), 0.003], atol=1e-6)
    turn = rotations.quat_mul(displaced.quat[GRASP], rotations.quat_conj(plan.quat[GRASP]))
    assert np.isclose(abs(float(rotations.yaw_of(turn))), 0.1, atol=1e-5)
    over_peg = scripted.PICK_AND_PLACE.index("over goal")
    np.testing.assert_allclose(displaced.pos[over_peg:], plan.pos[over_peg:], atol=1e-6)  # carried to the peg as planned


def test_the_demonstrator_holds_the_nut_over_the_peg_before_lowering(env, states):
    """SquareConfig.demo_settle (default 9-12 steps) is the plan's hold over the peg (scripted.pick_and_place) of
    that many steps times the demo's pace; (0, 0) holds for no time; by default no wait at the grasp."""
    settled = scripted.PICK_AND_PLACE.index("settled")
    state = jax.tree.map(lambda x: x[0], states)
    assert env.cfg.demo_settle == (9.0, 12.0) and env.cfg.demo_dwell == (0.0, 0.0)
    plain = square.demo_plan(square.Square(dataclasses.replace(env.cfg, demo_settle=(0.0, 0.0))), jax.random.key(0),
                             state)
    held = square.demo_plan(env, jax.random.key(0), state)
    assert float(plain.arrive[settled] - plain.arrive[settled - 1]) == 0.0
    assert 9.0 * 0.85 <= float(held.arrive[settled] - held.arrive[settled - 1]) <= 12.0 * 1.2


def with_hand_at(env, physics, pos, quat):
    """``physics`` with the eef read at ``pos`` and the hand turned to ``quat`` (kinematics' outputs only)."""
    data = physics.data
    return physics.replace(data=data.replace(site_xpos=data.site_xpos.at[env.robot.eef_site].set(pos),
                                             xquat=data.xquat.at[env.robot.hand_body].set(quat)))


def test_grasp_offset_reads_back_the_demonstrators_grasp_error(env, states):
    """square.grasp_offset, which imitation.py reads where a policy closes the gripper, measures in demo_plan's
    grasp_error coordinates: a hand at a displaced plan's grasp reads that error, and a half turn more
    reads the same (the fingers are symmetric)."""
    state = jax.tree.map(lambda x: x[0], states)
    error = jnp.array([0.01, -0.002, 0.003, 0.1])
    plan = square.demo_plan(env, jax.random.key(0), state, grasp_error=error)
    offset = square.grasp_offset(env, with_hand_at(env, state.physics, plan.pos[GRASP], plan.quat[GRASP]))
    np.testing.assert_allclose(offset, error, atol=1e-5)
    half_turned = rotations.quat_mul(rotations.yaw_quat(jnp.pi), plan.quat[GRASP])
    np.testing.assert_allclose(square.grasp_offset(env, with_hand_at(env, state.physics, plan.pos[GRASP], half_turned)),
                               error, atol=1e-5)



def test_shaped_reward_reaches_the_handle_then_carries_the_nut_to_the_peg(env, states):
    """envs.shaping: 4 (1 - tanh 5 d) from the hand to the handle's grasp point, 8 (1 - tanh 5 d) from the nut to
    its place around the peg while the hand holds it (within 2 cm), 10 x the sparse success; float64 reference."""
    from envs import shaping

    state = jax.tree.map(lambda x: x[0], states)
    reward = shaping.shaped_reward(env)
    yaw = float(rotations.yaw_of(env.object_pose(state.physics)[1]))
    handle = np.array([np.cos(yaw), np.sin(yaw), 0.0]) * square.grasp_reach(env)
    placed = np.array([0.23, 0.10, 0.82 + square.NUT_HALF_HEIGHT])

    def shaped(hand, nut, success=0.0):
        physics = with_hand_at(env, state.physics, jnp.asarray(hand, jnp.float32), env.robot.eef_quat(state.physics))
        physics = physics.replace(data=physics.data.replace(
            xpos=physics.data.xpos.at[env.object_body].set(jnp.asarray(nut, jnp.float32))))
        return float(reward(state, state.replace(physics=physics, reward=jnp.float32(success))))

    def expected(hand, nut, success=0.0):
        to_grasp, to_goal = np.linalg.norm(hand - (nut + handle)), np.linalg.norm(nut - placed)
        return 4 * (1 - np.tanh(5 * to_grasp)) + 8 * (to_grasp < 0.02) * (1 - np.tanh(5 * to_goal)) + 10 * success

    nut = np.asarray(env.object_pose(state.physics)[0], np.float64)
    cases = [(nut + handle + [0.0, 0.0, 0.2], nut),  # the hand 20 cm above the handle: reach only
             (nut + [0.0, 0.0, 0.005], nut),  # over the nut's centre, not its handle: not held
             (nut + handle + [0.0, 0.0, 0.005], nut),  # at the handle: held, the nut far from the peg
             (placed + handle + [0.0, 0.0, 0.1], placed + [0.0, 0.0, 0.1]),  # held 10 cm above its place
             (placed + handle, placed, 1.0)]  # the nut placed and released: the success on top
    values = [shaped(*case) for case in cases]
    np.testing.assert_allclose(values, [expected(*case) for case in cases], rtol=1e-5, atol=1e-5)
    assert values == sorted(values)

"""The Can (pick and place) port and its scripted demonstrator (CPU-sized)."""

import dataclasses
import functools

import jax
import numpy as np
import pytest
from conftest import success_with_object_at

import sajax  # noqa: F401
from envs import can, scripted

NUM = 4


@pytest.fixture(scope="module")
def env():
    return can.Can()


@pytest.fixture(scope="module")
def states(env):
    return jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), NUM))


def test_reset_matches_robosuite_can(env, states):
    obs = np.asarray(states.obs)
    assert obs.shape == (NUM, 23) and np.isfinite(obs).all()
    pos = obs[:, :3]
    assert ((pos[:, 0] >= -0.0104) & (pos[:, 0] <= 0.2104)).all() and ((pos[:, 1] >= -0.4104) & (pos[:, 1] <= -0.0896)).all()
    np.testing.assert_allclose(pos[:, 2], 0.82 + 0.04 + 0.001, atol=1e-6)  # standing on bin 1's floor
    np.testing.assert_allclose(env.robot.mj_model.body_pos[env.robot.mj_model.body("link0").id], [-0.5, -0.1, 0.912])


def test_can_and_bins_as_robosuite_s(env):
    """robosuite's can.xml material (a 16 g can, condim 4) and bin 2's two dividers."""
    model = env.robot.mj_model
    can_geom = model.geom("can")
    assert abs(model.body_mass[model.body("can").id] - 100 * np.pi * 0.025 ** 2 * 0.08) < 2e-3  # a 12-gon, not a cylinder
    assert can_geom.condim[0] == 4
    np.testing.assert_allclose(can_geom.friction, [0.95, 0.3, 0.1])
    np.testing.assert_allclose(can_geom.solimp[:3], [0.998, 0.998, 0.001])
    for name in ("bin2_x_divider", "bin2_y_divider"):
        np.testing.assert_allclose(model.geom(name).pos[:2], [0.1, 0.28])


def test_success_is_the_goal_quadrant_with_the_gripper_away(env, states):
    success_with_can_at = success_with_object_at(env, states)

    assert np.asarray(success_with_can_at([0.2, 0.4, 0.861])).all()
    assert not np.asarray(success_with_can_at([0.05, 0.4, 0.861])).any()  # bin 2, but the wrong quadrant
    assert not np.asarray(success_with_can_at([0.2, 0.4, 0.95])).any()  # above the bin
    assert not np.asarray(success_with_can_at(np.asarray(states.obs[0, 14:17]))).all()  # in the gripper


def test_scripted_demos_succeed(env):
    demos, stats = scripted.make_demos(env, functools.partial(can.demo_plan, env), 6, seed=0, max_steps=can.DEMO_MAX_STEPS, batch=6,
                                       progress=False)
    assert stats["success_rate"] >= 0.8, stats
    assert 100 <= stats["mean_length"] <= 165, stats  # robomimic's proficient-human Can demos: ~116 steps, + the hold
    for demo in demos:
        assert np.abs(np.diff(demo["actions"][:, :6], axis=0)).max() < 0.3


def test_demonstrator_holds_close_and_drop_margin(env, states):
    """CanConfig.demo_hover, demo_dwell and demo_settle give the demonstrator's plan its hold above the can, its
    wait at the grasp and its hold over the goal (scripted.pick_and_place; only the first by default);
    demo_close sets how long the gripper closes; demo_drop_margin keeps the drop point that far inside the goal
    quadrant."""
    waypoint = scripted.PICK_AND_PLACE.index
    state = jax.tree.map(lambda x: x[0], states)
    key = jax.random.PRNGKey(3)
    assert env.cfg.demo_hover == (14.0, 16.0) and env.cfg.demo_dwell == env.cfg.demo_settle == (0.0, 0.0)
    bare = can.Can(dataclasses.replace(env.cfg, demo_hover=(0.0, 0.0)))
    held = can.Can(dataclasses.replace(env.cfg, demo_hover=(4.0, 4.0), demo_dwell=(6.0, 6.0), demo_settle=(10.0, 10.0),
                                       demo_drop_margin=0.07))
    plan, plan_held = can.demo_plan(bare, key, state), can.demo_plan(held, key, state)
    for name, steps in (("hovered", 4.0), ("dwelt", 6.0), ("settled", 10.0)):
        assert float(plan.arrive[waypoint(name)] - plan.arrive[waypoint(name) - 1]) == 0.0
        hold = float(plan_held.arrive[waypoint(name)] - plan_held.arrive[waypoint(name) - 1])
        assert 0.85 * steps <= hold <= 1.2 * steps  # times the pace
    slow = can.demo_plan(can.Can(dataclasses.replace(bare.cfg, demo_close=(20.0, 20.0))), key, state)
    closing = float(slow.arrive[waypoint("closed")] - slow.arrive[waypoint("dwelt")])
    assert 17.0 <= closing <= 24.0 and closing > float(plan.arrive[waypoint("closed")] - plan.arrive[waypoint("dwelt")])
    drop = np.asarray(plan_held.pos[waypoint("lowered"), :2])
    low, high = np.asarray(env.cfg.goal_low[:2]), np.asarray(env.cfg.goal_high[:2])
    assert (drop >= low + 0.07 - 1e-6).all() and (drop <= high - 0.07 + 1e-6).all()

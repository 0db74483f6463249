"""The pick-and-place plan Can's and Square's demonstrators share (envs/scripted.py: pick_and_place)."""

import jax
import jax.numpy as jnp
import numpy as np

from envs import rotations, scripted

WAYPOINT = {name: i for i, name in enumerate(scripted.PICK_AND_PLACE)}
HOME = jnp.asarray([1.0, 0.0, 0.0, 0.0])


def plan(hover=(0.0, 0.0), dwell=(0.0, 0.0), settle=(0.0, 0.0)):
    point = lambda x, y, z: jnp.asarray([x, y, z], jnp.float32)  # noqa: E731
    durations = jnp.asarray([20.0, 12.0, 8.0, 14.0, 30.0, 14.0, 7.0, 10.0])
    return scripted.pick_and_place(jax.random.key(0), jnp.float32(1.0), durations, (point(0, 0, 1.2), HOME),
                                   point(0, 0, 1.0), point(0, 0, 0.9), point(0, 0, 1.1), point(0.3, 0, 1.1),
                                   point(0.3, 0, 0.9), point(0.3, 0, 1.0), grasp_quat=HOME,
                                   place_quat=rotations.yaw_quat(jnp.pi / 4), hover=hover, dwell=dwell,
                                   settle=settle)


def targets(p, steps):
    return np.stack([np.asarray(scripted.target_at(p, jnp.float32(t))) for t in steps])


def test_the_holds_pause_the_same_motion_where_they_are_named():
    """A hover holds above the object, a dwell waits at the grasp with the gripper open, a settle over the goal
    holding the object, each for its drawn steps (times the pace, here 1); before and after it the plan is the
    one without holds, shifted."""
    plain, held = plan(), plan(hover=(4.0, 4.0), dwell=(6.0, 6.0), settle=(10.0, 10.0))
    assert len(scripted.PICK_AND_PLACE) == plain.pos.shape[0] == plain.grip.shape[0]
    np.testing.assert_array_equal(held.pos, plain.pos)
    assert float(plain.arrive[WAYPOINT["dwelt"]] - plain.arrive[WAYPOINT["at grasp"]]) == 0.0
    assert float(held.arrive[WAYPOINT["hovered"]] - held.arrive[WAYPOINT["above"]]) == 4.0
    assert float(held.arrive[WAYPOINT["dwelt"]] - held.arrive[WAYPOINT["at grasp"]]) == 6.0
    assert float(held.arrive[WAYPOINT["settled"]] - held.arrive[WAYPOINT["over goal"]]) == 10.0
    above = float(plain.arrive[WAYPOINT["above"]])
    at_grasp, over_goal = float(plain.arrive[WAYPOINT["at grasp"]]), float(plain.arrive[WAYPOINT["over goal"]])
    steps = np.arange(0.25, float(plain.arrive[-1]) + 5.0, 0.5)  # off the waypoints, where the gripper switches
    shift = 4.0 * (steps > above) + 6.0 * (steps > at_grasp) + 10.0 * (steps > over_goal)
    np.testing.assert_allclose(targets(held, steps + shift), targets(plain, steps), atol=1e-5)
    hovering = targets(held, above + np.arange(0.5, 4.0, 0.5))
    np.testing.assert_allclose(hovering[:, :3], np.tile([0.0, 0.0, 1.0], (7, 1)), atol=1e-6)  # still, above
    assert (hovering[:, 6] == -1.0).all()
    dwelling = targets(held, at_grasp + 4.0 + np.arange(0.5, 6.0, 0.5))
    np.testing.assert_allclose(dwelling[:, :3], np.tile([0.0, 0.0, 0.9], (11, 1)), atol=1e-6)  # still, at the grasp
    assert (dwelling[:, 6] == -1.0).all()  # open
    settling = targets(held, over_goal + 10.0 + np.arange(0.5, 10.0, 0.5))
    np.testing.assert_allclose(settling[:, :3], np.tile([0.3, 0.0, 1.1], (19, 1)), atol=1e-6)
    assert (settling[:, 6] == 1.0).all()  # holding


def test_the_hand_turns_to_the_placing_orientation_on_the_carry():
    p = plan()
    np.testing.assert_array_equal(p.quat[1:WAYPOINT["lifted"] + 1], np.tile(HOME, (WAYPOINT["lifted"], 1)))
    np.testing.assert_allclose(p.quat[WAYPOINT["over goal"]:], np.tile(rotations.yaw_quat(jnp.pi / 4), (5, 1)))
    assert list(np.asarray(p.grip)) == [-1.0] * 5 + [1.0] * 5 + [-1.0] * 2  # closed from the close to the release

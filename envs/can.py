"""robosuite's PickPlaceCan in MJX: carry a can from bin 1 into its quadrant of bin 2 and let go.

Shapes:
    obs (23,) in robomimic's low-dim order: object = can_pos (3), can_quat (4, xyzw), can pose in the eef
        frame (pos 3, quat 4 xyzw); robot0_eef_pos (3); robot0_eef_quat (4, xyzw); robot0_gripper_qpos (2)
    action (7,): absolute eef position (3), axis-angle (3), gripper (+1 close, -1 open), world frame

Success (robosuite's): the can's centre inside bin 2's far quadrant (x in (0.1, 0.295), y in (0.28, 0.525),
z in (0.80, 0.90)) and the gripper more than 0.0424 m away from it.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from envs import scripted
from envs.core import State
from envs.panda import PandaConfig, PandaPhysics, PandaTask

OBS_SPLITS = (14, 3, 4, 2)
CAN_HALF_HEIGHT = 0.04
DEMO_MAX_STEPS = 220  # a demo's recording length: the slowest demos take about 200 steps
GRASP_ABOVE_CENTRE = 0.005  # m: where the demonstrator closes the gripper, above the can's centre


@dataclasses.dataclass(frozen=True)
class CanConfig:
    panda: PandaConfig = PandaConfig(base_pos=(-0.5, -0.1, 0.912))
    floor_height: float = 0.82  # both bins' floors
    # robosuite's placement in bin 1 (centre (0.1, -0.25), 0.39 x 0.49): 0.05 in from each side and the can's
    # horizontal radius (0.0354, its horizontal_radius_site) more
    can_x: tuple[float, float] = (-0.0104, 0.2104)
    can_y: tuple[float, float] = (-0.4104, -0.0896)
    # robosuite's can.xml: density 100 (15 g for this 12-sided prism, about 16 g for robosuite's mesh); its solref
    # time constant 0.001 is below two physics steps, where MuJoCo (and MJX) raise it to two steps, as in robosuite
    can_material: tuple[tuple[str, str], ...] = (("density", "100"), ("friction", "0.95 0.3 0.1"), ("condim", "4"),
                                                 ("solref", "0.001 1"), ("solimp", "0.998 0.998 0.001"))
    goal_low: tuple[float, float, float] = (0.1, 0.28, 0.80)
    goal_high: tuple[float, float, float] = (0.295, 0.525, 0.90)
    release_distance: float = 0.0424
    wall_top: float = 0.92
    time_limit: int = 400
    # the demonstrator's DART noise (square.SquareConfig's): targets executed displaced by a smooth noise of
    # these stds (m, rad), the plan's recorded; between these pairs of demo_plan's waypoints
    # (scripted.PICK_AND_PLACE: 0 the start, 3 the hand at its grasp, 6 the can lifted, 7 over the goal); (0, 0)
    # plays the plan as is. With the obs encoder, No-Accel's pre-trained success 0.929 -> 0.955 (4 seeds x 400
    # rollouts, docs/RESULTS.md)
    demo_noise: tuple[float, float] = (0.01, 0.17)
    demo_noise_windows: tuple[tuple[int, int], ...] = ((0, 3),)
    # control steps (drawn in this range at speed 1, times the demo's pace) the demonstrator holds the can over
    # the goal before lowering it (waypoint 8), as Square's demonstrator over the peg; (0, 0): no hold
    demo_settle: tuple[float, float] = (0.0, 0.0)
    # m inside the goal quadrant's sides where the demonstrator drops the can: played faster, the hand lags its
    # target and cuts the carry's corner inward, and a can lowered near bin 2's dividers lands on one
    demo_drop_margin: float = 0.04
    # control steps (drawn in this range at speed 1, times the demo's pace) the demonstrator takes to close the
    # gripper on the can before lifting it; the gripper needs about 4, and a tempo-3 chunk of the demos
    # compresses 8-10 to 3
    demo_close: tuple[float, float] = (8.0, 10.0)
    # control steps (drawn in this range at speed 1, times the demo's pace) the demonstrator waits at the grasp,
    # gripper open, before closing it: played faster, the hand lags its descending target and the fingers would
    # close above the grasp; (0, 0): none, the close starts as the target arrives
    demo_dwell: tuple[float, float] = (0.0, 0.0)
    # control steps (the same way) the demonstrator holds above the can before descending: played faster (what
    # SpeedAug trains on), the hand arrives late over the can, overshoots it along x and closes off its centre,
    # and the can slips out on the carry. With the hold the demos replayed at tempo 2 succeed in 0.96 instead of
    # 0.83 and SpeedAug's pre-trained policies in 0.96 instead of 0.83 (4 seeds x 400 rollouts, No-Accel's
    # unchanged at 0.95; docs/RESULTS.md), for demos about 15 steps longer; (0, 0): none
    demo_hover: tuple[float, float] = (14.0, 16.0)


def default_config() -> CanConfig:
    return CanConfig()


class Can(PandaTask):
    scene = "can.xml"
    object_name = "can"

    def __init__(self, cfg: CanConfig | None = None):
        super().__init__(cfg or default_config())

    def geom_attributes(self) -> dict[str, dict[str, str]]:
        return {self.object_name: dict(self.cfg.can_material)}

    def place(self, key: jax.Array, physics: PandaPhysics) -> PandaPhysics:
        cfg = self.cfg
        pose = self.random_flat_pose(key, cfg.can_x, cfg.can_y, cfg.floor_height + CAN_HALF_HEIGHT + 0.001)
        return self.with_object_pose(physics, *pose)

    def object_obs(self, physics: PandaPhysics) -> jax.Array:
        return self.object_in_eef(physics)

    def success(self, physics: PandaPhysics) -> jax.Array:
        pos, _ = self.object_pose(physics)
        inside = jnp.all((pos > jnp.asarray(self.cfg.goal_low)) & (pos < jnp.asarray(self.cfg.goal_high)))
        return inside & self.released(physics, self.cfg.release_distance)

    def goal_position(self, physics: PandaPhysics) -> jax.Array:
        """The goal quadrant's centre, the can standing on bin 2's floor."""
        low, high = jnp.asarray(self.cfg.goal_low), jnp.asarray(self.cfg.goal_high)
        return jnp.concatenate([(low[:2] + high[:2]) / 2, jnp.asarray([self.cfg.floor_height + CAN_HALF_HEIGHT])])


PHASES = ("lifted", "over the goal quadrant, lifted", "in the goal region")
LIFTED = 0.05  # m of can above its resting height that count as lifted


def phases(env: Can, pos: jax.Array) -> jax.Array:
    """Which of PHASES the can's position (..., 3) is in (..., 3): a rollout has reached a phase if any of its
    steps is in it."""
    low, high = jnp.asarray(env.cfg.goal_low), jnp.asarray(env.cfg.goal_high)
    lifted = pos[..., 2] - (env.cfg.floor_height + CAN_HALF_HEIGHT) > LIFTED
    over_goal = jnp.all((pos[..., :2] > low[:2]) & (pos[..., :2] < high[:2]), axis=-1)
    return jnp.stack([lifted, lifted & over_goal, jnp.all((pos > low) & (pos < high), axis=-1)], axis=-1)


def goal_box(env: Can) -> tuple[tuple[float, float], tuple[float, float]]:
    """The (x, y) corners, low and high, of where the can's centre must be over: the goal quadrant."""
    return tuple(env.cfg.goal_low[:2]), tuple(env.cfg.goal_high[:2])


def demo_plan(env: Can, key: jax.Array, state: State, speed: float = 1.0) -> scripted.Plan:
    """Above the can (a hold there, ``CanConfig.demo_hover``), down, wait there (``CanConfig.demo_dwell``), close,
    lift over the walls, carry to a point of the goal quadrant, hold there (``CanConfig.demo_settle``), lower,
    open, leave: ``scripted.pick_and_place``.

    About 145 steps at speed 1 (robomimic's proficient-human Can demos: about 116; the hold above the can adds
    15). The can is round: the grasp keeps the home orientation. Per demo: pace in [0.85, 1.2], segment
    durations and the drop point drawn.
    """
    keys = jax.random.split(key, 4)
    pace = scripted.pace(keys[0], speed)
    # approach, descend, close, lift, carry, lower, release, leave
    close_low, close_high = env.cfg.demo_close
    durations = scripted.segment_durations(keys[1], pace, low=(20.0, 12.0, close_low, 14.0, 30.0, 14.0, 7.0, 10.0),
                                           high=(26.0, 16.0, close_high, 18.0, 38.0, 18.0, 9.0, 12.0),
                                           min_steps=(0, 0, 4, 0, 0, 0, 3, 0))
    hover_height = jax.random.uniform(keys[2], (), jnp.float32, 0.06, 0.09)
    goal_low, goal_high = jnp.asarray(env.cfg.goal_low), jnp.asarray(env.cfg.goal_high)
    margin = env.cfg.demo_drop_margin
    drop_xy = jax.random.uniform(keys[3], (2,), jnp.float32, goal_low[:2] + margin, goal_high[:2] - margin)
    home = jnp.asarray(env.robot.home_quat)
    physics = state.physics
    can = env.object_pose(physics)[0]
    grasp = can + jnp.array([0.0, 0.0, GRASP_ABOVE_CENTRE])
    above = grasp + jnp.array([0.0, 0.0, 1.0]) * hover_height
    carry_z = env.cfg.wall_top + CAN_HALF_HEIGHT + 0.06  # the can's bottom clears the bin walls
    lifted = grasp.at[2].set(carry_z)
    over_goal = jnp.concatenate([drop_xy, jnp.array([carry_z])])
    dropped = over_goal.at[2].set(env.cfg.floor_height + CAN_HALF_HEIGHT + 0.01)
    left = dropped + jnp.array([0.0, 0.0, 0.08])
    start = env.robot.eef_pos(physics), scripted.same_hemisphere(env.robot.eef_quat(physics), home)
    return scripted.pick_and_place(key, pace, durations, start, above, grasp, lifted, over_goal, dropped, left,
                                   grasp_quat=home, place_quat=home, hover=env.cfg.demo_hover,
                                   dwell=env.cfg.demo_dwell, settle=env.cfg.demo_settle)


GRASP_OFFSET = ("x", "y", "up")


def grasp_offset(env: Can, physics: PandaPhysics, target: jax.Array | None = None) -> jax.Array:
    """The hand against the demonstrator's grasp of the can where it stands (3,): x, y, up (m), read where a
    policy closes the gripper (experiments/imitation.py); with an action ``target`` (7,), the position it
    commands instead of the hand's."""
    hand = env.robot.eef_pos(physics) if target is None else target[:3]
    return hand - env.object_pose(physics)[0] - jnp.array([0.0, 0.0, GRASP_ABOVE_CENTRE])


def make_demos(num_demos: int, seed: int = 0, *, cfg: CanConfig | None = None, speed: float = 1.0,
               progress: bool = True) -> tuple[list[dict], dict]:
    env = Can(cfg)
    return scripted.make_demos(env, functools.partial(demo_plan, env), num_demos, seed, max_steps=DEMO_MAX_STEPS, speed=speed,
                               progress=progress, noise=env.cfg.demo_noise, noise_windows=env.cfg.demo_noise_windows)

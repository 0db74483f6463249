"""robosuite's NutAssemblySquare in MJX: pick the square nut by its handle and drop it over the square peg.

Shapes:
    obs (23,) in robomimic's low-dim order: object = nut_pos (3), nut_quat (4, xyzw), nut pose in the eef
        frame (pos 3, quat 4 xyzw); robot0_eef_pos (3); robot0_eef_quat (4, xyzw); robot0_gripper_qpos (2)
    action (7,): absolute eef position (3), axis-angle (3), gripper (+1 close, -1 open), world frame

Success (robosuite's): the nut's centre within 3 cm of the peg in x and y, below 5 cm above the table,
and the gripper more than 0.0424 m away from it.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from envs import rotations, scripted
from envs.core import State
from envs.panda import PandaConfig, PandaPhysics, PandaTask

OBS_SPLITS = (14, 3, 4, 2)
NUT_HALF_HEIGHT = 0.01
GRASP_HEIGHT = NUT_HALF_HEIGHT + 0.005  # the demonstrator's grasp above the table: the pads' lower edge 6 mm above it
# what demo_plan does: bump it where a change to the demonstrator changes its demos, so that demo files made
# before are not read (sajax.experiment.demo_fingerprint); 2: the grasp moved to the handle's free middle
DEMONSTRATOR_VERSION = 2
DEMO_MAX_STEPS = 260  # the longest scripted demo (pace 1.2, every segment at its longest) is about 230 steps


@dataclasses.dataclass(frozen=True)
class SquareConfig:
    panda: PandaConfig = PandaConfig(base_pos=(-0.56, 0.0, 0.912))
    table_height: float = 0.82
    peg_xy: tuple[float, float] = (0.23, 0.10)
    nut_x: tuple[float, float] = (-0.115, -0.11)
    nut_y: tuple[float, float] = (0.11, 0.225)
    # robosuite's placement: the nut's bottom_site (0.05 below its centre) at 0.02 above the table, so its lower
    # face starts 0.06 above the table and the nut falls onto it
    drop_height: float = 0.06
    # robosuite's square-nut.xml: on every box of the nut (its handle side has friction 0.2 torsional; all 0.1 here)
    nut_material: tuple[tuple[str, str], ...] = (("density", "100"), ("friction", "0.95 0.3 0.1"), ("condim", "4"),
                                                 ("solref", "0.02 1"), ("solimp", "0.998 0.998 0.001"))
    on_peg_xy: float = 0.03
    on_peg_height: float = 0.05
    release_distance: float = 0.0424  # robosuite: 1 - tanh(10 d) < 0.6
    time_limit: int = 400
    # the demonstrator's (demo_plan's): where it closes on the handle, m from the nut's centre along its x axis;
    # None: the middle of the handle's part outside the ring (grasp_reach)
    grasp_reach: float | None = None
    # the demonstrator's: its targets executed displaced by a smooth noise of these stds (m, rad) while the
    # demos record the undisplaced ones (scripted.make_recorder's noise: DART), so that the demos show the
    # way back to the plan: the unlifted grasps of SpeedAug's pre-trained policy go from 0.19 to 0.02 of its
    # rollouts (docs/RESULTS.md); (0, 0) plays the plan as is
    demo_noise: tuple[float, float] = (0.01, 0.17)
    # where that noise runs: between these pairs of demo_plan's waypoints (scripted.PICK_AND_PLACE; 0 the start,
    # 3 the hand at its grasp, 6 the nut lifted, 7 over the peg). By default up to the grasp only: the grasp and
    # the placing need millimetres and degrees (with 1 cm and 10 deg of noise throughout, 102 of 220 demos succeeded)
    demo_noise_windows: tuple[tuple[int, int], ...] = ((0, 3),)
    # control steps (drawn in this range at speed 1, times the demo's pace) the demonstrator holds the nut over
    # the peg before lowering it (waypoint 8), so that its swing from the carry dies down; (0, 0): no hold.
    # Played twice as fast without it, 36 % of its placings succeed, with it 75 %; SpeedAug's pre-trained
    # policy succeeds in 0.88 of its rollouts instead of 0.69, none left holding the nut on the peg's top
    # (1 seed, 64 rollouts; docs/RESULTS.md)
    demo_settle: tuple[float, float] = (9.0, 12.0)
    # control steps (the same way) the demonstrator holds above the handle before descending, and waits at the
    # grasp, gripper open, before closing it (can.CanConfig's)
    demo_hover: tuple[float, float] = (0.0, 0.0)
    demo_dwell: tuple[float, float] = (0.0, 0.0)


def default_config() -> SquareConfig:
    return SquareConfig()


class Square(PandaTask):
    scene = "square.xml"
    object_name = "nut"

    def __init__(self, cfg: SquareConfig | None = None):
        super().__init__(cfg or default_config())
        self.peg_xy = jnp.asarray(self.cfg.peg_xy, jnp.float32)

    def geom_attributes(self) -> dict[str, dict[str, str]]:
        return {self.object_name: dict(self.cfg.nut_material)}

    def place(self, key: jax.Array, physics: PandaPhysics) -> PandaPhysics:
        cfg = self.cfg
        pose = self.random_flat_pose(key, cfg.nut_x, cfg.nut_y, cfg.table_height + NUT_HALF_HEIGHT + cfg.drop_height)
        return self.with_object_pose(physics, *pose)

    def object_obs(self, physics: PandaPhysics) -> jax.Array:
        return self.object_in_eef(physics)

    def success(self, physics: PandaPhysics) -> jax.Array:
        cfg = self.cfg
        pos, _ = self.object_pose(physics)
        on_peg = (jnp.all(jnp.abs(pos[:2] - self.peg_xy) < cfg.on_peg_xy)
                  & (pos[2] < cfg.table_height + cfg.on_peg_height))
        return on_peg & self.released(physics, cfg.release_distance)

    def goal_position(self, physics: PandaPhysics) -> jax.Array:
        """Around the peg, the nut lying on the table."""
        return jnp.concatenate([self.peg_xy, jnp.asarray([self.cfg.table_height + NUT_HALF_HEIGHT])])

    def grasp_point(self, physics: PandaPhysics) -> jax.Array:
        """Where demo_plan closes on the handle (grasp_reach along it from the nut's centre), at the nut's height."""
        pos, quat = self.object_pose(physics)
        return pos + grasp_reach(self) * handle_axes(rotations.yaw_of(quat))[0]


PHASES = ("lifted", "over the peg, lifted", "in the success region")
# m of nut above its resting height that count as lifted: above the 6 cm it is dropped from at reset, which
# would otherwise count every rollout lifted at its first step
LIFTED = 0.08


def phases(env: Square, pos: jax.Array) -> jax.Array:
    """Which of PHASES the nut's position (..., 3) is in (..., 3): a rollout has reached a phase if any of its
    steps is in it. Where pre-trained policies fail: before the grasp, on the way to the peg, or in the descent."""
    height = pos[..., 2] - (env.cfg.table_height + NUT_HALF_HEIGHT)
    over_peg = jnp.max(jnp.abs(pos[..., :2] - env.peg_xy), axis=-1) < env.cfg.on_peg_xy
    lifted = height > LIFTED
    return jnp.stack([lifted, lifted & over_peg, over_peg & (pos[..., 2] < env.cfg.table_height + env.cfg.on_peg_height)],
                     axis=-1)


def goal_box(env: Square) -> tuple[tuple[float, float], tuple[float, float]]:
    """The (x, y) corners, low and high, of where the nut's centre must be over: around the peg."""
    (x, y), r = env.cfg.peg_xy, env.cfg.on_peg_xy
    return (x - r, y - r), (x + r, y + r)


def grasp_reach(env: Square) -> float:
    """How far from the nut's centre, along its x axis, the demonstrator closes on the handle (m):
    ``SquareConfig.grasp_reach``, by default the middle of the handle's part outside the ring, where the pads
    (18 mm along the handle) keep 8.75 mm from the ring's side; at the handle's centre (54 mm) they kept
    1.25 mm. With its grasp displaced and not corrected (square_stages.py --grasp-errors, 32 episodes), the
    demonstrator lifts the nut with its wrist turned 10 deg in 32 of 32 episodes (at the centre: 11) and with
    its grasp 10 mm toward the ring in 28 (at the centre: 1): a policy's small grasp error no longer puts a
    pad on the ring."""
    if env.cfg.grasp_reach is not None:
        return env.cfg.grasp_reach
    model = env.robot.mj_model
    ring, handle = model.geom("nut_side_px"), model.geom("nut_handle")
    return float((ring.pos[0] + ring.size[0] + handle.pos[0] + handle.size[0]) / 2)


def handle_axes(nut_yaw: jax.Array) -> tuple[jax.Array, jax.Array]:
    """World directions (3,) along the nut's handle (its x axis) and across it, for a nut lying flat at ``nut_yaw``:
    the frame of demo_plan's grasp and of grasp_offset."""
    return (jnp.stack([jnp.cos(nut_yaw), jnp.sin(nut_yaw), 0.0]), jnp.stack([-jnp.sin(nut_yaw), jnp.cos(nut_yaw), 0.0]))


def demo_plan(env: Square, key: jax.Array, state: State, speed: float = 1.0,
              grasp_error: jax.Array | None = None) -> scripted.Plan:
    """Above the handle (a hold there, ``SquareConfig.demo_hover``), grasp (after a wait, ``SquareConfig.demo_dwell``),
    lift over the peg's top, carry the ring over the peg (turned square to it), hold it there
    (``SquareConfig.demo_settle``), lower, open: ``scripted.pick_and_place``.

    About 150 steps at speed 1 (robomimic's proficient-human Square demos: ~151). Per demo: an overall pace
    in [0.85, 1.2] and each segment's duration drawn; the gripper's closing and opening keep their physical
    minimum at any speed. ``grasp_error`` (4,): the grasp displaced along the handle, across it, up (m) and
    turned (rad), uncorrected afterwards: how precise a policy's grasp must be (square_stages.py).
    """
    error = jnp.zeros(4) if grasp_error is None else grasp_error
    keys = jax.random.split(key, 3)
    pace = scripted.pace(keys[0], speed)
    # approach, descend, close, lift, carry, lower, release, leave
    durations = scripted.segment_durations(keys[1], pace, low=(28.0, 18.0, 10.0, 20.0, 38.0, 24.0, 8.0, 6.0),
                                           high=(35.0, 23.0, 12.0, 25.0, 48.0, 30.0, 10.0, 8.0),
                                           min_steps=(0, 0, 4, 0, 0, 0, 3, 0))
    hover_height = jax.random.uniform(keys[2], (), jnp.float32, 0.06, 0.09)
    home = jnp.asarray(env.robot.home_quat)
    physics = state.physics
    nut_pos, nut_quat = env.object_pose(physics)
    nut_yaw = rotations.yaw_of(nut_quat)
    reach = grasp_reach(env)
    along, across = handle_axes(nut_yaw)
    handle = nut_pos + (reach + error[0]) * along + error[1] * across
    # close across the handle (along the nut's y axis); the gripper is symmetric under half turns
    grasp_turn = env.robot.grasp_turn(nut_yaw + jnp.pi / 2, jnp.pi)
    # the carried ring turns with the hand: turn it square to the peg (any quarter turn fits), choosing the
    # quarter turn that brings the hand back within 45 deg of home, far from the wrist's joint limits
    square_turn = jnp.mod(-nut_yaw + jnp.pi / 4, jnp.pi / 2) - jnp.pi / 4
    square_turn = square_turn - jnp.round((grasp_turn + square_turn) / (jnp.pi / 2)) * (jnp.pi / 2)
    grasp_quat = scripted.same_hemisphere(env.robot.turned_home(grasp_turn + error[3]), home)
    place_quat = scripted.same_hemisphere(env.robot.turned_home(grasp_turn + square_turn), home)
    placed_yaw = nut_yaw + square_turn
    peg = jnp.concatenate([env.peg_xy, jnp.zeros(1)])
    handle_over_peg = peg + reach * jnp.stack([jnp.cos(placed_yaw), jnp.sin(placed_yaw), 0.0])
    # the nut starts in the air and falls onto the table
    grasp = handle.at[2].set(env.cfg.table_height + GRASP_HEIGHT + error[2])
    above = grasp + jnp.array([0.0, 0.0, 1.0]) * hover_height
    carry_z = env.cfg.table_height + 0.2  # the peg's top is 0.13 above the table; the ring hangs below the hand
    lifted, over_peg = grasp.at[2].set(carry_z), handle_over_peg.at[2].set(carry_z)
    dropped = handle_over_peg.at[2].set(env.cfg.table_height + 0.035)  # the ring around the peg, near the table
    left = dropped + jnp.array([0.0, 0.0, 0.05])
    start = env.robot.eef_pos(physics), scripted.same_hemisphere(env.robot.eef_quat(physics), home)
    return scripted.pick_and_place(key, pace, durations, start, above, grasp, lifted, over_peg, dropped, left,
                                   grasp_quat=grasp_quat, place_quat=place_quat, hover=env.cfg.demo_hover,
                                   dwell=env.cfg.demo_dwell, settle=env.cfg.demo_settle)


GRASP_OFFSET = ("along", "across", "up", "turn")


def grasp_offset(env: Square, physics: PandaPhysics, target: jax.Array | None = None) -> jax.Array:
    """The hand against the demonstrator's grasp of the nut where it lies (4,): along the handle (+ away from
    the ring), across it, up (m) and the wrist's turn (rad, within +- pi/2: the fingers are symmetric under
    half turns). ``demo_plan``'s ``grasp_error`` coordinates: read where a policy closes the gripper, what its
    grasp got wrong, to set beside the errors the demonstrator's grasp tolerates (square_stages.py). With an
    action ``target`` (7,), the pose it commands instead of the hand's."""
    nut_pos, nut_quat = env.object_pose(physics)
    yaw = rotations.yaw_of(nut_quat)
    along, across = handle_axes(yaw)
    if target is None:
        hand, rotation = env.robot.eef_pos(physics), rotations.quat_to_mat(env.robot.eef_quat(physics))
    else:
        hand, rotation = target[:3], rotations.axis_angle_to_mat(target[3:6])
    closing = rotation[:, 1]  # the fingers slide along hand y
    # the demonstrator closes across the handle, along yaw + pi/2: the turn from there, wrapped to +- pi/2
    turn = jnp.mod(jnp.arctan2(closing[1], closing[0]) - yaw, jnp.pi) - jnp.pi / 2
    return jnp.stack([jnp.dot(hand - nut_pos, along) - grasp_reach(env), jnp.dot(hand - nut_pos, across),
                      hand[2] - env.cfg.table_height - GRASP_HEIGHT, turn])


def make_demos(num_demos: int, seed: int = 0, *, cfg: SquareConfig | None = None, speed: float = 1.0,
               progress: bool = True) -> tuple[list[dict], dict]:
    env = Square(cfg)
    return scripted.make_demos(env, functools.partial(demo_plan, env), num_demos, seed, max_steps=DEMO_MAX_STEPS,
                               speed=speed, progress=progress, noise=env.cfg.demo_noise,
                               noise_windows=env.cfg.demo_noise_windows)

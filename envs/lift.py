"""robosuite's Lift in MJX: lift a randomly sized, placed and turned cube 4 cm off the table.

Shapes:
    obs (19,) in robomimic's low-dim order: object = cube_pos (3), cube_quat (4, xyzw),
        gripper_to_cube_pos (3, eef - cube); robot0_eef_pos (3); robot0_eef_quat (4, xyzw); robot0_gripper_qpos (2)
    action (7,): absolute eef position (3), axis-angle (3), gripper (+1 close, -1 open), world frame
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco

from envs import rotations, scripted
from envs.core import State
from envs.panda import PandaConfig, PandaPhysics, PandaTask

OBS_SPLITS = (10, 3, 4, 2)
DEMO_MAX_STEPS = 100  # a demo's recording length: the slowest demos take about 62 steps


@dataclasses.dataclass(frozen=True)
class LiftConfig:
    panda: PandaConfig = PandaConfig(base_pos=(-0.56, 0.0, 0.912))
    table_height: float = 0.80
    cube_half_size: tuple[float, float] = (0.020, 0.022)  # uniform per axis
    cube_xy_range: float = 0.03  # cube centre x, y uniform in +- this
    lift_height: float = 0.04  # success: cube centre above the table top by more than this (z > 0.84)
    time_limit: int = 400


def default_config() -> LiftConfig:
    return LiftConfig()


class Lift(PandaTask):
    scene = "lift.xml"
    object_name = "cube"

    def __init__(self, cfg: LiftConfig | None = None):
        super().__init__(cfg or default_config())
        self.cube_geom = mujoco.mj_name2id(self.robot.mj_model, mujoco.mjtObj.mjOBJ_GEOM, "cube")

    def place(self, key: jax.Array, physics: PandaPhysics) -> PandaPhysics:
        cfg = self.cfg
        size_key, pose_key = jax.random.split(key)
        half = jax.random.uniform(size_key, (3,), jnp.float32, *cfg.cube_half_size)
        span = (-cfg.cube_xy_range, cfg.cube_xy_range)
        pose = self.random_flat_pose(pose_key, span, span, cfg.table_height + half[2])
        physics = physics.replace(geom_size=physics.geom_size.at[self.cube_geom].set(half))
        return self.with_object_pose(physics, *pose)

    def object_obs(self, physics: PandaPhysics) -> jax.Array:
        pos, quat = self.object_pose(physics)
        return jnp.concatenate([pos, rotations.wxyz_to_xyzw(quat), self.robot.eef_pos(physics) - pos])

    def success(self, physics: PandaPhysics) -> jax.Array:
        return self.object_pose(physics)[0][2] > self.cfg.table_height + self.cfg.lift_height

    def goal_position(self, physics: PandaPhysics) -> jax.Array:
        """Straight above where the cube is, 2 cm past the success height."""
        return self.object_pose(physics)[0].at[2].set(self.cfg.table_height + self.cfg.lift_height + 0.02)


def demo_plan(env: Lift, key: jax.Array, state: State, speed: float = 1.0) -> scripted.Plan:
    """Above the cube, down, close, lift: a careful operator's Lift demo (about 48 steps at speed 1).

    Per demo: an overall pace in [0.85, 1.2], each segment's duration drawn, a short pause before the descent,
    and the grasp turned to the nearest pair of cube faces.
    """
    keys = jax.random.split(key, 4)
    pace = scripted.pace(keys[0], speed)
    approach, descend, close, lift = scripted.segment_durations(keys[1], pace, low=(16.0, 10.0, 8.0, 13.0),
                                                                high=(21.0, 14.0, 10.0, 17.0), min_steps=(0, 0, 4, 0))
    pause = jax.random.uniform(keys[2], (), jnp.float32, 0.0, 4.0) * pace
    hover = jax.random.uniform(keys[3], (), jnp.float32, 0.06, 0.10)
    home = jnp.asarray(env.robot.home_quat)
    physics = state.physics
    cube = env.object_pose(physics)[0]
    # close across a pair of faces: the cube is symmetric under quarter turns
    cube_yaw = rotations.yaw_of(env.object_pose(physics)[1])
    grasp_quat = scripted.same_hemisphere(env.robot.turned_home(env.robot.grasp_turn(cube_yaw, jnp.pi / 2)), home)
    start_quat = scripted.same_hemisphere(env.robot.eef_quat(physics), home)
    above, grasp = cube + jnp.array([0.0, 0.0, 1.0]) * hover, cube + jnp.array([0.0, 0.0, 0.002])
    pos = jnp.stack([env.robot.eef_pos(physics), above, above, grasp, grasp, grasp + jnp.array([0.0, 0.0, 0.15])])
    quat = jnp.stack([start_quat] + [grasp_quat] * 5)
    grip = jnp.array([-1.0, -1.0, -1.0, -1.0, 1.0, 1.0])
    durations = jnp.stack([approach, pause, descend, close, lift])
    return scripted.Plan(pos=pos, quat=quat, grip=grip, arrive=scripted.arrivals(durations))


def make_demos(num_demos: int, seed: int = 0, *, cfg: LiftConfig | None = None, speed: float = 1.0,
               progress: bool = True) -> tuple[list[dict], dict]:
    env = Lift(cfg)
    return scripted.make_demos(env, functools.partial(demo_plan, env), num_demos, seed, max_steps=DEMO_MAX_STEPS, speed=speed,
                               progress=progress)

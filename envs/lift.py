"""robosuite's Lift in MJX: lift a randomly sized, placed and turned cube 4 cm off the table.

Shapes:
    obs (19,) in robomimic's low-dim order: object = cube_pos (3), cube_quat (4, xyzw),
        gripper_to_cube_pos (3, eef - cube); robot0_eef_pos (3); robot0_eef_quat (4, xyzw); robot0_gripper_qpos (2)
    action (7,): absolute eef position (3), axis-angle (3), gripper (+1 close, -1 open), world frame
"""

from __future__ import annotations

import dataclasses
import functools
import os

import jax
import jax.numpy as jnp
import mujoco

from envs import rotations, scripted
from envs.core import State, finish_step, strongly_typed
from envs.panda import ASSETS, Panda, PandaConfig, PandaPhysics, load_scene

OBS_KEYS = ("object", "robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos")
OBS_SPLITS = (10, 3, 4, 2)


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


class Lift:
    """Pure reset / step; vmap for batches; ``envs.core.step_chunk`` for chunks with auto-reset."""

    observation_size = 19
    action_size = 7

    def __init__(self, cfg: LiftConfig | None = None):
        self.cfg = cfg or default_config()
        self.time_limit = self.cfg.time_limit
        model = load_scene(os.path.join(ASSETS, "lift.xml"), self.cfg.panda.base_pos)
        self.robot = Panda(model, self.cfg.panda)
        self.cube_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "cube")
        self.cube_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "cube")
        self.cube_qpos = int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "cube")])
        self.qpos0 = jnp.asarray(model.qpos0, jnp.float32)

    def reset(self, key: jax.Array) -> State:
        cfg = self.cfg
        key, robot_key, size_key, xy_key, yaw_key = jax.random.split(key, 5)
        half = jax.random.uniform(size_key, (3,), jnp.float32, *cfg.cube_half_size)
        xy = jax.random.uniform(xy_key, (2,), jnp.float32, -cfg.cube_xy_range, cfg.cube_xy_range)
        yaw = jax.random.uniform(yaw_key, (), jnp.float32, 0.0, 2.0 * jnp.pi)
        cube = jnp.concatenate([xy, (cfg.table_height + half[2])[None], rotations.yaw_quat(yaw)])
        physics = self.robot.reset(robot_key, self.qpos0.at[self.cube_qpos:self.cube_qpos + 7].set(cube))
        physics = physics.replace(geom_size=physics.geom_size.at[self.cube_geom].set(half))
        return strongly_typed(State(physics=physics, obs=self.observe(physics), reward=jnp.float32(0.0),
                                    done=jnp.bool_(False), truncated=jnp.bool_(False), steps=jnp.int32(0), key=key,
                                    metrics={"success": jnp.float32(0.0)}))

    def step(self, state: State, action: jax.Array) -> State:
        physics = self.robot.control_step(state.physics, action.astype(jnp.float32))
        lifted = self.cube_pos(physics)[2] > self.cfg.table_height + self.cfg.lift_height
        return finish_step(self, state, physics, self.observe(physics), lifted)

    def cube_pos(self, physics: PandaPhysics) -> jax.Array:
        return physics.data.xpos[self.cube_body]

    def observe(self, physics: PandaPhysics) -> jax.Array:
        cube_pos = self.cube_pos(physics)
        cube_quat = rotations.wxyz_to_xyzw(physics.data.xquat[self.cube_body])
        eef_to_cube = self.robot.eef_pos(physics) - cube_pos
        return jnp.concatenate([cube_pos, cube_quat, eef_to_cube, self.robot.robot_obs(physics)])


def demo_plan(env: Lift, key: jax.Array, state: State, speed: float = 1.0) -> scripted.Plan:
    """Above the cube, down, close, lift: a careful operator's Lift demo (about 48 steps at speed 1).

    Per demo: an overall pace in [0.85, 1.2], each segment's duration drawn, a short pause before the descent,
    and the grasp yaw turned to the nearest cube face.
    """
    keys = jax.random.split(key, 4)
    pace = jax.random.uniform(keys[0], (), jnp.float32, 0.85, 1.2) / speed
    approach, descend, close, lift = jax.random.uniform(keys[1], (4,), jnp.float32, jnp.array([16.0, 10.0, 8.0, 13.0]),
                                                        jnp.array([21.0, 14.0, 10.0, 17.0]))
    pause = jax.random.uniform(keys[2], (), jnp.float32, 0.0, 4.0)
    hover = jax.random.uniform(keys[3], (), jnp.float32, 0.06, 0.10)
    home = jnp.asarray(env.robot.home_quat)
    physics = state.physics
    cube = env.cube_pos(physics)
    grasp_quat = scripted.same_hemisphere(rotations.quat_mul(rotations.yaw_quat(face_yaw(env, physics)), home), home)
    start_quat = scripted.same_hemisphere(env.robot.eef_quat(physics), home)
    above, grasp = cube + jnp.array([0.0, 0.0, 1.0]) * hover, cube + jnp.array([0.0, 0.0, 0.002])
    pos = jnp.stack([env.robot.eef_pos(physics), above, above, grasp, grasp, grasp + jnp.array([0.0, 0.0, 0.15])])
    quat = jnp.stack([start_quat] + [grasp_quat] * 5)
    grip = jnp.array([-1.0, -1.0, -1.0, -1.0, 1.0, 1.0])
    # the gripper needs about 4 control steps to close on the cube whatever the speed
    durations = jnp.stack([approach * pace, pause * pace, descend * pace, jnp.maximum(close * pace, 4.0), lift * pace])
    return scripted.Plan(pos=pos, quat=quat, grip=grip, arrive=scripted.arrivals(durations))


def face_yaw(env: Lift, physics: PandaPhysics) -> jax.Array:
    """The turn about z (within +- pi/4) that lines the gripper's closing axis up with a pair of cube faces."""
    hand_y = rotations.quat_to_mat(jnp.asarray(env.robot.home_quat))[:, 1]
    q = physics.data.xquat[env.cube_body]
    cube_yaw = 2.0 * jnp.arctan2(q[3], q[0])
    quarter = jnp.pi / 2
    return jnp.mod(cube_yaw - jnp.arctan2(hand_y[1], hand_y[0]) + quarter / 2, quarter) - quarter / 2


def make_demos(num_demos: int, seed: int = 0, *, cfg: LiftConfig | None = None, speed: float = 1.0,
               progress: bool = True) -> tuple[list[dict], dict]:
    env = Lift(cfg)
    # one batch of all demos (and a margin for failures) in a single vmapped recording
    return scripted.make_demos(env, functools.partial(demo_plan, env), num_demos, seed, max_steps=100, speed=speed,
                               batch=num_demos + max(2, num_demos // 10), progress=progress)

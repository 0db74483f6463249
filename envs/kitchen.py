"""Franka Kitchen (D4RL's) in MJX: seven subtasks in one kitchen, joint-position control, a sparse reward for
each subtask completed.

Shapes:
    obs (39,): the robot's joint positions (9: 7 arm, 2 fingers), its joint velocities (9), and the objects'
        joint positions (21: burner knobs and flames, light switch, slide door, hinge doors, microwave door,
        kettle position and quaternion), in the model's qpos order
    action (9,): target positions of the 7 arm joints and the 2 fingers (the position actuators' ctrl)
    S  subtasks (7, SUBTASKS' order)

The scene is envs/assets/kitchen.xml (derive_kitchen.py: the original model with MJX-friendly contacts). A
subtask is complete when its joints come within COMPLETION_DISTANCE (Euclidean) of their goal, and stays
counted once complete; each completion rewards 1. An episode succeeds, and ends, when
``KitchenConfig.subtasks_to_succeed`` of them are complete (4: the paper's main measure; 7 counts how many an
episode completes before its time limit, ``metrics["subtasks"]``). One control step holds the action for
``substeps`` physics steps of 2 ms (0.08 s, 12.5 Hz, the original's frame skip of 40).
"""

from __future__ import annotations

import dataclasses
import functools
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from envs import backends
from envs.core import State, strongly_typed

SCENE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "assets", "kitchen.xml")
# each subtask's joints (qpos indices) and their goal positions, as in D4RL's Franka Kitchen
SUBTASKS = {
    "bottom burner": ((11, 12), (-0.88, -0.01)),
    "top burner": ((15, 16), (-0.92, -0.01)),
    "light switch": ((17, 18), (-0.69, -0.05)),
    "slide cabinet": ((19,), (0.37,)),
    "hinge cabinet": ((20, 21), (0.0, 1.45)),
    "microwave": ((22,), (-0.75,)),
    "kettle": ((23, 24, 25, 26, 27, 28, 29), (-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06)),
}
COMPLETION_DISTANCE = 0.3
ROBOT_JOINTS = 9  # 7 arm + 2 finger joints, the first qpos / qvel entries and the 9 actuators
# the start of every episode: the robot in front of the counter, every door shut, the kettle on the bottom left burner
INIT_QPOS = (0.148388, -1.768486, 1.843903, -2.476858, 0.260252, 0.712533, 1.595154, 0.047927, 0.037135,
             -2.66e-04, -5.18e-05, 3.13e-05, -4.51e-05, -3.91e-06, -4.23e-05, 6.28e-05, 4.05e-05, 4.63e-04,
             -2.27e-04, -4.66e-04, -6.44e-03, -1.77e-03, 1.08e-03, -0.269397, 0.350383, 1.619447, 1.006188,
             4.06e-03, -6.62e-03, -2.68e-04)


@dataclasses.dataclass(frozen=True)
class KitchenConfig:
    substeps: int = 40  # 2 ms physics steps per control step
    time_limit: int = 280  # control steps, D4RL's
    subtasks_to_succeed: int = 4
    joint_noise: float = 0.01  # rad, uniform, per arm joint at reset (the original starts every episode alike)
    impl: backends.Impl = "jax"
    worlds: int | None = None  # MuJoCo Warp: the most envs stepped in one vmapped call

    def __post_init__(self):
        if not 1 <= self.subtasks_to_succeed <= len(SUBTASKS):
            raise ValueError(f"subtasks_to_succeed must be in 1..{len(SUBTASKS)}, got {self.subtasks_to_succeed}")
        if self.substeps < 1 or self.time_limit < 1:
            raise ValueError(f"substeps and time_limit must be >= 1, got {self.substeps}, {self.time_limit}")


def default_config() -> KitchenConfig:
    return KitchenConfig()


@struct.dataclass
class KitchenPhysics:
    data: mjx.Data
    completed: jax.Array  # (S,) bool, the subtasks completed so far this episode

    @property
    def vitals(self) -> tuple[jax.Array, ...]:
        """What the divergence guard checks: constraint internals of mjx.Data are legitimately huge."""
        return self.data.qpos, self.data.qvel


class Kitchen:
    action_size = ROBOT_JOINTS

    def __init__(self, cfg: KitchenConfig | None = None):
        self.cfg = cfg or default_config()
        self.time_limit = self.cfg.time_limit
        self.mj_model = mujoco.MjModel.from_xml_path(SCENE)
        if self.mj_model.nq != len(INIT_QPOS) or self.mj_model.nu != ROBOT_JOINTS:
            raise ValueError(f"{SCENE}: expected nq {len(INIT_QPOS)} and nu {ROBOT_JOINTS}, got "
                             f"{self.mj_model.nq} and {self.mj_model.nu}")
        self.model = mjx.put_model(self.mj_model)
        self.backend = backends.make_backend(self.mj_model, self.model, self.cfg.impl, self.cfg.worlds)
        self.ctrl_range = jnp.asarray(self.mj_model.actuator_ctrlrange, jnp.float32)  # (9, 2)
        # the subtasks' joints and goals, padded to one (S, 7) table so that all are checked at once
        width = max(len(joints) for joints, _ in SUBTASKS.values())
        self.subtask_qpos = np.array([joints + (joints[-1],) * (width - len(joints)) for joints, _ in SUBTASKS.values()])
        self.subtask_goal = jnp.asarray([goal + (0.0,) * (width - len(goal)) for _, goal in SUBTASKS.values()],
                                        jnp.float32)
        self.subtask_mask = jnp.asarray([[j < len(joints) for j in range(width)] for joints, _ in SUBTASKS.values()])

    def with_physics(self, impl: backends.Impl = "jax", worlds: int | None = None) -> "Kitchen":
        return type(self)(dataclasses.replace(self.cfg, impl=impl, worlds=worlds))

    @functools.cached_property
    def observation_size(self) -> int:
        return int(jax.eval_shape(self.reset, jax.random.PRNGKey(0)).obs.shape[0])

    def subtask_distance(self, physics: KitchenPhysics) -> jax.Array:
        """(S,) each subtask's joints' Euclidean distance from their goal."""
        error = jnp.where(self.subtask_mask, physics.data.qpos[self.subtask_qpos] - self.subtask_goal, 0.0)
        return jnp.linalg.norm(error, axis=-1)

    def obs(self, physics: KitchenPhysics) -> jax.Array:
        qpos, qvel = physics.data.qpos, physics.data.qvel
        return jnp.concatenate([qpos[:ROBOT_JOINTS], qvel[:ROBOT_JOINTS], qpos[ROBOT_JOINTS:]])

    def reset(self, key: jax.Array) -> State:
        qpos = jnp.asarray(INIT_QPOS, jnp.float32)
        noise = jax.random.uniform(key, (7,), jnp.float32, -self.cfg.joint_noise, self.cfg.joint_noise)
        qpos = qpos.at[:7].add(noise)
        data = mjx.make_data(self.model).replace(qpos=qpos, ctrl=qpos[:ROBOT_JOINTS])
        data = mjx.kinematics(self.model, data)  # the bodies placed; the first step runs the rest
        physics = KitchenPhysics(data=data, completed=jnp.zeros(len(SUBTASKS), bool))
        zero = jnp.float32(0.0)
        return strongly_typed(State(physics=physics, obs=self.obs(physics), reward=zero, done=jnp.bool_(False),
                                    truncated=jnp.bool_(False), steps=jnp.int32(0), key=key,
                                    metrics={"success": zero, "subtasks": zero}))

    def step(self, state: State, action: jax.Array) -> State:
        backend = self.backend
        ctrl = jnp.clip(action, self.ctrl_range[:, 0], self.ctrl_range[:, 1])
        data = backend.enter(state.physics.data.replace(ctrl=ctrl))
        data, _ = jax.lax.scan(lambda d, _: (mjx.step(backend.model, d), None), data, None, length=self.cfg.substeps)
        return self.score(state, backend.leave(state.physics.data, data))

    def score(self, state: State, data: mjx.Data) -> State:
        """The step's tail from its new physics ``data``: subtasks newly complete (1 reward each), success once
        ``subtasks_to_succeed`` are, the time limit."""
        before = state.physics.completed
        completed = before | (self.subtask_distance(state.physics.replace(data=data)) < COMPLETION_DISTANCE)
        physics = KitchenPhysics(data=data, completed=completed)
        count = completed.sum()
        success = (count >= self.cfg.subtasks_to_succeed) & ~state.done
        steps = state.steps + 1
        return state.replace(
            physics=physics, obs=self.obs(physics), reward=(completed & ~before).sum().astype(jnp.float32),
            done=success, truncated=(steps >= self.time_limit) & ~success, steps=steps,
            metrics={**state.metrics, "success": success.astype(jnp.float32), "subtasks": count.astype(jnp.float32)})

    def raw_physics_step(self, physics: KitchenPhysics) -> KitchenPhysics:
        """``substeps`` plain ``mjx.step`` calls at the current controls: the physics ceiling for benchmarks."""
        backend = self.backend
        data = backend.enter(physics.data)
        data, _ = jax.lax.scan(lambda d, _: (mjx.step(backend.model, d), None), data, None, length=self.cfg.substeps)
        return physics.replace(data=backend.leave(physics.data, data))

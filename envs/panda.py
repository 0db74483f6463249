"""The Franka Panda in MJX: scene assembly, robosuite's OSC_POSE controller in absolute mode, and the gripper.

Shapes:
    nq, nv  the scene's position / velocity sizes (the robot's 7 arm + 2 finger joints come first)
    J       (6, 7) end-effector Jacobian of the arm joints: rows 0-2 linear, 3-5 angular
    action  (7,) absolute target pose in the world frame: position (3), axis-angle (3), gripper (+1 close, -1 open)

One control step (20 Hz) holds the action's target and runs ``substeps`` physics steps; each substep
recomputes the OSC torques from the current state (as robosuite does), ramps the gripper by
``gripper_speed`` toward the command, and advances MJX by one timestep. The torques come from the same
forward pass that the physics step uses (position and velocity stages once per substep), so adding the
controller costs only its own 7 x 7 algebra. ``PandaConfig.impl = "warp"`` steps the same substeps with
MuJoCo Warp instead (envs/backends.py: MJX-JAX's smooth stages for the controller, then Warp's step).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from envs import backends, rotations
from envs.core import State, finish_step, strongly_typed

ASSETS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "assets")
ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("finger_left", "finger_right")
FINGER_OPEN = 0.04  # m, each finger's opening at a fully open gripper
OBS_KEYS = ("object", "robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos")  # robomimic's low-dim keys, in order
HOME_QPOS = (0.0, math.pi / 16, 0.0, -math.pi / 2 - math.pi / 3, 0.0, math.pi - 0.2, math.pi / 4)


@dataclasses.dataclass(frozen=True)
class PandaConfig:
    base_pos: tuple[float, float, float] = (-0.56, 0.0, 0.912)  # link0 on robosuite's mount
    home_qpos: tuple[float, ...] = HOME_QPOS
    joint_noise: float = 0.02  # rad, Gaussian, per joint at reset
    kp: float = 150.0  # OSC stiffness, position and orientation
    damping_ratio: float = 1.0  # kd = 2 sqrt(kp) damping_ratio
    nullspace_kp: float = 10.0  # pull toward the episode's initial joints, critically damped
    timestep: float = 0.002  # s, robosuite's; ``at_timestep`` makes a coarser (faster) preset
    substeps: int = 25  # physics steps per control step: 0.05 s at the 0.002 s timestep
    gripper_speed: float = 0.01  # change of the normalised gripper command per substep
    # MJX allocates every contact a scene can produce and solves them all, touching or not; a cap keeps the
    # most penetrating ones per condim (MJX's max_contact_points): exact while no more than that many touch
    max_contact_points: int | None = None
    # the MJX implementation that steps the physics (envs/backends.py); "warp" needs the most envs stepped in
    # one vmapped call, since MuJoCo Warp allocates contact slots for all of them at once
    impl: backends.Impl = "jax"
    worlds: int | None = None
    # how Warp's calls are CUDA-graphed: a warp.JaxCallableGraphMode name, None for MJX's default (WARP on a GPU)
    warp_graph_mode: str | None = None

    def __post_init__(self):
        if self.warp_graph_mode is not None and self.impl != "warp":
            raise ValueError(f"warp_graph_mode {self.warp_graph_mode!r} is for impl='warp', not {self.impl!r}")
        if self.impl == "warp" and self.max_contact_points is not None:
            # Warp reads no such cap: it would only shrink the contact slots, leaving the physics uncapped
            raise ValueError("max_contact_points caps MJX-JAX's contacts; MuJoCo Warp keeps every contact it "
                             "finds, so give one or the other")

    def at_timestep(self, timestep: float) -> "PandaConfig":
        """The same robot with physics steps of ``timestep`` s: control stays at 20 Hz and the gripper closes
        as fast per second, so only the integration gets coarser (a preset for speed, valid where the scripted
        demos still succeed as often)."""
        control_dt = self.timestep * self.substeps
        substeps = round(control_dt / timestep) if timestep > 0 else 0
        if substeps < 1 or abs(substeps * timestep - control_dt) > 1e-9:
            raise ValueError(f"the timestep must divide the {control_dt} s control step, got {timestep}")
        return dataclasses.replace(self, timestep=timestep, substeps=substeps,
                                   gripper_speed=self.gripper_speed * self.substeps / substeps)

    def with_physics(self, timestep: float | None = None, max_contact_points: int | None = None,
                     impl: backends.Impl = "jax", worlds: int | None = None,
                     warp_graph_mode: str | None = None) -> "PandaConfig":
        """The same robot with its physics options changed in one call: ``timestep`` (``at_timestep``) and the
        contact cap where given, the implementation, Warp's envs per call and graph mode as given."""
        cfg = self if timestep is None else self.at_timestep(timestep)
        if max_contact_points is not None:
            cfg = dataclasses.replace(cfg, max_contact_points=max_contact_points)
        return dataclasses.replace(cfg, impl=impl, worlds=worlds, warp_graph_mode=warp_graph_mode)


def load_scene(task_xml: str, base_pos: tuple[float, float, float],
               max_contact_points: int | None = None, timestep: float | None = None,
               geom_attributes: dict[str, dict[str, str]] | None = None) -> mujoco.MjModel:
    """The Panda of assets/panda.xml with a task's scene (a MJCF path) merged in and link0 moved to ``base_pos``;
    ``max_contact_points`` (if given) caps MJX's contacts per condim group; ``timestep`` (if given) replaces
    the physics timestep of panda.xml; ``geom_attributes`` {body: {attribute: value}} sets those MJCF attributes
    on every geom of each named body of the task's scene (an object's material: density, friction, ...)."""
    robot = ET.parse(os.path.join(ASSETS, "panda.xml")).getroot()
    task = ET.parse(task_xml).getroot()
    for body_name, attributes in (geom_attributes or {}).items():
        body = task.find(f".//body[@name='{body_name}']")
        if body is None:
            raise ValueError(f"{task_xml} has no body {body_name!r}")
        for geom in body.findall("geom"):
            for attribute, value in attributes.items():
                geom.set(attribute, value)
    for section in task:
        target = robot.find(section.tag)
        if target is None:
            robot.append(section)
        else:
            target.extend(list(section))
    robot.find(".//body[@name='link0']").set("pos", " ".join(f"{x:g}" for x in base_pos))
    if max_contact_points is not None:
        if max_contact_points < 1:
            raise ValueError(f"max_contact_points must be at least 1, got {max_contact_points}")
        custom = robot.find("custom")
        custom = ET.SubElement(robot, "custom") if custom is None else custom
        ET.SubElement(custom, "numeric", name="max_contact_points", data=str(max_contact_points))
    if timestep is not None:
        robot.find("option").set("timestep", f"{timestep:g}")
    return mujoco.MjModel.from_xml_string(ET.tostring(robot, encoding="unicode"))


@struct.dataclass
class PandaPhysics:
    """Everything that evolves in a Panda scene: the MJX data plus the controller's own state."""

    data: mjx.Data
    grip: jax.Array  # () float32, the normalised gripper command in [-1, 1], +1 closed
    rest_qpos: jax.Array  # (7,) the episode's initial arm joints: the nullspace target
    geom_size: jax.Array  # (ngeom, 3) this episode's geom sizes (tasks randomise object sizes)

    @property
    def vitals(self) -> tuple[jax.Array, ...]:
        """What the divergence guard checks: constraint internals of mjx.Data are legitimately huge."""
        return self.data.qpos, self.data.qvel


class Panda:
    """The robot inside one compiled scene: indices, the controller and the control step."""

    def __init__(self, model: mujoco.MjModel, cfg: PandaConfig | None = None):
        self.cfg = cfg or PandaConfig()
        self.mj_model = model
        self.model = mjx.put_model(model)  # MJX-JAX: resets and kinematics, whichever impl steps the physics
        self.backend = backends.make_backend(model, self.model, self.cfg.impl, self.cfg.worlds, self.cfg.warp_graph_mode)
        joint = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self.arm_qpos = np.array([model.jnt_qposadr[joint(n)] for n in ARM_JOINTS])
        self.arm_dofs = np.array([model.jnt_dofadr[joint(n)] for n in ARM_JOINTS])
        self.finger_qpos = np.array([model.jnt_qposadr[joint(n)] for n in FINGER_JOINTS])
        if not np.array_equal(self.arm_dofs, np.arange(7)):
            raise ValueError("the Panda's arm joints must be the scene's first 7 dofs (load_scene keeps them first)")
        self.eef_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "eef")
        self.hand_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand")
        self.torque_limit = jnp.asarray(model.actuator_ctrlrange[:7, 1], jnp.float32)
        self.home_quat = self._home_quat()

    def _home_quat(self) -> np.ndarray:
        """The hand's world orientation (w, x, y, z) at the home joints: gripper pointing down."""
        data = mujoco.MjData(self.mj_model)
        data.qpos[self.arm_qpos] = self.cfg.home_qpos
        mujoco.mj_kinematics(self.mj_model, data)
        return data.xquat[self.hand_body].astype(np.float32).copy()

    # --- state ---------------------------------------------------------------------------------------------

    def reset(self, key: jax.Array, qpos: jax.Array) -> PandaPhysics:
        """Home joints plus noise, open gripper; ``qpos`` (nq,) carries the objects' poses. Kinematics are left
        to the caller (``PandaTask.reset``), which places the objects first."""
        noise = self.cfg.joint_noise * jax.random.normal(key, (7,), jnp.float32)
        arm = jnp.asarray(self.cfg.home_qpos, jnp.float32) + noise
        qpos = qpos.at[self.arm_qpos].set(arm).at[self.finger_qpos].set(FINGER_OPEN)
        data = mjx.make_data(self.model).replace(qpos=qpos)
        return PandaPhysics(data=data, grip=jnp.float32(-1.0), rest_qpos=arm,
                            geom_size=jnp.asarray(self.mj_model.geom_size, jnp.float32))

    def eef_pos(self, physics: PandaPhysics) -> jax.Array:
        return physics.data.site_xpos[self.eef_site]

    def eef_quat(self, physics: PandaPhysics) -> jax.Array:
        """(w, x, y, z); the eef site shares the hand's orientation."""
        return physics.data.xquat[self.hand_body]

    def in_eef_frame(self, physics: PandaPhysics, pos: jax.Array, quat: jax.Array) -> jax.Array:
        """A world pose (pos (3), quat (4, wxyz)) seen from the eef: position (3) and quaternion (4, xyzw)."""
        eef_inv = rotations.quat_conj(self.eef_quat(physics))
        rel_pos = rotations.quat_to_mat(eef_inv) @ (pos - self.eef_pos(physics))
        return jnp.concatenate([rel_pos, rotations.wxyz_to_xyzw(rotations.quat_mul(eef_inv, quat))])

    def grasp_turn(self, axis_yaw: jax.Array, symmetry: float) -> jax.Array:
        """The turn about z from home that makes the fingers close along world yaw ``axis_yaw``; an object
        symmetric under turns of ``symmetry`` lets it stay within +- symmetry / 2."""
        closing = rotations.quat_to_mat(jnp.asarray(self.home_quat))[:, 1]  # the fingers slide along hand y
        return jnp.mod(axis_yaw - jnp.arctan2(closing[1], closing[0]) + symmetry / 2, symmetry) - symmetry / 2

    def turned_home(self, turn: jax.Array) -> jax.Array:
        """The home (pointing down) orientation turned about world z."""
        return rotations.quat_mul(rotations.yaw_quat(turn), jnp.asarray(self.home_quat))

    def gripper_qpos(self, physics: PandaPhysics) -> jax.Array:
        """Finger positions in robosuite's sign convention (left opening, minus right opening)."""
        q = physics.data.qpos[self.finger_qpos]
        return jnp.stack([q[0], -q[1]])

    def robot_obs(self, physics: PandaPhysics) -> jax.Array:
        """robomimic's robot0_eef_pos (3), robot0_eef_quat (4, xyzw), robot0_gripper_qpos (2)."""
        return jnp.concatenate([self.eef_pos(physics), rotations.wxyz_to_xyzw(self.eef_quat(physics)),
                                self.gripper_qpos(physics)])

    # --- control ---------------------------------------------------------------------------------------------

    def osc_torques(self, model: mjx.Model, data: mjx.Data, target_pos: jax.Array, target_rot: jax.Array,
                    rest_qpos: jax.Array) -> jax.Array:
        """robosuite's OSC_POSE (absolute, decoupled position / orientation) plus nullspace pull and bias forces.

        ``data`` (MJX-JAX's) must hold this state's position and velocity stages (kinematics, mass matrix, qfrc_bias).
        """
        cfg, arm = self.cfg, self.arm_dofs
        kd = 2.0 * math.sqrt(cfg.kp) * cfg.damping_ratio
        jacp, jacr = mjx.jac(model, data, data.site_xpos[self.eef_site], self.hand_body)
        jac = jnp.concatenate([jacp[arm].T, jacr[arm].T])  # (6, 7)
        mass = mjx.full_m(model, data)[arm][:, arm]
        mass_inv = jnp.linalg.inv(mass)
        qvel = data.qvel[arm]
        twist = jac @ qvel
        force = cfg.kp * (target_pos - data.site_xpos[self.eef_site]) - kd * twist[:3]
        torque = cfg.kp * rotations.orientation_error(target_rot, data.site_xmat[self.eef_site]) - kd * twist[3:]
        # operational-space inertias: inverse of J M^-1 J^T, per block (decoupled) and whole (for the nullspace)
        lam = lambda j: jnp.linalg.inv(j @ mass_inv @ j.T)  # noqa: E731
        wrench = jnp.concatenate([lam(jac[:3]) @ force, lam(jac[3:]) @ torque])
        jbar = mass_inv @ jac.T @ lam(jac)
        nullspace = jnp.eye(7) - jac.T @ jbar.T
        null_kd = 2.0 * math.sqrt(cfg.nullspace_kp)
        pull = mass @ (cfg.nullspace_kp * (rest_qpos - data.qpos[self.arm_qpos]) - null_kd * qvel)
        torques = jac.T @ wrench + nullspace @ pull + data.qfrc_bias[arm]
        return jnp.clip(torques, -self.torque_limit, self.torque_limit)

    def control_step(self, physics: PandaPhysics, action: jax.Array) -> PandaPhysics:
        """One 20 Hz step toward the absolute target pose ``action`` (7,)."""
        backend = self.backend
        model = backend.model.replace(geom_size=physics.geom_size)
        target_pos = action[:3]
        target_rot = rotations.axis_angle_to_mat(action[3:6])
        command = jnp.sign(action[6])

        def substep(carry, _):
            data, grip = carry
            view, data = backend.controllable(model, data)
            # the JAX model: the controller's inputs are MJX-JAX data on either backend
            torques = self.osc_torques(self.model, view, target_pos, target_rot, physics.rest_qpos)
            grip = jnp.clip(grip + self.cfg.gripper_speed * command, -1.0, 1.0)
            fingers = jnp.full((2,), 0.5 * FINGER_OPEN, jnp.float32) * (1.0 - grip)
            data = backend.advance(model, data.replace(ctrl=jnp.concatenate([torques, fingers])))
            return (data, grip), None

        (data, grip), _ = jax.lax.scan(substep, (backend.enter(physics.data), physics.grip), None,
                                       length=self.cfg.substeps)
        return physics.replace(data=backend.leave(physics.data, data), grip=grip)

    def raw_physics_step(self, physics: PandaPhysics) -> PandaPhysics:
        """``substeps`` plain ``mjx.step`` calls, the physics ceiling for benchmarks. The arm's torques are held at
        the last step's bias forces (gravity compensation) so that it stays up as under the controller: an arm
        collapsing onto the table would make the ceiling depend on its contacts."""
        backend = self.backend
        model = backend.model.replace(geom_size=physics.geom_size)
        torques = jnp.clip(physics.data.qfrc_bias[self.arm_dofs], -self.torque_limit, self.torque_limit)
        data = backend.enter(physics.data.replace(ctrl=physics.data.ctrl.at[:7].set(torques)))
        data, _ = jax.lax.scan(lambda d, _: (mjx.step(model, d), None), data, None, length=self.cfg.substeps)
        return physics.replace(data=backend.leave(physics.data, data))


class PandaTask:
    """What Lift, Can and Square share: one free object on a scene with the Panda, sparse success.

    A subclass names its scene (``scene``, a file in assets/) and object body (``object_name``) and defines
    ``place(key, physics) -> physics`` (the object's start; ``physics`` has the robot reset),
    ``object_obs(physics)`` (robomimic's "object" key) and ``success(physics)``. Observations are the object
    key followed by the robot's (eef pos, eef quat xyzw, gripper qpos). Pure reset / step; vmap for batches.
    """

    scene: str
    object_name: str
    action_size = 7

    def __init__(self, cfg):
        self.cfg = cfg
        self.time_limit = cfg.time_limit
        model = load_scene(os.path.join(ASSETS, self.scene), cfg.panda.base_pos, cfg.panda.max_contact_points,
                           cfg.panda.timestep, self.geom_attributes())
        self.robot = Panda(model, cfg.panda)
        self.object_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.object_name)
        joint = model.body_jntadr[self.object_body]
        self.object_qpos = int(model.jnt_qposadr[joint])
        self.qpos0 = jnp.asarray(model.qpos0, jnp.float32)

    def with_physics(self, **options) -> "PandaTask":
        """The same task, built anew from its config with the robot's physics options changed
        (``PandaConfig.with_physics``: timestep, max_contact_points, impl, worlds, warp_graph_mode)."""
        return type(self)(dataclasses.replace(self.cfg, panda=self.cfg.panda.with_physics(**options)))

    @functools.cached_property
    def observation_size(self) -> int:
        return int(jax.eval_shape(self.reset, jax.random.PRNGKey(0)).obs.shape[0])

    def geom_attributes(self) -> dict[str, dict[str, str]]:
        """MJCF attributes the task's config sets on its scene's geoms, by body (``load_scene``); none here."""
        return {}

    def place(self, key: jax.Array, physics: PandaPhysics) -> PandaPhysics:
        raise NotImplementedError

    def object_obs(self, physics: PandaPhysics) -> jax.Array:
        raise NotImplementedError

    def success(self, physics: PandaPhysics) -> jax.Array:
        raise NotImplementedError

    def goal_position(self, physics: PandaPhysics) -> jax.Array:
        """Where the object's centre should end (3,), for shaped rewards (envs.shaping)."""
        raise NotImplementedError

    def grasp_point(self, physics: PandaPhysics) -> jax.Array:
        """Where the hand grasps the object (3,), for shaped rewards: its centre unless the task says otherwise."""
        return self.object_pose(physics)[0]

    @staticmethod
    def random_flat_pose(key: jax.Array, x_range: tuple[float, float], y_range: tuple[float, float],
                         z: jax.Array) -> tuple[jax.Array, jax.Array]:
        """x, y uniform in their ranges at height z, yaw uniform in [0, 2 pi): robosuite's placement samplers."""
        x_key, y_key, yaw_key = jax.random.split(key, 3)
        x = jax.random.uniform(x_key, (), jnp.float32, *x_range)
        y = jax.random.uniform(y_key, (), jnp.float32, *y_range)
        yaw = jax.random.uniform(yaw_key, (), jnp.float32, 0.0, 2.0 * jnp.pi)
        return jnp.stack([x, y, jnp.asarray(z, jnp.float32)]), rotations.yaw_quat(yaw)

    def with_object_pose(self, physics: PandaPhysics, pos: jax.Array, quat: jax.Array) -> PandaPhysics:
        qpos = physics.data.qpos.at[self.object_qpos:self.object_qpos + 7].set(jnp.concatenate([pos, quat]))
        return physics.replace(data=physics.data.replace(qpos=qpos))

    def object_pose(self, physics: PandaPhysics) -> tuple[jax.Array, jax.Array]:
        """World position (3) and quaternion (4, wxyz) of the object."""
        return physics.data.xpos[self.object_body], physics.data.xquat[self.object_body]

    def object_in_eef(self, physics: PandaPhysics) -> jax.Array:
        """Object pos, quat (xyzw), and its pose in the eef frame: the 14-D object key of Can and Square."""
        pos, quat = self.object_pose(physics)
        return jnp.concatenate([pos, rotations.wxyz_to_xyzw(quat), self.robot.in_eef_frame(physics, pos, quat)])

    def released(self, physics: PandaPhysics, distance: float = 0.0424) -> jax.Array:
        """robosuite's "not grasped" test for Can and Square: the eef farther than ``distance`` from the object."""
        return jnp.linalg.norm(self.robot.eef_pos(physics) - self.object_pose(physics)[0]) > distance

    def observe(self, physics: PandaPhysics) -> jax.Array:
        return jnp.concatenate([self.object_obs(physics), self.robot.robot_obs(physics)])

    def reset(self, key: jax.Array) -> State:
        key, robot_key, object_key = jax.random.split(key, 3)
        physics = self.place(object_key, self.robot.reset(robot_key, self.qpos0))
        physics = physics.replace(data=mjx.kinematics(self.robot.model, physics.data))
        return strongly_typed(State(physics=physics, obs=self.observe(physics), reward=jnp.float32(0.0),
                                    done=jnp.bool_(False), truncated=jnp.bool_(False), steps=jnp.int32(0), key=key,
                                    metrics={"success": jnp.float32(0.0)}))

    def step(self, state: State, action: jax.Array) -> State:
        physics = self.robot.control_step(state.physics, action.astype(jnp.float32))
        return finish_step(self, state, physics, self.observe(physics), self.success(physics))

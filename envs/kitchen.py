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
episode completes before its time limit, ``metrics["subtasks"]``; ``metrics["subtask_times"]`` (S,) the step at which
the k-th of them completed, 0 while not). One control step holds the action for
``substeps`` physics steps of 2 ms (0.08 s, 12.5 Hz, the original's frame skip of 40). ``demo_plan`` and
``demo_action`` script four subtasks in a random order (``make_demos``); experiments/kitchen_dppo.py runs it.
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

from envs import backends, rotations, scripted
from envs.core import State, finish_step, strongly_typed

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
OBS_KEYS = ("robot_qpos", "robot_qvel", "object")  # the demo file's observation keys, in obs order
OBS_SPLITS = (9, 9, 21)
DEMONSTRATOR_VERSION = 2  # 2: the slide cabinet pushed in straight stages
# the start of every episode: the robot in front of the counter, every door shut, the kettle on the bottom left burner
INIT_QPOS = (0.148388, -1.768486, 1.843903, -2.476858, 0.260252, 0.712533, 1.595154, 0.047927, 0.037135,
             -2.66e-04, -5.18e-05, 3.13e-05, -4.51e-05, -3.91e-06, -4.23e-05, 6.28e-05, 4.05e-05, 4.63e-04,
             -2.27e-04, -4.66e-04, -6.44e-03, -1.77e-03, 1.08e-03, -0.269397, 0.350383, 1.619447, 1.006188,
             4.06e-03, -6.62e-03, -2.68e-04)


@dataclasses.dataclass(frozen=True)
class KitchenConfig:
    substeps: int = 40  # 2 ms physics steps per control step
    # control steps; D4RL's is 280, for its human demos, faster than the scripted ones here (four subtasks
    # planned in 309-461 steps, 388 on average over 64 plans): room for a policy at the demos' pace, which
    # SpeedAug then speeds up
    time_limit: int = 500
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
        # the demonstrator's handles on the model
        names = lambda kind, count: {mujoco.mj_id2name(self.mj_model, kind, i): i for i in range(count)}  # noqa: E731
        self.sites = names(mujoco.mjtObj.mjOBJ_SITE, self.mj_model.nsite)
        self.joints = names(mujoco.mjtObj.mjOBJ_JOINT, self.mj_model.njnt)
        self.bodies = names(mujoco.mjtObj.mjOBJ_BODY, self.mj_model.nbody)
        self.hand_site = self.sites["end_effector"]
        self.hand_body = int(self.mj_model.site_bodyid[self.hand_site])
        self.arm_range = jnp.asarray(self.mj_model.jnt_range[:7], jnp.float32)
        self.arm_stiffness = jnp.asarray(self.mj_model.actuator_gainprm[:7, 0], jnp.float32)

    def with_physics(self, timestep: float | None = None, max_contact_points: int | None = None,
                     impl: backends.Impl = "jax", worlds: int | None = None,
                     warp_graph_mode: str | None = None) -> "Kitchen":
        """The same kitchen stepped by ``impl`` (MuJoCo Warp: up to ``worlds`` envs per vmapped call); the
        Panda tasks' other physics options are not offered here yet."""
        if timestep is not None or max_contact_points is not None or warp_graph_mode is not None:
            raise ValueError("the kitchen takes only impl and worlds as physics options")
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
                                    metrics={"success": zero, "subtasks": zero,
                                             "subtask_times": jnp.zeros(len(SUBTASKS), jnp.float32)}))

    def step(self, state: State, action: jax.Array) -> State:
        ctrl = jnp.clip(action, self.ctrl_range[:, 0], self.ctrl_range[:, 1])
        return self.score(state, self._advance(state.physics.data.replace(ctrl=ctrl)))

    def _advance(self, data: mjx.Data) -> mjx.Data:
        """``substeps`` physics steps at ``data``'s controls."""
        backend = self.backend
        stepped, _ = jax.lax.scan(lambda d, _: (mjx.step(backend.model, d), None), backend.enter(data), None,
                                  length=self.cfg.substeps)
        return backend.leave(data, stepped)

    def score(self, state: State, data: mjx.Data) -> State:
        """The step's tail from its new physics ``data``: subtasks newly complete (1 reward each), success once
        ``subtasks_to_succeed`` are, the time limit."""
        before = state.physics.completed
        completed = before | (self.subtask_distance(state.physics.replace(data=data)) < COMPLETION_DISTANCE)
        physics = KitchenPhysics(data=data, completed=completed)
        count = completed.sum()
        stepped = finish_step(self, state, physics, self.obs(physics), count >= self.cfg.subtasks_to_succeed,
                              reward=(completed & ~before).sum().astype(jnp.float32))
        # the k-th subtask's completion step for each k this step reached (several may complete in one step)
        ks = jnp.arange(len(SUBTASKS))
        reached = (ks >= before.sum()) & (ks < count)
        times = jnp.where(reached, stepped.steps.astype(jnp.float32), state.metrics["subtask_times"])
        return stepped.replace(metrics={**stepped.metrics, "subtasks": count.astype(jnp.float32), "subtask_times": times})

    def raw_physics_step(self, physics: KitchenPhysics) -> KitchenPhysics:
        """``substeps`` plain ``mjx.step`` calls at the current controls: the physics ceiling for benchmarks."""
        return physics.replace(data=self._advance(physics.data))


# --- the scripted demonstrator ---------------------------------------------------------------------------------
# It plans each subtask as end-effector waypoints from where the handles are, turns them into arm joint targets
# by inverse kinematics (from a posture per subtask, found offline by random restarts: the kitchen's handles lie
# in different arm configurations, and damped least squares from one does not reach another), and follows
# them in joint space. The position servos sag under gravity (joints 5-7 hold only 12 N m), so each action
# adds the bias forces over the servo's stiffness: the recorded action is the target that holds the arm there.

HAND_FORWARD = ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0))  # pointing at the kitchen (+y), closing along x
HAND_DOWN = ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0))  # pointing down, closing along y
OPEN, SHUT = 0.04, 0.0  # finger targets, m
POSTURES = {  # the arm joints each subtask's inverse kinematics starts from
    "bottom burner": (-1.35, -1.39, 1.46, -2.35, 0.0, 2.06, 1.33),
    "top burner": (-1.28, -1.10, 1.33, -2.25, -0.07, 1.95, 1.07),
    "light switch": (-1.20, -1.33, 1.42, -2.16, 0.10, 1.74, 1.16),
    "slide cabinet": (-0.72, -0.48, 0.66, -1.97, -0.35, 1.65, 0.60),
    "hinge cabinet": (-1.71, -0.93, 1.54, -0.74, 0.05, 0.83, 0.86),
    "microwave": (-1.11, -1.68, 2.14, -1.31, -0.74, 0.71, 2.41),
    "kettle": (-1.00, -0.81, 1.78, -2.49, 1.17, 0.70, -1.69),
}
WAYPOINTS = 16  # per subtask, the shorter ones padded with zero-length segments
SUBTASKS_PER_DEMO = 4


@struct.dataclass
class JointPlan:
    qpos: jax.Array  # (W, 9) arm and finger targets, waypoint 0 the start
    arrive: jax.Array  # (W,) float32 control step at which each is reached
    subtasks: jax.Array  # (SUBTASKS_PER_DEMO,) int32, the subtasks done, in order (indices into SUBTASKS)


@struct.dataclass
class Waypoints:
    """One subtask's end-effector waypoints, padded to WAYPOINTS."""

    pos: jax.Array  # (K, 3) the end-effector site's position
    rot: jax.Array  # (K, 3, 3) its orientation (columns: x, y the fingers' closing axis, z the pointing axis)
    fingers: jax.Array  # (K,) finger target while moving to the waypoint
    steps: jax.Array  # (K,) control steps to get there (0: padding)


def _rot_y(a: jax.Array) -> jax.Array:
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(a: jax.Array) -> jax.Array:
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _waypoints(points: list[tuple]) -> Waypoints:
    """(pos, rot, fingers, steps) tuples, padded to WAYPOINTS by holding the last."""
    if len(points) > WAYPOINTS:
        raise ValueError(f"{len(points)} waypoints, at most {WAYPOINTS}")
    points = points + [points[-1][:3] + (0.0,)] * (WAYPOINTS - len(points))
    return Waypoints(pos=jnp.stack([jnp.asarray(p, jnp.float32) for p, _, _, _ in points]),
                     rot=jnp.stack([jnp.asarray(r, jnp.float32) for _, r, _, _ in points]),
                     fingers=jnp.asarray([f for _, _, f, _ in points], jnp.float32),
                     steps=jnp.stack([jnp.asarray(n, jnp.float32) for _, _, _, n in points]))


def _push(site: jax.Array, start: tuple, end: tuple, reach: jax.Array, push: jax.Array, stages: int = 1) -> Waypoints:
    """Closed fingers beside a lever or handle, pushed across to ``end`` (offsets from ``site``) in ``stages``
    equal straight stages, backed off. The servos follow joint targets, so between two waypoints far apart the
    hand arcs off the straight line: across the slide cabinet's 30 cm in one stage, 8 cm back and 10 cm up,
    off the handle, the door left at 0.06 m of the 0.07 it needs."""
    forward = jnp.asarray(HAND_FORWARD)
    start, end = jnp.asarray(start), jnp.asarray(end)
    pushed = [(site + start + (end - start) * k / stages, forward, SHUT, push / stages) for k in range(1, stages + 1)]
    return _waypoints([(site + start + jnp.array([0.0, -0.06, 0.0]), forward, SHUT, reach),
                       (site + start, forward, SHUT, 10.0), *pushed,
                       (site + end + jnp.array([0.0, -0.1, 0.0]), forward, SHUT, 10.0)])


def _turn_knob(site: jax.Array, reach: jax.Array, turn_steps: jax.Array) -> Waypoints:
    """Grasp a burner knob's bar from the front and turn it (about the world y axis) by a radian."""
    forward, hold = jnp.asarray(HAND_FORWARD), site + jnp.array([0.0, -0.045, 0.0])
    turns = [(hold, _rot_y(k / 5.0) @ forward, SHUT, turn_steps / 5.0) for k in range(1, 6)]
    turned = _rot_y(1.0) @ forward
    return _waypoints([(hold + jnp.array([0.0, -0.08, 0.0]), forward, OPEN, reach), (hold, forward, OPEN, 15.0),
                       (hold, forward, SHUT, 6.0), *turns, (hold, turned, OPEN, 5.0),
                       (hold + jnp.array([0.0, -0.1, 0.0]), turned, OPEN, 10.0)])


def _pull_door(handle: jax.Array, hinge: jax.Array, yaw: float, opened: float, follow: float, reach: jax.Array,
               pull_steps: jax.Array) -> Waypoints:
    """Grip a door's vertical handle from the front and swing it about its hinge (a vertical axis at ``hinge``)
    to ``opened`` rad, the hand turning ``follow`` of the way with it; let go, back off."""
    def at(q):
        turn = yaw + follow * q
        pointing = _rot_z(yaw + q) @ jnp.array([0.0, 1.0, 0.0])
        return hinge + _rot_z(q) @ (handle - hinge) - 0.02 * pointing, _rot_z(turn) @ jnp.asarray(HAND_FORWARD)

    start, rot = at(0.0)
    swing = [(*at(opened * k / 10.0), SHUT, pull_steps / 10.0) for k in range(1, 11)]
    end, end_rot = at(opened)
    back = _rot_z(yaw + opened) @ jnp.array([0.0, -0.1, 0.0])
    return _waypoints([(start + _rot_z(yaw) @ jnp.array([0.0, -0.08, 0.0]), rot, OPEN, reach), (start, rot, OPEN, 15.0),
                       (start, rot, SHUT, 8.0), *swing, (end, end_rot, OPEN, 5.0), (end + back, end_rot, OPEN, 10.0)])


def _move_kettle(handle: jax.Array, kettle: jax.Array, reach: jax.Array, carry_steps: jax.Array) -> Waypoints:
    """Grasp the kettle's handle from above, lift it 10 cm, carry it to the top left burner, set it down."""
    down = jnp.asarray(HAND_DOWN)
    grasp = handle + jnp.array([0.0, 0.0, 0.015])
    move = jnp.asarray(SUBTASKS["kettle"][1][:3]) - kettle
    up = jnp.array([0.0, 0.0, 0.1])
    return _waypoints([(grasp + up, down, OPEN, reach), (grasp, down, OPEN, 15.0), (grasp, down, SHUT, 8.0),
                       (grasp + up, down, SHUT, 15.0), (grasp + move + up, down, SHUT, carry_steps),
                       (grasp + move + jnp.array([0.0, 0.0, 0.01]), down, SHUT, 15.0),
                       (grasp + move + jnp.array([0.0, 0.0, 0.01]), down, OPEN, 6.0),
                       (grasp + move + jnp.array([0.0, 0.0, 0.12]), down, OPEN, 10.0)])


def subtask_waypoints(env: "Kitchen", key: jax.Array, data: mjx.Data, pace: jax.Array) -> Waypoints:
    """Every subtask's waypoints (S, K, ...), in SUBTASKS' order, from where its handle is in ``data``; the
    durations drawn per demo and scaled by ``pace``."""
    keys = jax.random.split(key, 2)
    reach = jax.random.uniform(keys[0], (len(SUBTASKS),), jnp.float32, 30.0, 40.0) * pace
    act = jax.random.uniform(keys[1], (len(SUBTASKS),), jnp.float32, 20.0, 28.0) * pace
    site, anchor = (lambda name: data.site_xpos[env.sites[name]]), (lambda name: data.xanchor[env.joints[name]])
    door_yaw = rotations.yaw_of(data.xquat[env.bodies["microdoorroot"]])
    light, slide = site("light_site"), site("slide_site")
    by_name = {
        "bottom burner": _turn_knob(site("knob2_site"), reach[0], act[0]),
        "top burner": _turn_knob(site("knob4_site"), reach[1], act[1]),
        # the switch's lever turns far enough (0.39 rad) only along the one stage's arc (in six: 0.16)
        "light switch": _push(light, (0.04, 0.0, 0.0), (-0.07, 0.0, 0.0), reach[2], act[2] / 2.0),
        "slide cabinet": _push(slide, (-0.05, 0.0, 0.0), (0.25, 0.0, 0.0), reach[3], act[3], stages=6),  # done past 0.07 m
        "hinge cabinet": _pull_door(site("hinge_site2"), anchor("right_hinge_cabinet"), 0.0, 1.3, 0.0, reach[4],
                                    act[4] * 1.5),
        "microwave": _pull_door(site("microhandle_site"), anchor("microwave"), door_yaw, -0.6, 0.3, reach[5],
                                act[5] * 1.5),
        "kettle": _move_kettle(site("kettle_site"), data.xpos[env.bodies["kettleroot"]], reach[6], act[6]),
    }
    return jax.tree.map(lambda *xs: jnp.stack(xs), *[by_name[name] for name in SUBTASKS])


def solve_ik(env: "Kitchen", start: jax.Array, pos: jax.Array, rot: jax.Array, iterations: int = 100) -> jax.Array:
    """Arm joints (7,) that put the end-effector site at ``pos`` (3,) turned ``rot`` (3, 3): damped least squares
    from ``start`` (7,), pulled toward it in the Jacobian's null space, within the joint ranges."""
    model, low, high = env.model, env.arm_range[:, 0], env.arm_range[:, 1]
    blank, qpos0 = mjx.make_data(model), jnp.asarray(INIT_QPOS, jnp.float32)

    def iterate(q, _):
        data = mjx.com_pos(model, mjx.kinematics(model, blank.replace(qpos=qpos0.at[:7].set(q))))
        here, frame = data.site_xpos[env.hand_site], data.site_xmat[env.hand_site]
        jacp, jacr = mjx.jac(model, data, here, env.hand_body)
        jac = jnp.concatenate([jacp[:7].T, jacr[:7].T])  # (6, 7)
        error = jnp.concatenate([pos - here, rotations.orientation_error(rot, frame)])
        step = jac.T @ jnp.linalg.solve(jac @ jac.T + 0.05**2 * jnp.eye(6), error)
        null = jnp.eye(7) - jnp.linalg.pinv(jac) @ jac
        return jnp.clip(q + step + null @ (0.2 * (start - q)), low, high), None

    return jax.lax.scan(iterate, start, None, length=iterations)[0]


def demo_plan(env: "Kitchen", key: jax.Array, state: State, speed: float = 1.0) -> JointPlan:
    """SUBTASKS_PER_DEMO subtasks in a random order, each planned by ``subtask_waypoints`` and solved into joint
    targets by ``solve_ik``; per demo an overall pace in [0.85, 1.2] (``scripted.pace``)."""
    keys = jax.random.split(key, 3)
    order = jax.random.permutation(keys[0], len(SUBTASKS))[:SUBTASKS_PER_DEMO]
    pace = scripted.pace(keys[1], speed)
    every = subtask_waypoints(env, keys[2], state.physics.data, pace)
    chosen = jax.tree.map(lambda x: x[order].reshape((-1,) + x.shape[2:]), every)  # (4 K, ...)
    postures = jnp.asarray([POSTURES[name] for name in SUBTASKS], jnp.float32)[order]
    first = (jnp.arange(SUBTASKS_PER_DEMO * WAYPOINTS) % WAYPOINTS) == 0
    seeds = jnp.repeat(postures, WAYPOINTS, axis=0)

    def solve(previous, waypoint):
        pos, rot, is_first, seed = waypoint
        q = solve_ik(env, jnp.where(is_first, seed, previous), pos, rot)
        return q, q

    _, arm = jax.lax.scan(solve, state.physics.data.qpos[:7], (chosen.pos, chosen.rot, first, seeds))
    targets = jnp.concatenate([arm, jnp.stack([chosen.fingers] * 2, axis=1)], axis=1)
    return JointPlan(qpos=jnp.concatenate([state.physics.data.qpos[None, :ROBOT_JOINTS], targets]),
                     arrive=scripted.arrivals(chosen.steps), subtasks=order.astype(jnp.int32))


def demo_action(env: "Kitchen", plan: JointPlan, t: jax.Array, state: State) -> jax.Array:
    """The plan's joint targets at (fractional) step ``t``, min-jerk between waypoints, plus what the arm's servos
    need to hold them against gravity (the bias forces over their stiffness)."""
    i, s = scripted.segment_at(plan.arrive, t)
    target = plan.qpos[i - 1] + s * (plan.qpos[i] - plan.qpos[i - 1])
    sag = state.physics.data.qfrc_bias[:7] / env.arm_stiffness
    return target.at[:7].add(sag)


def make_demos(num_demos: int, seed: int = 0, *, cfg: KitchenConfig | None = None, speed: float = 1.0,
               progress: bool = True) -> tuple[list[dict], dict]:
    env = Kitchen(cfg)
    return scripted.make_demos(env, functools.partial(demo_plan, env), num_demos, seed, max_steps=env.time_limit,
                               speed=speed, progress=progress, act=functools.partial(demo_action, env))

"""Scripted demonstrators for the Panda tasks: smooth waypoint plans played through the env, vmapped.

Shapes:
    W   waypoints of a plan;  N demos recorded together;  T max steps of a recording
    A plan holds eef positions (W, 3), orientations (W, 4, w-x-y-z), the gripper command used while moving
    toward each waypoint (W,) and the control step at which each is reached (W,); waypoint 0 is the start.

Between waypoints the target follows a minimum-jerk profile (position lerp, orientation slerp), so demos
start and stop gently, as a careful human teleoperator's do. A task supplies ``plan(key, state, speed)``;
``speed`` divides every duration except those the physics bounds (the gripper's closing time), so
``speed=3`` shows how fast the same motion can physically be done.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from envs import rotations
from envs.core import Env


@struct.dataclass
class Plan:
    pos: jax.Array  # (W, 3)
    quat: jax.Array  # (W, 4), all in one hemisphere so that slerp and axis-angle stay continuous
    grip: jax.Array  # (W,) +1 close, -1 open, while moving toward waypoint w
    arrive: jax.Array  # (W,) float32 control step at which waypoint w is reached, non-decreasing, arrive[0] = 0


def min_jerk(s: jax.Array) -> jax.Array:
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def segment_at(arrive: jax.Array, t: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Where (fractional) control step ``t`` falls on a plan whose waypoints are reached at ``arrive`` (K,): the
    segment's end waypoint ``i`` (1..K-1) and how far along it the min-jerk profile is, in [0, 1]."""
    i = jnp.clip(jnp.searchsorted(arrive, t, side="right"), 1, arrive.shape[0] - 1)
    t0, t1 = arrive[i - 1], arrive[i]
    return i, min_jerk(jnp.clip((t - t0) / jnp.maximum(t1 - t0, 1e-6), 0.0, 1.0))


def target_at(plan: Plan, t: jax.Array) -> jax.Array:
    """The absolute action (7,) the plan asks for at (fractional) control step ``t``; the last pose is held."""
    last = plan.arrive.shape[0] - 1
    i, s = segment_at(plan.arrive, t)
    pos = plan.pos[i - 1] + s * (plan.pos[i] - plan.pos[i - 1])
    quat = rotations.slerp(plan.quat[i - 1], plan.quat[i], s)
    grip = jnp.where(t >= plan.arrive[last], plan.grip[last], plan.grip[i])
    return jnp.concatenate([pos, rotations.quat_to_axis_angle(quat), grip[None]])


def same_hemisphere(q: jax.Array, reference: jax.Array) -> jax.Array:
    return jnp.where(jnp.sum(q * reference, axis=-1, keepdims=True) < 0, -q, q)


def pace(key: jax.Array, speed: float) -> jax.Array:
    """One demo's overall pace: a factor in [0.85, 1.2] on every duration (an operator's own tempo), / speed."""
    return jax.random.uniform(key, (), jnp.float32, 0.85, 1.2) / speed


def segment_durations(key: jax.Array, pace: jax.Array, low, high, min_steps) -> jax.Array:
    """Each segment's duration (K,) in control steps: drawn in [low, high], times ``pace``, at least ``min_steps``.

    ``min_steps`` keeps what the physics bounds (the gripper needs ~4 control steps to close, ~3 to open)
    from shrinking with the speed.
    """
    drawn = jax.random.uniform(key, (len(low),), jnp.float32, jnp.asarray(low), jnp.asarray(high))
    return jnp.maximum(drawn * pace, jnp.asarray(min_steps, jnp.float32))


def hold(key: jax.Array, pace: jax.Array, steps: tuple[float, float]) -> jax.Array:
    """A pause's duration () in control steps: drawn in ``steps`` (at speed 1), times the demo's ``pace``;
    (0, 0): none. A demonstrator holds still where the hand must catch up with its target before going on."""
    return jax.random.uniform(key, (), jnp.float32, *steps) * pace


def arrivals(durations: jax.Array) -> jax.Array:
    """Waypoint arrival steps from the durations (W - 1,) of the segments between them."""
    return jnp.concatenate([jnp.zeros((1,), jnp.float32), jnp.cumsum(durations)])


# the waypoints of a pick-and-place plan (pick_and_place), in order: a noise window or a test names them by index
PICK_AND_PLACE = ("start", "above", "hovered", "at grasp", "dwelt", "closed", "lifted", "over goal", "settled",
                  "lowered", "released", "left")


def pick_and_place(key: jax.Array, pace: jax.Array, durations: jax.Array, start: tuple[jax.Array, jax.Array],
                   above: jax.Array, grasp: jax.Array, lifted: jax.Array, over_goal: jax.Array, lowered: jax.Array,
                   left: jax.Array, *, grasp_quat: jax.Array, place_quat: jax.Array,
                   hover: tuple[float, float] = (0.0, 0.0), dwell: tuple[float, float] = (0.0, 0.0),
                   settle: tuple[float, float] = (0.0, 0.0)) -> Plan:
    """The plan of a pick-and-place demonstrator (Can's, Square's), waypoints ``PICK_AND_PLACE``: from ``start``
    (position, orientation) above the object, hold there for a ``hover``, down to the grasp, wait there open for
    a ``dwell``, close, lift, carry over the goal, hold it there for a ``settle``, lower, open, leave (each hold
    a ``hold``: the hand catches up with its target). ``durations`` (8,): the approach, descent, close, lift,
    carry, lowering, release and leaving; the hand keeps ``grasp_quat`` until the can or nut is lifted and
    turns to ``place_quat`` on the carry."""
    hover_steps, dwell_steps, settle_steps = (hold(jax.random.fold_in(key, salt), pace, steps)
                                              for salt, steps in ((3, hover), (2, dwell), (1, settle)))
    durations = jnp.concatenate([durations[:1], hover_steps[None], durations[1:2], dwell_steps[None], durations[2:5],
                                 settle_steps[None], durations[5:]])
    pos = jnp.stack([start[0], above, above, grasp, grasp, grasp, lifted, over_goal, over_goal, lowered, lowered, left])
    quat = jnp.stack([start[1]] + [grasp_quat] * 6 + [place_quat] * 5)
    grip = jnp.array([-1.0, -1.0, -1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0, -1.0])
    return Plan(pos=pos, quat=quat, grip=grip, arrive=arrivals(durations))


PlanFn = Callable[..., Plan]  # (key, state, speed, *per-episode args) -> Plan
ActFn = Callable[..., jax.Array]  # (plan, t, state) -> action
NOISE_KNOT_STEPS = 10  # control steps between the independent draws of execution_noise, linear in between


def execution_noise(key: jax.Array, steps: int, noise: tuple[float, float]) -> jax.Array:
    """A smooth random displacement (steps, 4) of the executed target: position (3, std noise[0] m) and a turn
    about world z (std noise[1] rad), drawn every NOISE_KNOT_STEPS and clipped at two standard deviations."""
    knots = -(-steps // NOISE_KNOT_STEPS) + 1
    scale = jnp.asarray([noise[0]] * 3 + [noise[1]], jnp.float32)
    drawn = jnp.clip(jax.random.normal(key, (knots, 4)), -2.0, 2.0) * scale
    t = jnp.arange(steps, dtype=jnp.float32) / NOISE_KNOT_STEPS
    return jax.vmap(lambda column: jnp.interp(t, jnp.arange(knots, dtype=jnp.float32), column), in_axes=1, out_axes=1)(drawn)


def displaced(action: jax.Array, offset: jax.Array) -> jax.Array:
    """A Panda action (7,: position, axis-angle, gripper) moved by ``offset`` (4,: position, turn about z)."""
    quat = rotations.quat_mul(rotations.yaw_quat(offset[3]), rotations.axis_angle_to_quat(action[3:6]))
    return jnp.concatenate([action[:3] + offset[:3], rotations.quat_to_axis_angle(quat), action[6:]])


def noise_weight(arrive: jax.Array, t: jax.Array, windows: tuple[tuple[int, int], ...] | None) -> jax.Array:
    """How much of the execution noise runs at step ``t`` (0 to 1): all of it where ``windows`` is None, else
    inside any window (a, b) of waypoints of a plan arriving at ``arrive``: full from waypoint a until
    NOISE_KNOT_STEPS before waypoint b, ramping up over the NOISE_KNOT_STEPS before a and down over those before b."""
    if windows is None:
        return jnp.float32(1.0)
    weight = jnp.float32(0.0)
    for a, b in windows:
        if not 0 <= a < b < arrive.shape[0]:
            raise ValueError(f"noise window {(a, b)}: needs waypoints 0 <= a < b < {arrive.shape[0]}")
        up = jnp.clip((t - arrive[a]) / NOISE_KNOT_STEPS + 1.0, 0.0, 1.0)
        down = jnp.clip((arrive[b] - t) / NOISE_KNOT_STEPS, 0.0, 1.0)
        weight = jnp.maximum(weight, up * down)
    return weight


def reset_key(key: jax.Array) -> jax.Array:
    """The key ``make_recorder``'s episode ``key`` resets its env with: a replay of the episode starts there."""
    return jax.random.split(key)[0]


def make_recorder(env: Env, plan: PlanFn, max_steps: int, speed: float = 1.0, noise: tuple[float, float] = (0.0, 0.0),
                  noise_windows: tuple[tuple[int, int], ...] | None = None, act: ActFn | None = None):
    """A jitted ``record(keys (N,), *plan_args (N, ...)) -> (obs (N, T, Do), actions (N, T, A), success (N,),
    length (N,))``.

    Each demo is played from its own reset; obs[t] is what the demonstrator saw before actions[t], and the
    recording stops (is padded with the last step) once the episode succeeds. ``plan_args``, if given, are
    per-episode arguments passed on to ``plan(key, state, speed, *args)`` (e.g. a perturbation of it).
    ``noise`` (position m, turn rad; Panda actions): the robot executes the plan's targets ``displaced`` by
    ``execution_noise`` while the recorded actions stay the plan's, so that the demos also show the way back to
    the plan from beside it (DART, Laskey et al. 2017): a policy imitating them learns to correct its own
    drift instead of meeting states no demo visited. With ``noise_windows`` (pairs of the plan's waypoints,
    ``noise_weight``) the noise runs only between them, so that what needs millimetres (a grasp) is done as
    planned. ``act(plan, t, state)``: the action at (fractional) step ``t`` from the state the robot is in
    (default ``target_at``, which ignores the state: a Panda plan of absolute poses).
    """
    act = act or (lambda p, t, state: target_at(p, t))

    def one(key: jax.Array, *plan_args):
        plan_key = jax.random.split(key)[1]
        state = env.reset(reset_key(key))
        p = plan(plan_key, state, speed, *plan_args)
        noisy = noise != (0.0, 0.0)
        offsets = execution_noise(jax.random.fold_in(plan_key, 1), max_steps, noise) if noisy else None

        def tick(carry, t):
            state, finished = carry
            action = act(p, t.astype(jnp.float32) + 1.0, state)  # where the robot should be after this step
            executed = action
            if noisy:
                executed = displaced(action, noise_weight(p.arrive, t, noise_windows) * offsets[t])
            stepped = env.step(state, executed)
            state = jax.tree.map(lambda a, b: jnp.where(finished, a, b), state, stepped)
            return (state, finished | stepped.done), (state.obs, action, finished)

        start = (state, jnp.bool_(False))
        (final, succeeded), (obs, actions, was_finished) = jax.lax.scan(tick, start, jnp.arange(max_steps))
        seen = jnp.concatenate([state.obs[None], obs[:-1]])  # the observation before each action
        length = jnp.sum(~was_finished).astype(jnp.int32)
        return seen, actions, succeeded, length

    return jax.jit(jax.vmap(one))


def make_demos(env: Env, plan: PlanFn, num_demos: int, seed: int = 0, *, max_steps: int = 120,
               batch: int | None = None, speed: float = 1.0, progress: bool = True,
               min_success: float = 0.5, noise: tuple[float, float] = (0.0, 0.0),
               noise_windows: tuple[tuple[int, int], ...] | None = None,
               act: ActFn | None = None) -> tuple[list[dict], dict]:
    """``num_demos`` successful demos [{"obs": (T, Do), "actions": (T, A)}] and the demonstrator's statistics;
    ``noise``, ``noise_windows``, ``act``: ``make_recorder``'s.

    Episodes are recorded ``batch`` at a time (default: all demos and a 10 % margin in one vmapped call).
    Failed episodes are discarded (success-filtered demos, as robomimic's); a demonstrator that fails more
    often than ``1 - min_success`` is broken and raises instead of looping for long.
    """
    from tqdm.auto import tqdm

    batch = batch or num_demos + max(2, num_demos // 10)
    record = make_recorder(env, plan, max_steps, speed, tuple(noise), noise_windows, act)
    key = jax.random.PRNGKey(seed)
    demos, tried, succeeded = [], 0, 0
    with tqdm(total=num_demos, desc="scripted demos", disable=not progress) as bar:
        while len(demos) < num_demos:
            key, batch_key = jax.random.split(key)
            obs, actions, success, length = jax.device_get(record(jax.random.split(batch_key, batch)))
            tried, succeeded = tried + batch, succeeded + int(success.sum())
            for i in np.flatnonzero(success)[: num_demos - len(demos)]:
                demos.append({"obs": np.asarray(obs[i, : length[i]], np.float32),
                              "actions": np.asarray(actions[i, : length[i]], np.float32)})
            bar.update(min(int(success.sum()), bar.total - bar.n))
            if succeeded < min_success * tried:
                raise RuntimeError(f"the scripted demonstrator succeeded in {succeeded} of {tried} episodes")
    lengths = np.array([len(d["actions"]) for d in demos])
    stats = {"tried": tried, "success_rate": succeeded / tried,
             "mean_length": float(lengths.mean()), "min_length": int(lengths.min()), "max_length": int(lengths.max())}
    return demos, stats

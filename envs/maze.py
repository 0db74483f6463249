"""The paper's 2-D point maze: absolute next-position actions, capped moves, damped reflection off walls.

Shapes:
    W   wall segments, each (x1, y1, x2, y2)
    obs = position (2,); action = the absolute target position (2,)

The default layout is an S-shaped corridor (two U-turns, four corners) in a 3 x 3 box: long straights
reward a fast tempo, the corners punish one. A move is capped at half the maze width; a move through a
wall stops at the wall and continues along the mirrored direction for damping times the remaining
distance, at most ``max_reflection``; a reflected move that meets another wall stops just before it.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from envs.core import State, finish_step, strongly_typed

S_MAZE_WALLS = (
    (0.0, 0.0, 3.0, 0.0), (3.0, 0.0, 3.0, 3.0), (3.0, 3.0, 0.0, 3.0), (0.0, 3.0, 0.0, 0.0),  # the box
    (0.0, 1.0, 2.0, 1.0),  # lower wall: gap on the right
    (1.0, 2.0, 3.0, 2.0),  # upper wall: gap on the left
)
_EPS = 1e-3  # how far before a wall a blocked move stops


@dataclasses.dataclass(frozen=True)
class MazeConfig:
    walls: tuple[tuple[float, float, float, float], ...] = S_MAZE_WALLS
    width: float = 3.0
    start_low: tuple[float, float] = (0.3, 0.3)
    start_high: tuple[float, float] = (0.7, 0.7)
    goal: tuple[float, float] = (2.5, 2.5)
    goal_radius: float = 0.25
    max_step_fraction: float = 0.5  # of the maze width
    damping: float = 0.5
    max_reflection: float = 0.3
    time_limit: int = 64
    demo_clearance: float = 0.08  # how far the RRT* demos stay from every wall: close enough that a x3 tempo hits corners

    @property
    def max_step(self) -> float:
        return self.max_step_fraction * self.width


def default_config() -> MazeConfig:
    return MazeConfig()


def first_hit(origin: jax.Array, move: jax.Array, walls: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Fraction s in (0, 1] of ``move`` at which the segment first meets a wall (1 if none), and its unit normal."""
    starts, edges = walls[:, :2], walls[:, 2:] - walls[:, :2]
    cross = lambda a, b: a[..., 0] * b[..., 1] - a[..., 1] * b[...,0]  # noqa: E731
    denom = cross(move[None, :], edges)
    parallel = jnp.abs(denom) < 1e-9
    safe = jnp.where(parallel, 1.0, denom)
    rel = starts - origin[None, :]
    s = cross(rel, edges) / safe
    u = cross(rel, move[None, :]) / safe
    hits = ~parallel & (s > 1e-9) & (s <= 1.0) & (u >= 0.0) & (u <= 1.0)
    s = jnp.where(hits, s, 1.0)
    index = jnp.argmin(s)
    edge = edges[index]
    normal = jnp.stack([-edge[1], edge[0]]) / jnp.linalg.norm(edge)
    return s[index], normal


def move_point(position: jax.Array, target: jax.Array, cfg: MazeConfig, walls: jax.Array) -> jax.Array:
    """One env step of the point robot toward ``target``."""
    move = target - position
    length = jnp.linalg.norm(move)
    move = move * jnp.minimum(1.0, cfg.max_step / jnp.maximum(length, 1e-12))
    length = jnp.minimum(length, cfg.max_step)
    s, normal = first_hit(position, move, walls)
    blocked = s < 1.0
    back_off = _EPS / jnp.maximum(length, 1e-12)
    contact = position + jnp.maximum(s - back_off, 0.0) * move
    direction = move / jnp.maximum(length, 1e-12)
    mirrored = direction - 2.0 * jnp.dot(direction, normal) * normal
    bounce = mirrored * jnp.minimum(cfg.damping * (1.0 - s) * length, cfg.max_reflection)
    s2, _ = first_hit(contact, bounce, walls)
    bounce_length = jnp.linalg.norm(bounce)
    bounced = contact + jnp.where(s2 < 1.0, jnp.maximum(s2 - _EPS / jnp.maximum(bounce_length, 1e-12), 0.0), 1.0) * bounce
    return jnp.where(blocked, bounced, position + move)


class Maze:
    """Pure reset / step; vmap for batches; ``envs.core.step_chunk`` for chunks with auto-reset."""

    observation_size = 2
    action_size = 2

    def __init__(self, cfg: MazeConfig | None = None):
        self.cfg = cfg or default_config()
        self.time_limit = self.cfg.time_limit
        self.walls = jnp.asarray(self.cfg.walls, jnp.float32)
        self.goal = jnp.asarray(self.cfg.goal, jnp.float32)

    def reset(self, key: jax.Array) -> State:
        key, start_key = jax.random.split(key)
        position = jax.random.uniform(start_key, (2,), jnp.float32, jnp.asarray(self.cfg.start_low),
                                      jnp.asarray(self.cfg.start_high))
        return strongly_typed(State(physics=position, obs=position, reward=jnp.float32(0.0), done=jnp.bool_(False),
                                    truncated=jnp.bool_(False), steps=jnp.int32(0), key=key,
                                    metrics={"success": jnp.float32(0.0), "path_length": jnp.float32(0.0)}))

    def step(self, state: State, action: jax.Array) -> State:
        position = move_point(state.physics, action.astype(jnp.float32), self.cfg, self.walls)
        at_goal = jnp.linalg.norm(position - self.goal) < self.cfg.goal_radius
        travelled = state.metrics["path_length"] + jnp.linalg.norm(position - state.physics)
        state = state.replace(metrics={**state.metrics, "path_length": travelled})
        return finish_step(self, state, position, position, at_goal)


# ---------------------------------------------------------------- RRT* demonstrations (NumPy, host side)


def _segments_clear(p: np.ndarray, q: np.ndarray, walls: np.ndarray, margin: float) -> np.ndarray:
    """For segments p[m]-q[m] (M, 2): whether each stays at least ``margin`` from every wall (M,)."""
    p, q = p[:, None, :], q[:, None, :]
    a, b = walls[None, :, :2], walls[None, :, 2:]

    def point_seg(x, s0, s1):
        e = s1 - s0
        t = np.clip(((x - s0) * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-12), 0.0, 1.0)
        return np.linalg.norm(s0 + t[..., None] * e - x, axis=-1)

    # two segments are margin apart iff they do not cross and all four end-to-segment distances are
    d = np.minimum.reduce([point_seg(p, a, b), point_seg(q, a, b), point_seg(a, p, q), point_seg(b, p, q)])
    cross = lambda u, v: u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]  # noqa: E731
    crossing = (cross(b - a, p - a) * cross(b - a, q - a) < 0) & (cross(q - p, a - p) * cross(q - p, b - p) < 0)
    return np.all((d >= margin) & ~crossing, axis=1)


def rrt_star(start: np.ndarray, cfg: MazeConfig, rng: np.random.Generator, *, step: float = 0.3,
             iterations: int = 1200, margin: float = 0.25, goal_bias: float = 0.1) -> np.ndarray:
    """An RRT* path (P, 2) from start to the goal region; every edge is at most ``step`` long."""
    walls = np.asarray(cfg.walls, np.float64)
    goal = np.asarray(cfg.goal, np.float64)
    points = np.zeros((iterations + 1, 2))
    parents = np.full(iterations + 1, -1)
    costs = np.zeros(iterations + 1)
    points[0], count, best = start, 1, None
    for _ in range(iterations):
        sample = goal if rng.uniform() < goal_bias else rng.uniform(margin, cfg.width - margin, 2)
        dists = np.linalg.norm(points[:count] - sample, axis=1)
        nearest = int(np.argmin(dists))
        new = points[nearest] + (sample - points[nearest]) * min(1.0, step / max(dists[nearest], 1e-12))
        if not _segments_clear(points[nearest][None], new[None], walls, margin)[0]:
            continue
        dists = np.linalg.norm(points[:count] - new, axis=1)
        near = np.flatnonzero(dists <= step)
        near = near[_segments_clear(points[near], np.broadcast_to(new, (len(near), 2)), walls, margin)]
        parent = near[np.argmin(costs[near] + dists[near])] if len(near) else nearest
        index, count = count, count + 1
        points[index], parents[index] = new, parent
        costs[index] = costs[parent] + np.linalg.norm(new - points[parent])
        better = near[costs[index] + dists[near] < costs[near]]  # rewire through the new node
        parents[better], costs[better] = index, costs[index] + dists[better]
        if np.linalg.norm(new - goal) < cfg.goal_radius * 0.5 and (best is None or costs[index] < costs[best]):
            best = index
    if best is None:
        raise RuntimeError("RRT* found no path to the goal; raise `iterations`")
    path, node = [], best
    while node != -1:
        path.append(points[node])
        node = parents[node]
    return np.asarray(path[::-1])


def resample(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points at equal arc-length ``spacing`` along a polyline (its end included)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    stops = np.append(np.arange(0.0, arc[-1], spacing), arc[-1])
    return np.stack([np.interp(stops, arc, path[:, d]) for d in range(path.shape[1])], axis=1)


def make_demos(num_demos: int, seed: int = 0, cfg: MazeConfig | None = None, *, step_range=(0.18, 0.26),
               progress: bool = True) -> list[dict[str, np.ndarray]]:
    """Slow, successful demos: an RRT* path walked at a per-demo speed, trimmed at the goal.

    Each demo is {"obs": (T, 2), "actions": (T, 2)} with actions[t] = obs[t + 1] (absolute targets).
    """
    from tqdm.auto import tqdm

    cfg = cfg or default_config()
    rng = np.random.default_rng(seed)
    goal = np.asarray(cfg.goal)
    demos = []
    for _ in tqdm(range(num_demos), desc="maze RRT* demos", disable=not progress):
        start = rng.uniform(cfg.start_low, cfg.start_high)
        points = resample(rrt_star(start, cfg, rng, margin=cfg.demo_clearance), rng.uniform(*step_range))
        inside = np.flatnonzero(np.linalg.norm(points - goal, axis=1) < cfg.goal_radius)
        points = points[: inside[0] + 1]
        demos.append({"obs": points[:-1].astype(np.float32), "actions": points[1:].astype(np.float32)})
    return demos

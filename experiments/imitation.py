"""How well pre-trained policies imitate their demos: success, execution time, the phase where rollouts fail,
and success by the object's initial yaw, for each (method, seed) lane pre-trained side by side.

    python experiments/imitation.py --task square --seeds 4 --out runs/imitation/square.json
    python experiments/imitation.py --task square --obs-history 2 --out runs/imitation/square_hist2.json
    python experiments/imitation.py --task can --eval-at 50000 100000 --out runs/imitation/can.json
    python experiments/imitation.py --task square --demo-settle 0 0 --out runs/imitation/square_unheld.json
    python experiments/imitation.py --task can --demo-drop-margin 0.07 --demo-settle 9 12 --out runs/imitation/can_held.json

One variant per call: the options below change the policy's input (``--obs-history``, ``--obs-normaliser``),
its network (``--denoiser``, ``--obs-encoder``, ``--policy``) or its training (``--pretrain-steps``, ``--lr``), the rest is the experiment
file's. Every lane is evaluated on the same initial states, deterministically (as the experiments
evaluate), one episode per env; the JSON is rewritten after each evaluation point, so a killed run keeps
what it measured. Beside it, <out>_paths.npz holds the latest point's rollouts (the object's path at chunk
starts, success, initial yaw, grasp offsets) and, for Can and Square, <out>_paths.png draws them from above;
the JSON counts how the failures ended (never lifted, dropped, still held at the time limit) and how far
the policy's hand was from the demonstrator's grasp where it closed the gripper (``square.grasp_offset``,
``can.grasp_offset``), and how fast and evenly the successes and the drops carried the object
(``carry_speed``). ``--legacy-nut``: Square with the nut of sajax's earlier scene (density 1000, MuJoCo's
default contact, dropped from 2 cm), for comparison with robosuite's (the default).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import time
from typing import Literal

import flax.serialization
import jax
import jax.numpy as jnp
import numpy as np

import sajax  # noqa: F401  (first: applies the CPU XLA fix before JAX starts)
from envs import can, core, rotations, square
from sajax import data, experiment, pipeline, platform, pretrain, report
from sajax.errors import InputError
from sajax.io import atomic_path, write_json
from sajax.rollout import act_and_step

PHASED = {"square": square, "can": can}  # tasks whose rollouts are also tallied by phase and grasp
CLOSING = -0.95  # the gripper's command (-1 open, +1 shut) above which a policy has begun to close it
YAW_BINS = 12


@dataclasses.dataclass(frozen=True)
class Args(experiment.DemonstratorOptions):
    task: Literal["lift", "can", "square"] = "square"
    """the experiment whose env, demos and policy are used (experiments/<task>_dppo.py)"""
    method: tuple[Literal["speedaug", "noaccel", "accel"], ...] = ("speedaug", "noaccel")
    """pre-training methods, vmapped side by side"""
    vmax: float = 3.0
    """SpeedAug's maximum tempo"""
    v: float = 3.0
    """Accel's constant tempo (the paper's: 3)"""
    seeds: int = 2
    """seeds per method"""
    episodes: int = 400
    """evaluation rollouts per lane"""
    pretrain_steps: int | None = None
    """gradient steps (the experiment's if unset)"""
    eval_at: tuple[int, ...] = ()
    """evaluate after these gradient steps too (the last step always)"""
    lr: float | None = None
    """peak learning rate of the cosine schedule (the experiment's if unset)"""
    denoiser: Literal["unet", "mlp"] | None = None
    """noise predictor (the experiment's if unset)"""
    obs_encoder: tuple[int, ...] | None = None
    """the MLP denoiser's obs encoder widths, e.g. 512 64 (the experiment's if unset; given without widths: none)"""
    policy: Literal["ddpm", "flow"] = "ddpm"
    """the policy's generative process: DDPM or flow matching (10 Euler steps)"""
    obs_history: int = 1
    """observations the policy conditions on: the current one and obs_history - 1 before it"""
    obs_normaliser: Literal["minmax", "std"] = "minmax"
    """how observations are scaled (data.Normaliser); actions are always min-max"""
    legacy_nut: bool = False
    """Square only: the nut of sajax's earlier scene instead of robosuite's"""
    grasp_reach: float | None = None
    """Square only: where the demonstrator closes on the handle, m from the nut's centre (default: the middle
    of the handle's part outside the ring, 0.0615; 0.054: the handle's centre)"""
    demo_noise_windows: tuple[int, ...] | None = None
    """Square and Can: where that noise runs, as pairs of demo_plan's waypoints (scripted.PICK_AND_PLACE; default
    0 3: from the start to the grasp; 0 3 6 7 adds the carry, from the object lifted to over the goal)"""
    demos: int | None = None
    """demos to generate when the demo file is missing (the experiment's if unset)"""
    demo_file: str | None = None
    """a robomimic-layout HDF5 file instead of the generated runs/demos/<task>_<fingerprint>.hdf5"""
    out: str = "runs/imitation.json"
    """the JSON written after each evaluation point (the latest point's EMA params beside it, <out>_params.msgpack)"""
    params: str | None = None
    """instead of pre-training, roll out the EMA params an earlier run saved (its <out>_params.msgpack), given
    that run's options"""
    progress: bool = True


LEGACY_NUT = dict(nut_material=(("density", "1000"),), drop_height=0.02)


def chosen_experiment(args: Args) -> experiment.Experiment:
    """The experiment of ``args.task`` with the scene and demonstrator options given (``experiment.with_env_config``
    refuses one the task's config lacks)."""
    if args.legacy_nut and args.task != "square":
        raise InputError("--legacy-nut is for --task square")
    windows = args.demo_noise_windows
    if windows is not None:
        if len(windows) % 2:
            raise InputError(f"--demo-noise-windows takes pairs of waypoints, got {len(windows)} numbers")
        windows = tuple(zip(windows[::2], windows[1::2], strict=True))
    options = {**args.demonstrator_fields(),
               **experiment.options_given(grasp_reach=args.grasp_reach, demo_noise_windows=windows)}
    # the changed config keys the demo file too
    return experiment.with_env_config(experiment.load(args.task), **(LEGACY_NUT if args.legacy_nut else {}), **options)


def rollouts(env, policy, norms, params, key, episodes: int, phased) -> dict:
    """Deterministic first episodes of ``episodes`` envs: success (E,), length (E,), initial yaw (E,), the
    object's path at chunk starts (E, C, 3) and while alive (E, C); for a task module with ``phases`` and
    ``goal_box`` (``phased``) also which of its PHASES each reached (E, P), whether the object was still lifted
    at the end (E,), its closest approach in x, y to the goal's centre while lifted (E,; inf if never), where
    the episode left it (E, 3: x, y from the goal's centre, z above where it first came to rest) and the
    hand's ``grasp_offset`` from the demonstrator's grasp where the policy first closed the gripper (E, K),
    and at every chunk start that of the hand and of the chunk's first commanded action (E, C, K)."""
    num_chunks = math.ceil(env.time_limit / policy.exec_horizon)
    start = jax.vmap(env.reset)(jax.random.split(key, episodes))

    def chunk(carry, key):
        state, ended, success, length = carry
        pos = jax.vmap(lambda p: env.object_pose(p)[0])(state.physics)
        closing = state.physics.grip > CLOSING  # whether the gripper has begun to close
        before = state.physics
        state, step = act_and_step(policy, env, norms, params, params, state, key, deterministic=True)
        if phased is None:
            grasp = commanded = jnp.zeros((episodes, 0))
        else:  # the hand, and the chunk's first action, against the demonstrator's grasp
            offset = jax.vmap(functools.partial(phased.grasp_offset, env))
            grasp, commanded = offset(before), offset(before, norms.action.denormalise(step.chain[:, -1, 0]))
        newly = (step.done | step.truncated) & ~ended
        success = jnp.where(newly, step.done, success)
        length = jnp.where(newly, step.episode_length, length)
        return (state, ended | newly, success, length), (pos, ~ended, grasp, commanded, closing & ~ended)

    no = jnp.zeros(episodes, bool)
    (_, _, success, length), series = jax.lax.scan(
        chunk, (start, no, no, jnp.zeros(episodes, jnp.int32)), jax.random.split(jax.random.fold_in(key, 1), num_chunks))
    paths, alive, grasp, commanded, closing = (jnp.swapaxes(x, 0, 1) for x in series)
    yaw = jax.vmap(lambda p: rotations.yaw_of(env.object_pose(p)[1]))(start.physics)
    out = {"success": success, "length": length, "yaw": jnp.mod(yaw, 2 * jnp.pi), "paths": paths, "alive": alive}
    if phased is not None:
        inside = phased.phases(env, paths) & alive[..., None]  # (E, C, P)
        # phases are read at chunk starts, and a success ends the episode inside a chunk, before the next read:
        # a success has passed every phase (the object cannot reach the goal region without being lifted over it)
        out["reached"] = jnp.any(inside, axis=1) | success[:, None]
        last = jnp.sum(alive, axis=1) - 1
        out["lifted"] = inside[..., 0]  # (E, C): at which chunk starts the object was up
        out["lifted_at_end"] = jnp.take_along_axis(inside[..., 0], last[:, None], axis=1)[:, 0]
        low, high = (jnp.asarray(c, jnp.float32) for c in phased.goal_box(env))
        distance = jnp.linalg.norm(paths[..., :2] - (low + high) / 2, axis=-1)
        out["closest"] = jnp.min(jnp.where(inside[..., 0], distance, jnp.inf), axis=1)
        # where each episode left the object: x, y from the goal's centre, z above where it first came to rest
        rest = paths[:, min(1, paths.shape[1] - 1), 2]
        end = jnp.take_along_axis(paths, last[:, None, None], axis=1)[:, 0]
        out["end_offset"] = jnp.concatenate([end[:, :2] - (low + high) / 2, (end[:, 2] - rest)[:, None]], axis=1)
        # read at the first chunk start after the policy commanded the gripper shut (the hand holds still
        # while the fingers close); NaN where it never did
        first = jnp.argmax(closing, axis=1)
        at_close = jnp.take_along_axis(grasp, first[:, None, None], axis=1)[:, 0]
        out["grasp_offset"] = jnp.where(jnp.any(closing, axis=1)[:, None], at_close, jnp.nan)
        # every chunk start's: how the hand, and what the policy commanded, approached the grasp (E, C, K)
        out["hand_offsets"], out["commanded_offsets"] = grasp, commanded
    return out


def by_yaw(values: np.ndarray, yaw: np.ndarray, reduce) -> list[float]:
    """``reduce`` (e.g. np.mean) of ``values`` (E,) over each of YAW_BINS equal bins of ``yaw`` (E, rad); NaN
    where no value falls in a bin."""
    bins = np.minimum((np.mod(yaw, 2 * np.pi) / (2 * np.pi) * YAW_BINS).astype(int), YAW_BINS - 1)
    return [float(reduce(values[bins == b])) if (bins == b).any() else float("nan") for b in range(YAW_BINS)]


FIT_STEPS = 60  # demo steps whose chunks demo_fit compares: the approach and descent to the grasp


def demo_fit(policy, norms, params, demos, key: jax.Array) -> dict:
    """How closely the policy reproduces its own demos, open loop: at every exec-horizon-th step of each demo's
    first FIT_STEPS, its deterministic chunk from the demo's observation against the demo's next H actions.
    The median position (mm) and rotation (deg) error of the chunk's actions, over all, by the object's
    initial yaw (YAW_BINS; robomimic's object key starts with the object's position and xyzw quaternion) and
    by the step the chunk starts at (``starts``): a
    policy that fits its demos but fails its rollouts drifts from them; one that does not fit them underfits."""
    horizon, starts = policy.horizon, range(0, FIT_STEPS, policy.exec_horizon)
    obs, target, yaw = [], [], []
    for demo in demos:
        padded = np.concatenate([demo["actions"], np.repeat(demo["actions"][-1:], FIT_STEPS + horizon, axis=0)])
        obs += [demo["obs"][min(t, len(demo["obs"]) - 1)] for t in starts]
        target += [padded[t:t + horizon] for t in starts]
        quat = demo["obs"][0, 3:7]
        yaw += [float(rotations.yaw_of(jnp.asarray(rotations.xyzw_to_wxyz(quat))))] * len(starts)
    chunk, _ = policy.act(params, params, norms.obs.normalise(jnp.asarray(np.stack(obs))), key, deterministic=True)
    actions, target = norms.action.denormalise(chunk), jnp.asarray(np.stack(target))
    position_mm = 1000 * jnp.linalg.norm(actions[..., :3] - target[..., :3], axis=-1).mean(axis=-1)
    rotation = rotations.angle_between(rotations.axis_angle_to_quat(actions[..., 3:6]),
                                       rotations.axis_angle_to_quat(target[..., 3:6]))
    position_mm, rotation_deg = np.asarray(position_mm), np.degrees(np.asarray(rotation.mean(axis=-1)))
    yaw = np.asarray(yaw)
    by_start = lambda x: np.median(x.reshape(len(demos), len(starts)), axis=0).tolist()  # noqa: E731
    return {"position_mm": float(np.median(position_mm)), "rotation_deg": float(np.median(rotation_deg)),
            "position_mm_by_yaw": by_yaw(position_mm, yaw, np.median),
            "rotation_deg_by_yaw": by_yaw(rotation_deg, yaw, np.median),
            "starts": list(starts), "position_mm_by_start": by_start(position_mm),
            "rotation_deg_by_start": by_start(rotation_deg)}


def carry_speed(paths: np.ndarray, lifted: np.ndarray, members: np.ndarray) -> dict:
    """How fast the ``members`` (E,) carried the object, from its positions at chunk starts (E, C, 3) while
    ``lifted`` (E, C): the median distance it moved over a chunk (mm) and the median change of that from one
    chunk to the next (mm): a policy that executes chunk after chunk at one tempo changes it little, one that
    switches tempo between chunks jerks what it carries. NaN where no member carried it over two chunks."""
    moved = np.linalg.norm(np.diff(paths, axis=1), axis=-1) * 1000  # (E, C - 1)
    up = (lifted[:, 1:] & lifted[:, :-1]) & members[:, None]
    change, both = np.abs(np.diff(moved, axis=1)), up[:, 1:] & up[:, :-1]
    return {"speed": float(np.median(moved[up])) if up.any() else float("nan"),
            "change": float(np.median(change[both])) if both.any() else float("nan")}


def offset_sizes(offset: np.ndarray, names: tuple[str, ...], members: np.ndarray) -> dict:
    """The median size of each grasp offset (E, K; a task's GRASP_OFFSET ``names``) over the ``members`` (E,) that
    closed the gripper (no NaN): mm, a turn in deg; NaN where none did."""
    closed = members & ~np.isnan(offset[:, 0])
    size = np.abs(offset) * np.asarray([np.degrees(1.0) if n == "turn" else 1000.0 for n in names])
    return {f"{n} {'deg' if n == 'turn' else 'mm'}": float(np.median(size[closed, i])) if closed.any() else float("nan")
            for i, n in enumerate(names)}


def summarise(rollout: dict, phase_names: tuple[str, ...], offset_names: tuple[str, ...] = ()) -> dict:
    """One lane's numbers from its ``rollouts`` (NumPy arrays): success, execution time, success by initial yaw
    and, for a phased task, the phases reached and how the failures ended (never lifted, dropped, still held)
    with the median closest approach (cm) of the failures that lifted, where those still holding it at the end
    left it (mm, signed medians) and how far (cm, median) those that never lifted moved the object; with
    ``offset_names`` too (the task's GRASP_OFFSET) the median size of each grasp offset (mm, a turn in deg) of
    the successes, of the failures that dropped the object and of those that never lifted it, and the share of
    rollouts that never closed the gripper."""
    success, length = rollout["success"], rollout["length"]
    out = {"success_rate": float(success.mean()),
           "execution_time": float(length[success].mean()) if success.any() else float("nan"),
           "success_by_yaw": by_yaw(success, rollout["yaw"], np.mean)}
    if phase_names:
        reached, held = rollout["reached"], rollout["lifted_at_end"]
        out["phases"] = {name: float(reached[:, i].mean()) for i, name in enumerate(phase_names)}
        failed = ~success
        never_lifted = failed & ~reached[:, 0]
        dropped = failed & reached[:, 0] & ~held
        out["failures"] = {"never lifted": float(never_lifted.mean()), "dropped": float(dropped.mean()),
                           "held to the end": float((failed & held).mean())}
        approach = rollout["closest"][failed & reached[:, 0]]
        out["failed_closest_cm"] = float(np.median(approach) * 100) if approach.size else float("nan")
        # where the failures still holding the object left it (signed medians: a systematic miss shows its side)
        left = rollout["end_offset"][failed & held] * 1000
        out["held_end_mm"] = {axis: float(np.median(left[:, i])) if left.size else float("nan")
                              for i, axis in enumerate(("x", "y", "up"))}
        # how far the grasps that never lifted moved the object: ~0 never touched it, cm pushed it aside
        unlifted = np.flatnonzero(never_lifted)
        if unlifted.size and rollout["paths"].shape[1] > 1:
            paths, last = rollout["paths"][unlifted], rollout["alive"][unlifted].sum(axis=1) - 1
            landed = paths[:, 1, :2]  # after the first chunk: the object has come to rest from its reset
            moved = np.linalg.norm(paths[np.arange(unlifted.size), last, :2] - landed, axis=-1)
            out["unlifted_moved_cm"] = float(np.median(moved) * 100)
        out["carry_mm_per_chunk"] = {group: carry_speed(rollout["paths"], rollout["lifted"], members)
                                     for group, members in (("succeeded", success), ("dropped", dropped))}
        if offset_names:
            offset = rollout["grasp_offset"]
            out["grasp_offset"] = {group: offset_sizes(offset, offset_names, members) for group, members in
                                   (("succeeded", success), ("dropped", dropped), ("never lifted", never_lifted))}
            out["never_closed"] = float(np.isnan(offset[:, 0]).mean())
    return out


def plot_paths(path: str, result: dict, rollout: dict, box) -> None:
    """The object's paths, one column per method (its first seed): from above (the goal's box in black, a dot
    at each initial position) and its height over time; successes green, failures red."""
    methods = list(dict.fromkeys(m for m, _ in result["lanes"]))
    fig, axes = report.subplots(2, len(methods), figsize=(4.5 * len(methods), 8), squeeze=False)
    for column, method in enumerate(methods):
        top, side = axes[0, column], axes[1, column]
        lane = [m for m, _ in result["lanes"]].index(method)
        paths, alive, success = rollout["paths"][lane], rollout["alive"][lane], rollout["success"][lane]
        for episode in range(paths.shape[0]):
            xyz = paths[episode, alive[episode]]
            color = "tab:green" if success[episode] else "tab:red"
            top.plot(xyz[:, 0], xyz[:, 1], color=color, alpha=0.4, lw=0.8)
            top.plot(xyz[:1, 0], xyz[:1, 1], "o", color=color, alpha=0.6, ms=2.5)
            side.plot(np.arange(len(xyz)), xyz[:, 2], color=color, alpha=0.3, lw=0.8)
        (x0, y0), (x1, y1) = box
        top.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="black", lw=1.2)
        top.set_aspect("equal")
        top.set_title(f"{method} seed {result['lanes'][lane][1]}: {success.mean():.2f} success")
        top.set_xlabel("x (m)")
        top.set_ylabel("y (m)")
        side.set_xlabel("policy chunk")
        side.set_ylabel("height (m)")
    report.save_figure(fig, path)


def main(args: Args) -> dict:
    platform.enable_compilation_cache()
    task = chosen_experiment(args)
    lanes = [(m, s) for m in args.method for s in range(args.seeds)]
    single_frame_env = task.make_env()
    env = core.with_frames(single_frame_env, args.obs_history)
    demos = experiment.load_or_make_demos(task, single_frame_env, args.demo_file, args.demos, progress=args.progress)
    policy_demos = data.stack_frames(demos, args.obs_history)
    dataset = data.ChunkDataset.from_demos(policy_demos, args.obs_normaliser)
    norms = dataset.normalisers
    policy = dataclasses.replace(task.policy, obs_dim=env.observation_size,
                                 denoiser=args.denoiser or task.policy.denoiser,
                                 mlp_obs_dims=task.policy.mlp_obs_dims if args.obs_encoder is None else args.obs_encoder,
                                 kind=args.policy)
    cfg = dataclasses.replace(task.pretrain, steps=args.pretrain_steps or task.pretrain.steps,
                              lr=args.lr or task.pretrain.lr)
    if cfg.lr_final > cfg.lr:
        cfg = dataclasses.replace(cfg, lr_final=cfg.lr)
    tempos = np.asarray([pretrain.tempo_range(m, args.vmax, args.v) for m, _ in lanes], np.float32)
    init, run = pretrain.make_pretrain(cfg, policy, dataset, float(tempos.max()))
    keys = pipeline.rl_lane_keys(lanes)
    state = jax.jit(jax.vmap(init, in_axes=(0, 0, 0, None)))(keys, jnp.asarray(tempos[:, 0]), jnp.asarray(tempos[:, 1]),
                                                             jnp.ones(dataset.size))
    run = jax.jit(jax.vmap(run), donate_argnums=0)
    phased = PHASED.get(args.task)
    # every lane on the same initial states: the key is shared, only the params are vmapped
    evaluate = jax.jit(jax.vmap(lambda p, k: rollouts(env, policy, norms, p, k, args.episodes, phased), in_axes=(0, None)))
    eval_key = jax.random.key(12345)
    if pipeline.compiles_ahead():  # on a GPU the evaluation compiles (about as long as pre-training) meanwhile
        pipeline.compile_ahead([(evaluate, (jax.eval_shape(lambda s: s.ema_params, state), eval_key))])
    calls = -(-cfg.steps // cfg.steps_per_call)
    points = sorted({min(-(-s // cfg.steps_per_call), calls) for s in args.eval_at} | {calls})
    result = {"task": args.task, "args": dataclasses.asdict(args), "pretrain": dataclasses.asdict(cfg),
              "policy": dataclasses.asdict(policy), "demos": len(demos), "device": str(jax.devices()[0]),
              "lanes": [list(lane) for lane in lanes], "points": []}
    def record(step: int, params, losses: list, train_s: float) -> None:
        begin = time.perf_counter()
        out = jax.device_get(evaluate(params, eval_key))
        point = {"step": step, "loss": np.mean(losses[-10:], axis=0).tolist() if losses else None,
                 "pretrain_s": train_s, "eval_s": time.perf_counter() - begin,
                 "lanes": [summarise({k: v[i] for k, v in out.items()}, *((phased.PHASES, phased.GRASP_OFFSET)
                                                                      if phased else ((), ())))
                           for i in range(len(lanes))]}
        for i, lane in enumerate(point["lanes"]):
            lane["demo_fit"] = demo_fit(policy, norms, jax.tree.map(lambda x, i=i: x[i], params), policy_demos,
                                        jax.random.fold_in(eval_key, 2))
        result["points"].append(point)
        write_json(args.out, result)
        save_paths(args.out, result, out, phased and phased.goal_box(single_frame_env))
        print(table(result, point), flush=True)

    if args.params is not None:
        step, params = load_params(args.params, state.ema_params)
        record(step, params, [], 0.0)
        return result
    from tqdm.auto import tqdm

    started, losses = time.perf_counter(), []
    for call in tqdm(range(calls), desc=f"pre-train x{len(lanes)}", disable=not args.progress):
        state, metrics = run(state)
        losses.append(np.asarray(metrics["losses/bc"]))
        if call + 1 in points:
            step = (call + 1) * cfg.steps_per_call
            save_params(args.out, step, state.ema_params)
            record(step, state.ema_params, losses, time.perf_counter() - started)
            started = time.perf_counter()
    return result


def save_params(out: str, step: int, params) -> None:
    """Every lane's EMA params (and the step they were taken at) beside the JSON: <out>_params.msgpack."""
    blob = flax.serialization.msgpack_serialize({"step": step, "params": flax.serialization.to_state_dict(
        jax.device_get(params))})
    with atomic_path(f"{os.path.splitext(out)[0]}_params.msgpack") as tmp, open(tmp, "wb") as f:
        f.write(blob)


def load_params(path: str, like) -> tuple[int, object]:
    """(step, params) from ``save_params``' file, in the structure of ``like`` (this run's lanes and policy)."""
    try:
        with open(path, "rb") as f:
            saved = flax.serialization.msgpack_restore(f.read())
        params = flax.serialization.from_state_dict(like, saved["params"])
    except FileNotFoundError:
        raise InputError(f"no params file {path}") from None
    except (ValueError, KeyError, TypeError) as err:
        raise InputError(f"{path} is not a params file of this run's lanes and policy: {err}") from None
    mismatched = [a.shape for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(like)) if a.shape != b.shape]
    if mismatched:
        raise InputError(f"{path} holds params of other shapes (e.g. {mismatched[0]}) than this run's lanes and policy")
    return int(saved["step"]), jax.tree.map(jnp.asarray, params)


def save_paths(out: str, result: dict, rollout: dict, box) -> None:
    """The latest point's rollouts beside the JSON: <out>_paths.npz (every lane's object paths, alive masks,
    success, initial yaw) and, for a task with a goal ``box``, <out>_paths.png (``plot_paths``)."""
    stem = os.path.splitext(out)[0]
    with atomic_path(f"{stem}_paths.npz") as tmp, open(tmp, "wb") as f:
        kept = ("paths", "alive", "lifted", "success", "yaw", "end_offset", "grasp_offset", "hand_offsets",
                "commanded_offsets")
        np.savez_compressed(f, **{k: rollout[k] for k in kept if k in rollout},
                            lanes=np.asarray([f"{m} {s}" for m, s in result["lanes"]]))
    if box is not None:
        plot_paths(f"{stem}_paths.png", result, rollout, box)


def table(result: dict, point: dict) -> str:
    """The point's lanes as a markdown table, and each method's mean with its 95 % interval over seeds."""
    phase_names = list(point["lanes"][0].get("phases", {}))
    failure_names = list(point["lanes"][0].get("failures", {}))
    moved = any("unlifted_moved_cm" in lane for lane in point["lanes"])
    columns = phase_names + [f"failed: {n}" for n in failure_names] + ["never lifted: moved cm"] * moved
    lines = [f"{result['task']} after {point['step']} steps, {result['args']['episodes']} rollouts per lane",
             "| lane | success | execution time |" + "".join(f" {n} |" for n in columns),
             "|---|---|---|" + "---|" * len(columns)]
    for (method, seed), lane in zip(result["lanes"], point["lanes"]):
        values = ([lane["phases"][n] for n in phase_names] + [lane["failures"][n] for n in failure_names]
                  + [lane.get("unlifted_moved_cm", float("nan"))] * moved)
        lines.append(f"| {method} {seed} | {lane['success_rate']:.3f} | {lane['execution_time']:.1f} |"
                     + "".join(f" {v:.2f} |" for v in values))
    for (method, seed), lane in zip(result["lanes"], point["lanes"]):
        if "demo_fit" in lane:
            fit = lane["demo_fit"]
            lines.append(f"{method} {seed}, its chunks on its demos' first {FIT_STEPS} steps: {fit['position_mm']:.1f} mm, "
                         f"{fit['rotation_deg']:.1f} deg (median); deg by initial yaw: "
                         + " ".join(f"{v:.0f}" for v in fit["rotation_deg_by_yaw"]) + "; deg by start step "
                         + " ".join(f"{t}: {v:.1f}" for t, v in zip(fit["starts"], fit["rotation_deg_by_start"])))
        if not np.isnan(lane.get("held_end_mm", {}).get("x", np.nan)):  # some failures still held the object
            lines.append(f"{method} {seed}, failures held to the end left the object (median, mm from the goal's "
                         "centre; up: above where it came to rest): "
                         + ", ".join(f"{axis} {value:+.1f}" for axis, value in lane["held_end_mm"].items()))
        if "carry_mm_per_chunk" in lane:
            lines.append(f"{method} {seed}, the carry (mm per chunk, median; its change chunk to chunk): " + "; ".join(
                f"{group} {sizes['speed']:.1f} ({sizes['change']:.1f})" for group, sizes in lane["carry_mm_per_chunk"].items()))
        if "grasp_offset" in lane:
            lines.append(f"{method} {seed}, median grasp offsets: " + "; ".join(
                f"{group} " + ", ".join(f"{name} {value:.1f}" for name, value in sizes.items())
                for group, sizes in lane["grasp_offset"].items()) + f"; never closed {lane['never_closed']:.2f}")
    for method in dict.fromkeys(m for m, _ in result["lanes"]):
        rates = [lane["success_rate"] for (m, _), lane in zip(result["lanes"], point["lanes"]) if m == method]
        mean, half = report.mean_ci(rates)
        lines.append(f"{method}: success {mean:.3f} ± {half:.3f} (95 % over {len(rates)} seeds)")
    return "\n".join(lines)


if __name__ == "__main__":
    import tyro

    try:
        main(tyro.cli(Args, description=__doc__.splitlines()[0]))
    except InputError as err:
        raise SystemExit(f"error: {err}") from None

"""From scratch, nothing imitated: Brax's PPO with a Gaussian MLP policy on a sajax task under its sparse reward,
the baseline that pre-training is measured against (on the maze it wins: docs/RESULTS.md).

    python experiments/brax_ppo.py --task maze --seeds 2 --num-timesteps 200000 --out runs/brax_maze
    python experiments/brax_ppo.py --task lift --seeds 4 --num-envs 2048 --num-timesteps 20000000   # GPU
    python experiments/brax_ppo.py --task lift --reward shaped ...   # dense reach / goal terms (envs/shaping.py)

The task's env goes through ``envs.brax_env.BraxEnv`` (actions in [-1, 1] mapped onto the range of the task's
demos, sajax's divergence guard) and Brax's own training wrappers (vmap, time limit, auto-reset). At each of
``--evals`` points the deterministic policy runs ``--eval-episodes`` episodes on the same initial states
(``brax_env.evaluate``): success rate and execution time (mean length of the successes), as the DPPO runs
report them. Outputs under --out: results.json (a curve per seed, rewritten after every point), curves.png,
and Brax's checkpoints per seed.
"""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Literal

import jax
import numpy as np

import sajax  # noqa: F401  (first: applies the CPU XLA fix before JAX starts)
from envs import brax_env, shaping
from sajax import experiment, platform, report
from sajax.errors import InputError
from sajax.io import write_json


@dataclasses.dataclass(frozen=True)
class Args:
    task: Literal["maze", "lift", "can", "square"] = "maze"
    """the experiment whose env (and demos, for the action range) is used"""
    seeds: int = 2
    """seeds, run one after another"""
    num_timesteps: int = 200_000
    """env steps of training per seed"""
    num_envs: int = 64
    """parallel envs"""
    evals: int = 5
    """evaluation points, the first before training"""
    eval_episodes: int = 400
    """episodes per evaluation point"""
    reward: Literal["sparse", "shaped"] = "sparse"
    """the task's sparse success, or (robot tasks) envs.shaping's dense reach / goal terms on top of it"""
    demos: int | None = None
    """demos to make where the task's demo file is missing (the experiment's if unset): only their action range is used"""
    unroll_length: int = 16
    batch_size: int = 64
    num_minibatches: int = 4
    num_updates_per_batch: int = 4
    learning_rate: float = 3e-4
    entropy_cost: float = 1e-3
    discounting: float = 0.99
    out: str = "runs/brax_ppo"
    """output directory"""


def run(args: Args) -> dict:
    platform.enable_compilation_cache()
    brax_env.restore_removed_jax_api()
    from brax.training.agents.ppo import train as ppo

    task = experiment.load(args.task)
    base = task.make_env()
    if args.reward == "shaped" and not experiment.has_robot(base):
        raise InputError(f"--reward shaped is for the robot tasks (lift, can, square), not {args.task}")
    reward_fn = shaping.shaped_reward(base) if args.reward == "shaped" else None
    env = brax_env.BraxEnv.from_demos(base, experiment.load_or_make_demos(task, base, num_demos=args.demos), reward_fn)
    os.makedirs(args.out, exist_ok=True)
    curves: list[list[dict]] = []
    results = {"task": args.task, "args": dataclasses.asdict(args), "device": str(jax.devices()[0]), "runs": {}}
    started = time.perf_counter()
    for seed in range(args.seeds):
        curve: list[dict] = []
        curves.append(curve)
        eval_key = jax.random.fold_in(jax.random.key(seed), 1000)  # the same initial states at every point

        def evaluate_point(step, make_policy, params, seed=seed, curve=curve, eval_key=eval_key):
            policy = make_policy(params, deterministic=True)
            point = brax_env.evaluate(env, lambda obs: policy(obs, jax.random.key(0))[0], eval_key, args.eval_episodes)
            curve.append({"env_steps": int(step), **{k: float(v) for k, v in point.items()},
                          "wall_s": time.perf_counter() - started})
            results["runs"]["ppo"] = [report.seed_record(s, c) for s, c in enumerate(curves) if c]
            write_json(os.path.join(args.out, "results.json"), results)
            print(f"seed {seed}  {step:>10,d} env steps  success {point['success_rate']:.2f}  "
                  f"time {point['execution_time']:.1f}", flush=True)

        ppo.train(environment=env, num_timesteps=args.num_timesteps, episode_length=env.episode_length,
                  num_envs=args.num_envs, batch_size=args.batch_size, num_minibatches=args.num_minibatches,
                  unroll_length=args.unroll_length, num_updates_per_batch=args.num_updates_per_batch,
                  learning_rate=args.learning_rate, entropy_cost=args.entropy_cost, discounting=args.discounting,
                  normalize_observations=True, num_evals=args.evals, num_eval_envs=16,
                  policy_params_fn=evaluate_point, seed=seed,
                  save_checkpoint_path=os.path.abspath(os.path.join(args.out, f"checkpoints_seed{seed}")))
    report.plot_curves(os.path.join(args.out, "curves.png"), {"ppo": curves}, f"{args.task}: Brax PPO from scratch")
    final = [c[-1]["success_rate"] for c in curves]
    print(f"final success {np.mean(final):.2f} over {args.seeds} seeds; outputs in {args.out}")
    return results


if __name__ == "__main__":
    import tyro

    try:
        run(tyro.cli(Args, description=__doc__.splitlines()[0]))
    except InputError as err:
        raise SystemExit(f"error: {err}") from None

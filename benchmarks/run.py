"""Throughput of every registered task: env control steps/s, the DPPO loop, pre-training; one JSON + a table.

    python benchmarks/run.py --out runs/bench.json                 # GPU: 1k / 4k / 16k envs
    python benchmarks/run.py --envs 64 --denoisers mlp --out runs/bench_cpu.json   # CPU-sized

Compile time is measured apart from run time (first call vs the warm calls). Tasks so far: the maze
(its "raw physics" is the env step itself: no simulator sits under it). Robot tasks join as they land.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp

import sajax  # noqa: F401  (first: the CPU XLA flag)
from envs import maze
from sajax import data, dppo, pretrain
from sajax.io import write_json
from sajax.policy import PolicySpec
from sajax.rollout import Normalisers


def timed(fn, *args, repeats: int):
    """(compile + first call seconds, mean warm seconds per call, last output)."""
    start = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(repeats):
        out = fn(*args) if not isinstance(out, tuple) else fn(out[0])
    jax.block_until_ready(out)
    return first, (time.perf_counter() - start) / repeats, out


def env_steps_per_second(env, num_envs: int, steps: int = 100, repeats: int = 3) -> dict:
    """Random absolute targets; ``steps`` env steps per jitted call (a lax.scan)."""
    state = jax.vmap(env.reset)(jax.random.split(jax.random.key(0), num_envs))

    @jax.jit
    def run(state):
        def one(state, key):
            action = jax.random.uniform(key, (num_envs, env.action_size), minval=0.0, maxval=3.0)
            return jax.vmap(env.step)(state, action), None

        state, _ = jax.lax.scan(one, state, jax.random.split(state.key[0], steps))
        return (state,)

    first, warm, _ = timed(run, state, repeats=repeats)
    return {"envs": num_envs, "compile_s": first - warm, "steps_per_s": num_envs * steps / warm}


def dppo_loop(spec: PolicySpec, env, norms, num_envs: int, repeats: int = 2) -> dict:
    # minibatch = a tenth of the iteration's (chunk, denoising step) pairs: 100 updates per iteration at any size
    cfg = dppo.DPPOConfig(num_envs=num_envs, steps_per_iter=9, minibatch_size=max(450, num_envs * 9))
    init, iterate = dppo.make_finetune(cfg, spec, env, norms)
    state = jax.jit(init)(jax.random.key(0), spec.init(jax.random.key(1)))
    first, warm, _ = timed(jax.jit(iterate), state, repeats=repeats)
    env_steps = num_envs * cfg.steps_per_iter * spec.exec_horizon
    return {"envs": num_envs, "compile_s": first - warm, "iteration_s": warm, "env_steps_per_s": env_steps / warm,
            "updates_per_iteration": cfg.epochs * cfg.minibatches(spec.finetuned_steps)}


def pretrain_rate(spec: PolicySpec, dataset, seeds: int, repeats: int = 2) -> dict:
    cfg = pretrain.PretrainConfig(steps=10_000, steps_per_call=100)
    init, run = pretrain.make_pretrain(cfg, spec, dataset, 3.0)
    keys = jax.random.split(jax.random.key(0), seeds)
    ones = jnp.ones(seeds)
    state = jax.jit(jax.vmap(init))(keys, ones, 3.0 * ones, jnp.ones((seeds, dataset.size)))
    first, warm, _ = timed(jax.jit(jax.vmap(run)), state, repeats=repeats)
    return {"seeds": seeds, "compile_s": first - warm, "grad_steps_per_s_per_seed": cfg.steps_per_call / warm}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[1024, 4096, 16384])
    parser.add_argument("--denoisers", nargs="+", default=["mlp", "unet"], choices=["mlp", "unet"])
    parser.add_argument("--out", default="runs/bench.json")
    args = parser.parse_args()
    device = jax.devices()[0]
    env = maze.Maze()
    dataset = data.ChunkDataset.from_demos(maze.make_demos(20, progress=False))
    norms = Normalisers(dataset.obs_norm, dataset.action_norm)
    results = {"device": getattr(device, "device_kind", str(device)), "platform": device.platform,
               "jax": jax.__version__, "tasks": {}}
    for denoiser in args.denoisers:
        spec = PolicySpec(obs_dim=2, action_dim=2, horizon=4, exec_horizon=2, denoiser=denoiser)
        row = results["tasks"].setdefault("maze", {"env": [env_steps_per_second(env, n) for n in args.envs]})
        row[f"dppo_{denoiser}"] = [dppo_loop(spec, env, norms, n) for n in args.envs]
        row[f"pretrain_{denoiser}"] = [pretrain_rate(spec, dataset, s) for s in (1, 4)]
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_json(args.out, results)
    print(f"device: {results['device']} ({results['platform']}), jax {results['jax']}")
    for task, row in results["tasks"].items():
        print(f"\n{task}: env steps/s (compile s)")
        for r in row["env"]:
            print(f"  {r['envs']:>6} envs  {r['steps_per_s']:>14,.0f}  ({r['compile_s']:.1f})")
        for denoiser in args.denoisers:
            print(f"  DPPO loop, {denoiser} denoiser: env steps/s (iteration s, compile s)")
            for r in row[f"dppo_{denoiser}"]:
                print(f"  {r['envs']:>6} envs  {r['env_steps_per_s']:>14,.0f}  ({r['iteration_s']:.3f}, {r['compile_s']:.1f})")
            for r in row[f"pretrain_{denoiser}"]:
                print(f"  pre-training x{r['seeds']} seeds: {r['grad_steps_per_s_per_seed']:,.0f} grad steps/s per seed"
                      f" (compile {r['compile_s']:.1f} s)")


if __name__ == "__main__":
    main()

"""When MuJoCo Warp's kernel modules come to exist and get built, for one task's raw physics step.

    python benchmarks/warp_modules.py                  # Square, 2 worlds, on whichever device JAX has
    python benchmarks/warp_modules.py --task can --timestep 0.005

Prints how many Warp modules exist and how many are loaded (built, or read from Warp's kernel cache) once the
env is built, once the jitted step has compiled, and after its first call. Modules that only the first call
creates (kernels specialised on the model) cannot be built ahead with ``warp.force_load``
(docs/PERFORMANCE.md).
"""

from __future__ import annotations

import argparse
import os

import jax

from sajax import pipeline  # first: the CPU's XLA flag, before JAX starts

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=["lift", "can", "square"], default="square")
    parser.add_argument("--worlds", type=int, default=2)
    parser.add_argument("--timestep", type=float, default=None, help="the physics timestep (default: robosuite's)")
    args = parser.parse_args()
    task = pipeline.load_task(os.path.join(ROOT, "experiments", f"{args.task}_dppo.py"))
    env = pipeline.with_physics(task, args.timestep, impl="warp", worlds=args.worlds).make_env()

    from warp._src import context  # Warp's registry of modules: no public view of it

    def census(stage: str, before: set[str]) -> set[str]:
        modules = context.user_modules
        loaded = {name for name, module in modules.items() if module.execs}
        print(f"{stage:>22}: {len(modules):3d} modules, {len(loaded):3d} loaded, "
              f"{len(set(modules) - before):3d} new, {len(loaded - before):3d} of them loaded")
        return set(modules)

    seen = census("env built", set())
    start = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), args.worlds)).physics
    step = jax.jit(jax.vmap(env.robot.raw_physics_step))
    step.lower(start).compile()
    seen = census("step compiled", seen)
    jax.block_until_ready(step(start))
    census("after the first call", seen)


if __name__ == "__main__":
    main()

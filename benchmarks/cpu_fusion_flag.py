"""Times a jitted ``mjx.step`` of a 9-body hinge chain on CPU with and without the XLA fix.

    python benchmarks/cpu_fusion_flag.py [--steps 20] [--batch 1]

Each setting runs in a fresh process, since XLA reads XLA_FLAGS only when its backend starts.
Expect milliseconds per step with the fix and up to seconds without it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from typing import Literal

import tyro

from sajax.platform import CPU_FUSION_FLAG, OPT_OUT_VARIABLE


def chain_xml(num_bodies: int = 9) -> str:
    body = ""
    for i in reversed(range(num_bodies)):
        body = (
            f'<body name="link{i}" pos="0 0 -0.1"><joint type="hinge" axis="0 1 0" damping="0.1"/>'
            f'<geom type="capsule" fromto="0 0 0 0 0 -0.1" size="0.02" mass="0.1"/>{body}</body>'
        )
    return f'<mujoco><option timestep="0.002"/><worldbody><body pos="0 0 2">{body}</body></worldbody></mujoco>'


def time_step(steps: int, batch: int) -> dict:
    import time

    import jax
    import mujoco
    from mujoco import mjx

    model = mjx.put_model(mujoco.MjModel.from_xml_string(chain_xml()))
    data = jax.vmap(lambda q: mjx.make_data(model).replace(qpos=q))(
        jax.numpy.linspace(0.0, 0.5, batch)[:, None] * jax.numpy.ones((batch, model.nq))
    )
    step = jax.jit(jax.vmap(lambda d: mjx.step(model, d)))  # the model is closed over: a constant, not traced per call
    start = time.perf_counter()
    # Twice: make_data's weak-typed leaves come back strongly typed, and that second signature compiles too.
    data = jax.block_until_ready(step(step(data)))
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(steps):
        data = step(data)
    jax.block_until_ready(data)
    return {"compile_s": compile_s, "ms_per_step": 1e3 * (time.perf_counter() - start) / steps}


@dataclasses.dataclass(frozen=True)
class Args:
    steps: int = 20
    """timed steps after compiling"""
    batch: int = 1
    """chains stepped together (vmapped)"""
    child: Literal["on", "off"] | None = None
    """internal: time one setting in this process (the run starts one process per setting)"""


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])
    if args.child:
        print(json.dumps(time_step(args.steps, args.batch)))
        return
    rows = {}
    for setting in ("on", "off"):
        env = dict(os.environ, JAX_PLATFORMS="cpu", SAJAX_NO_COMPILE_CACHE="1", **{OPT_OUT_VARIABLE: "1"})
        env["XLA_FLAGS"] = CPU_FUSION_FLAG if setting == "on" else ""
        out = subprocess.run(
            [sys.executable, __file__, "--child", setting, "--steps", str(args.steps), "--batch", str(args.batch)],
            env=env, check=True, capture_output=True, text=True,
        ).stdout
        rows[setting] = json.loads(out.strip().splitlines()[-1])
    print(f"9-body hinge chain, jitted mjx.step, batch {args.batch}, {args.steps} warm steps")
    print(f"{'fusion fix':<12}{'ms/step':>12}{'compile s':>12}")
    for setting, label in (("on", "with"), ("off", "without")):
        print(f"{label:<12}{rows[setting]['ms_per_step']:>12.2f}{rows[setting]['compile_s']:>12.1f}")
    print(f"speed-up: {rows['off']['ms_per_step'] / rows['on']['ms_per_step']:.0f}x")


if __name__ == "__main__":
    main()

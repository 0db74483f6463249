"""How much the maze's corners punish speed: pre-trained success and time per method, by demo wall clearance.

    python experiments/maze_clearance.py --clearance 0.25 0.15 0.08

For each clearance: RRT* demos that keep that distance from the walls, then No-Accel, Accel(3), SpeedAug(3)
and Accel(4) pre-trained side by side (vmapped) and evaluated. Where Accel(3) fails at the corners while
No-Accel succeeds, tempo selection matters, which is the regime of the paper's maze.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import tyro

import sajax  # noqa: F401  (first: the CPU XLA flag)
from envs import maze
from sajax import data, evaluate, platform, pretrain
from sajax.policy import PolicySpec

LANES = (("noaccel", 1.0, 1.0), ("accel 3", 3.0, 3.0), ("speedaug 3", 1.0, 3.0), ("accel 4", 4.0, 4.0))


@dataclasses.dataclass(frozen=True)
class Args:
    clearance: tuple[float, ...] = (0.25, 0.15, 0.08)
    """the demos' distances from every wall"""
    demos: int = 60
    """RRT* demos per clearance"""
    steps: int = 3000
    """pre-training steps"""
    episodes: int = 200
    """evaluation rollouts per lane"""


def main(argv: list[str] | None = None) -> None:
    platform.enable_compilation_cache()
    args = tyro.cli(Args, args=argv, description=__doc__.splitlines()[0])
    spec = PolicySpec(obs_dim=2, action_dim=2, horizon=4, exec_horizon=2, denoiser="mlp")
    cfg = pretrain.PretrainConfig(steps=args.steps, lr=1e-3, lr_final=1e-4)
    lo, hi = (jnp.asarray([lane[i] for lane in LANES]) for i in (1, 2))
    print("| clearance | demo length | " + " | ".join(f"{name} success / time" for name, _, _ in LANES) + " |")
    print("|---|---|" + "---|" * len(LANES))
    for clearance in args.clearance:
        env_cfg = dataclasses.replace(maze.default_config(), demo_clearance=clearance)
        demos = maze.make_demos(args.demos, 0, env_cfg, progress=False)
        dataset = data.ChunkDataset.from_demos(demos)
        norms = dataset.normalisers
        state, _ = pretrain.pretrain(cfg, spec, dataset, jax.random.split(jax.random.key(0), len(LANES)), lo, hi,
                                     progress=False)
        env = maze.Maze(env_cfg)
        evaluate_lanes = jax.vmap(lambda p, k, env=env, norms=norms: evaluate.evaluate(spec, env, norms, p, p, k, args.episodes))
        result = jax.jit(evaluate_lanes)(
            state.ema_params, jax.random.split(jax.random.key(1), len(LANES)))
        cells = [f"{float(s):.3f} / {float(t):.1f}" for s, t in zip(result["success_rate"], result["execution_time"])]
        length = sum(len(d["actions"]) for d in demos) / len(demos)
        print(f"| {clearance} | {length:.1f} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()

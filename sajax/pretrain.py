"""Tempo-enriched behaviour cloning: a DDPM or flow policy on accel(chunk, v), v ~ U(v_lo, v_hi) per sample.

Shapes:
    B   batch (256);  H horizon;  A action dim;  Do obs dim;  S seeds (a vmapped axis)

No-Accel is v_lo = v_hi = 1, Accel(v) is v_lo = v_hi = v, SpeedAug is (1, v_max); DemoSpeedup keeps
v_lo = v_hi = 1 and sets a per-frame tempo ``row_tempo`` (N,). The tempos are pytree leaves of the state,
so methods and seeds share one compiled program under ``jax.vmap``.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.sharding import Mesh

from sajax import sharding, tempo
from sajax.checkpoint import Checkpointer
from sajax.data import ChunkDataset
from sajax.errors import InputError
from sajax.policy import PolicySpec


@dataclasses.dataclass(frozen=True)
class PretrainConfig:
    steps: int = 20_000  # gradient steps
    batch_size: int = 256
    lr: float = 1e-4
    lr_final: float = 1e-5  # cosine decay from lr to lr_final
    weight_decay: float = 1e-6
    ema_decay: float = 0.995
    steps_per_call: int = 500  # gradient steps per jitted call (the host logs between calls)

    def __post_init__(self):
        if self.steps < 1 or self.batch_size < 1 or self.steps_per_call < 1:
            raise InputError("steps, batch_size and steps_per_call must be positive")


@struct.dataclass
class PretrainState:
    params: Any
    ema_params: Any  # used for evaluation and as the DPPO initialisation
    opt_state: Any
    step: jax.Array
    key: jax.Array
    v_lo: jax.Array  # tempo range of this lane
    v_hi: jax.Array
    row_tempo: jax.Array  # (N,) per-frame tempo factor (ones except for DemoSpeedup)


def tempo_range(method: str, v_max: float = 3.0, v: float = 3.0) -> tuple[float, float]:
    """The (v_lo, v_hi) of a pre-training method."""
    if method == "noaccel":
        return 1.0, 1.0
    if method == "accel":
        if v < 1.0:
            raise InputError(f"accel needs v >= 1, got {v}")
        return v, v
    if method == "demospeedup":  # its tempos are per frame (baselines/demospeedup.py)
        return 1.0, 1.0
    if method == "speedaug":
        if v_max < 1.0:
            raise InputError(f"speedaug needs v_max >= 1 (1 = no acceleration), got {v_max}")
        return 1.0, v_max
    raise InputError(f"unknown method {method!r}: choose speedaug, noaccel, accel or demospeedup")


def make_pretrain(cfg: PretrainConfig, policy: PolicySpec, dataset: ChunkDataset, max_tempo: float
                  ) -> tuple[Callable, Callable]:
    """Returns pure ``init(key, v_lo, v_hi, row_tempo) -> PretrainState`` and ``run(state) -> (state, metrics)``.

    ``run`` does ``cfg.steps_per_call`` gradient steps; ``max_tempo`` bounds every tempo a lane can draw
    (v_hi times its largest row tempo): it fixes how many demo actions a chunk reads, a static shape.
    """
    source_length = tempo.source_length(policy.horizon, max_tempo)
    optimiser = optax.adamw(optax.cosine_decay_schedule(cfg.lr, cfg.steps, alpha=cfg.lr_final / cfg.lr),
                            weight_decay=cfg.weight_decay)

    def init(key: jax.Array, v_lo: jax.Array, v_hi: jax.Array, row_tempo: jax.Array) -> PretrainState:
        key_init, key = jax.random.split(key)
        params = policy.init(key_init)
        return PretrainState(params=params, ema_params=params, opt_state=optimiser.init(params),
                             step=jnp.int32(0), key=key, v_lo=jnp.float32(v_lo), v_hi=jnp.float32(v_hi),
                             row_tempo=jnp.asarray(row_tempo, jnp.float32))

    def update(state: PretrainState, _) -> tuple[PretrainState, dict[str, jax.Array]]:
        key, key_batch, key_loss = jax.random.split(state.key, 3)
        obs, chunks = dataset.sample(key_batch, cfg.batch_size, policy.horizon, source_length, state.v_lo, state.v_hi,
                                     state.row_tempo)
        loss, grads = jax.value_and_grad(policy.bc_loss)(state.params, chunks, obs, key_loss)
        updates, opt_state = optimiser.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        decay = jnp.minimum(cfg.ema_decay, (1.0 + state.step) / (10.0 + state.step))  # short warm-up
        ema = jax.tree.map(lambda e, p: decay * e + (1.0 - decay) * p, state.ema_params, params)
        state = state.replace(params=params, ema_params=ema, opt_state=opt_state, step=state.step + 1, key=key)
        return state, {"losses/bc": loss}

    def run(state: PretrainState) -> tuple[PretrainState, dict[str, jax.Array]]:
        state, metrics = jax.lax.scan(update, state, length=cfg.steps_per_call)
        return state, jax.tree.map(jnp.mean, metrics)

    return init, run


def pretrain(cfg: PretrainConfig, policy: PolicySpec, dataset: ChunkDataset, keys: jax.Array, v_lo: jax.Array,
             v_hi: jax.Array, *, row_tempo: jax.Array | None = None, progress: bool = True,
             checkpointer: Checkpointer | None = None, checkpoint_every_s: float = 30.0,
             mesh: Mesh | None = None) -> tuple[PretrainState, list[dict]]:
    """Pre-trains one lane per key (S,) with its tempo range (S,), vmapped; returns the stacked states and a log.

    ``row_tempo`` (S, N): per-frame tempo factors of each lane (ones when omitted).
    With a ``checkpointer`` the state is saved after the first jitted call that ends ``checkpoint_every_s``
    seconds or more after the last save (0: after every call), and after the last call; a run resumes from
    the latest one. A crash loses at most that much pre-training; saving after every call costs more than it
    keeps: one save of Square's 4 seeds (42 MB) takes about 0.5 s on a 2-core CPU, 200 saves per 100K steps.
    With a ``mesh`` the lanes are split over its "seed" axis (the dataset is replicated); one device by default.
    """
    from tqdm.auto import tqdm

    if row_tempo is None:
        row_tempo = jnp.ones((keys.shape[0], dataset.size), jnp.float32)
    init, run = make_pretrain(cfg, policy, dataset, float(jnp.max(v_hi[:, None] * row_tempo)))
    state = jax.jit(jax.vmap(init))(keys, v_lo, v_hi, row_tempo)
    done, log = 0, []
    if checkpointer is not None and checkpointer.latest_step() is not None:
        done, state, meta = checkpointer.restore(state)
        log = meta["log"]
    mesh = mesh or sharding.make_mesh(1)
    shardings = sharding.lane_shardings(state, mesh)
    state = jax.device_put(state, shardings)
    run = sharding.lane_program(run, shardings, mesh)
    calls = -(-cfg.steps // cfg.steps_per_call)
    bar = tqdm(range(done, calls), desc=f"pre-train x{keys.shape[0]}", disable=not progress, initial=done, total=calls)
    last_save = time.perf_counter()
    for call in bar:
        start = time.perf_counter()
        state, metrics = run(state)
        loss = jax.device_get(metrics["losses/bc"])
        bar.set_postfix(loss=f"{loss.mean():.4f}")
        log.append({"step": (call + 1) * cfg.steps_per_call, "losses/bc": loss.tolist(),
                    "time_s": time.perf_counter() - start})
        if checkpointer is not None and (call + 1 == calls or time.perf_counter() - last_save >= checkpoint_every_s):
            checkpointer.save(call + 1, state, {"log": log})
            last_save = time.perf_counter()
    return state, log

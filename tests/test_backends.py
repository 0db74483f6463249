"""MuJoCo Warp (impl="warp", here on Warp's CPU device) steps the Panda scenes as MJX-JAX does."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import backends, lift, panda, rotations, square

NUM_ENVS, STEPS = 2, 3


def run_both(base, step_fn, start, *args):
    """``step_fn(env)`` (a per-env function) run STEPS times, vmapped, from ``start`` on MJX-JAX and on Warp."""
    out = {}
    for env in (base, base.with_physics(impl="warp", worlds=NUM_ENVS)):
        step, state = jax.jit(jax.vmap(step_fn(env))), start
        for _ in range(STEPS):
            state = step(state, *args)
        out[env.robot.backend.impl] = state
    return out["jax"], out["warp"]


def resets(env):
    return jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), NUM_ENVS))


def test_warp_env_step_matches_mjx_jax():
    """From the same resets the env step (OSC in every substep, the gripper, observation, success) reaches the
    same states through either implementation (on Warp the controller reads MJX-JAX's smooth stages of each
    substep's state and Warp steps: a wrong copy of the state would put it off by far more than 1e-5); Lift's
    randomised cube size (a per-env model field) goes through Warp too, and the state keeps MJX-JAX's data, so
    vmapped calls pass it around either way.
    (Square's scene goes through Warp in the raw-physics test below: one compile of each is enough for CI.)"""
    base = lift.Lift()
    start = resets(base)
    down = rotations.quat_to_axis_angle(jnp.asarray(base.robot.home_quat))
    # a reach 5 cm forward and down with the gripper closing: the arm moves and the fingers close
    actions = jax.vmap(lambda s: jnp.concatenate([base.robot.eef_pos(s.physics) + jnp.array([0.05, 0.0, -0.05]), down,
                                                  jnp.ones(1)]))(start)
    jax_state, warp_state = run_both(base, lambda env: env.step, start, actions)
    assert np.abs(np.asarray(jax_state.physics.data.qpos - start.physics.data.qpos)).max() > 0.01  # it moved
    np.testing.assert_allclose(warp_state.physics.data.qpos, jax_state.physics.data.qpos, atol=1e-5)
    np.testing.assert_allclose(warp_state.obs, jax_state.obs, atol=1e-5)
    np.testing.assert_allclose(warp_state.physics.grip, jax_state.physics.grip)
    assert jax.tree.structure(warp_state) == jax.tree.structure(jax_state)


def test_warp_raw_physics_matches_mjx_jax():
    """The benchmark's raw physics (mjx.step x substeps, the arm at its bias forces) on Square, whose rates
    docs/PERFORMANCE.md compares: the same states through either implementation."""
    base = square.Square()
    start = resets(base).physics
    jax_physics, warp_physics = run_both(base, lambda env: env.robot.raw_physics_step, start)
    assert np.abs(np.asarray(jax_physics.data.qpos - start.data.qpos)).max() > 0.01  # the arm sags, the nut lands
    np.testing.assert_allclose(warp_physics.data.qpos, jax_physics.data.qpos, atol=1e-4)


def test_backend_errors(monkeypatch):
    from mujoco.mjx import warp as mjx_warp

    model = lift.Lift().robot.mj_model
    with pytest.raises(ValueError, match="worlds >= 1"):
        backends.make_backend(model, None, "warp")
    with pytest.raises(ValueError, match='"jax" or "warp"'):
        backends.make_backend(model, None, "cuda")
    with pytest.raises(ValueError, match="MuJoCo Warp keeps every contact"):
        panda.PandaConfig(impl="warp", worlds=2, max_contact_points=32)
    with pytest.raises(ValueError, match="warp_graph_mode 'WARP' is for impl='warp'"):
        panda.PandaConfig(warp_graph_mode="WARP")
    with pytest.raises(ValueError, match="unknown Warp graph mode 'STAGED': one of NONE, JAX, WARP, WARP_STAGED"):
        backends.make_backend(model, None, "warp", worlds=2, warp_graph_mode="STAGED")
    monkeypatch.setattr(mjx_warp, "WARP_INSTALLED", False)
    with pytest.raises(ImportError, match=r"pip install -e \"\.\[warp\]\""):
        backends.make_backend(model, None, "warp", worlds=2)


def test_warp_reports_dropped_contacts_but_not_the_solver_limits():
    """MJX-JAX stops its solver and line search at their iteration limits silently; Warp stays as quiet about
    them (a short GPU Square run printed 117K such lines) but still reports overflows that drop contacts."""
    from mujoco.mjx.third_party.mujoco_warp import OverflowType

    robot = lift.Lift().robot
    warn = OverflowType(int(backends.make_backend(robot.mj_model, robot.model, "warp", worlds=2)
                            .model.opt._impl.warn_overflow))
    assert not warn & (OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS)
    assert warn & OverflowType.NARROWPHASE and warn & OverflowType.NEFC


def test_warp_graph_mode_reaches_mjx():
    """PandaConfig.warp_graph_mode (benchmarks/run.py --warp-graph-mode) is the mode MJX's Warp calls run in;
    unset, MJX's default for the device (JAX on Warp's CPU device)."""
    from warp import JaxCallableGraphMode

    robot = lift.Lift().robot
    modes = {mode: backends.make_backend(robot.mj_model, robot.model, "warp", worlds=2, warp_graph_mode=mode)
             .model.opt._impl.graph_mode for mode in (None, "WARP_STAGED")}
    assert modes == {None: JaxCallableGraphMode.JAX, "WARP_STAGED": JaxCallableGraphMode.WARP_STAGED}

"""MuJoCo Warp (impl="warp", here on Warp's CPU device) steps the Panda scenes as MJX-JAX does."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import backends, lift, rotations, square


@pytest.mark.parametrize("make_task", [lift.Lift, square.Square], ids=["lift", "square"])
def test_warp_steps_the_scene_as_mjx_jax_does(make_task):
    """From the same resets, the env step (OSC in every substep, the gripper, observation, success) and the raw
    physics reach the same states through either implementation; Lift's randomised cube size (a per-env
    model field) goes through Warp too."""
    base, num_envs, steps = make_task(), 2, 3
    warp = base.with_impl("warp", worlds=num_envs)
    assert warp.robot.backend.impl == "warp" and base.robot.backend.impl == "jax"
    start = jax.jit(jax.vmap(base.reset))(jax.random.split(jax.random.key(0), num_envs))
    down = rotations.quat_to_axis_angle(jnp.asarray(base.robot.home_quat))
    # a reach 5 cm forward and down with the gripper closing: the arm moves and the fingers close
    actions = jax.vmap(lambda s: jnp.concatenate([base.robot.eef_pos(s.physics) + jnp.array([0.05, 0.0, -0.05]), down,
                                                  jnp.ones(1)]))(start)
    states = {}
    for name, env in (("jax", base), ("warp", warp)):
        step, raw = jax.jit(jax.vmap(env.step)), jax.jit(jax.vmap(env.robot.raw_physics_step))
        state, physics = start, start.physics
        for _ in range(steps):
            state, physics = step(state, actions), raw(physics)
        states[name] = (state, physics)
    (jax_state, jax_raw), (warp_state, warp_raw) = states["jax"], states["warp"]
    assert np.abs(np.asarray(jax_state.physics.data.qpos - start.physics.data.qpos)).max() > 0.01  # it moved
    np.testing.assert_allclose(warp_state.physics.data.qpos, jax_state.physics.data.qpos, atol=1e-5)
    np.testing.assert_allclose(warp_state.obs, jax_state.obs, atol=1e-5)
    np.testing.assert_allclose(warp_state.physics.grip, jax_state.physics.grip)
    np.testing.assert_allclose(warp_raw.data.qpos, jax_raw.data.qpos, atol=1e-4)
    # the state keeps MJX-JAX's data, so vmapped calls can pass it around whichever impl steps it
    assert jax.tree.structure(warp_state) == jax.tree.structure(jax_state)


def test_backend_errors(monkeypatch):
    from mujoco.mjx import warp as mjx_warp

    model = lift.Lift().robot.mj_model
    with pytest.raises(ValueError, match="worlds >= 1"):
        backends.make_backend(model, None, "warp")
    with pytest.raises(ValueError, match='"jax" or "warp"'):
        backends.make_backend(model, None, "cuda")
    monkeypatch.setattr(mjx_warp, "WARP_INSTALLED", False)
    with pytest.raises(ImportError, match=r"pip install -e \"\.\[warp\]\""):
        backends.make_backend(model, None, "warp", worlds=2)

"""The two MJX implementations a Panda scene can be stepped with, behind one small interface.

``"jax"`` (MJX-JAX, the default) runs the forward pass in stages, so the controller reads the position and
velocity stages of a substep and the rest of the step goes on from there: the torques cost no extra pass.
``"warp"`` (MuJoCo Warp through MJX's ``impl='warp'``; NVIDIA GPUs, or Warp's slow CPU device; needs
warp-lang) exposes only whole passes. Its ``forward`` would give the controller its inputs but also find and
solve every contact, work that ``step`` then repeats; so the controller reads MJX-JAX's smooth stages
(kinematics, inertia, bias forces: no collision, no constraints) of the substep's state instead, and Warp
runs one ``step`` per substep. On an H100 or H200 Square's env step at 8192 envs was 4.1-4.3x faster on
Warp than on MJX-JAX with ``forward`` for the controller (docs/PERFORMANCE.md).

Env state always holds an MJX-JAX ``mjx.Data``: Warp's data also holds index arrays that must stay
unbatched, and contact slots shared by every world of a call, so it cannot be the state that vmapped
``reset`` / ``step`` pass around. A Warp control step copies the state into one Warp data allocated for
``worlds`` envs (``enter``), steps it, and copies every public field back (``leave``).
"""

from __future__ import annotations

from typing import Literal

import mujoco
from mujoco import mjx

Impl = Literal["jax", "warp"]
# mjData's state in MuJoCo's sense (mjSTATE_INTEGRATION): what a step starts from
STATE_FIELDS = ("time", "qpos", "qvel", "act", "history", "qacc_warmstart", "plugin_state", "ctrl", "qfrc_applied",
                "xfrc_applied", "eq_active", "mocap_pos", "mocap_quat", "userdata")
# every field both implementations' data share: what a Warp step hands back to the env state
PUBLIC_FIELDS = tuple(name for name in mjx.Data.__dataclass_fields__ if not name.startswith("_"))


def integrate(model: mjx.Model, data: mjx.Data) -> mjx.Data:
    """The integrator that ``mjx.step`` would pick for this model."""
    if model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
        return mjx.implicit(model, data)
    if model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER:
        return mjx.euler(model, data)
    raise ValueError(f"unsupported integrator {model.opt.integrator}")


class JaxBackend:
    """MJX-JAX: the env state's data is what gets stepped."""

    impl = "jax"

    def __init__(self, model: mjx.Model):
        self.model = model

    def enter(self, data: mjx.Data) -> mjx.Data:
        return data

    def leave(self, state: mjx.Data, data: mjx.Data) -> mjx.Data:
        return data

    @staticmethod
    def controllable(model: mjx.Model, data: mjx.Data) -> tuple[mjx.Data, mjx.Data]:
        """(what the controller reads, what ``advance`` goes on from): here one ``data`` with this state's position
        and velocity stages (kinematics, Jacobians, inertia, bias forces), which the rest of the step reuses."""
        data = mjx.fwd_velocity(model, mjx.fwd_position(model, data))
        return data, data

    @staticmethod
    def advance(model: mjx.Model, data: mjx.Data) -> mjx.Data:
        """The rest of the step from ``controllable``'s output with the controls set."""
        return integrate(model, mjx.solve(model, mjx.fwd_acceleration(model, mjx.fwd_actuation(model, data))))


class WarpBackend:
    """MuJoCo Warp for up to ``worlds`` envs per vmapped call (contact slots are allocated for all of them at
    once; a call of more envs would run out of them, which Warp's overflow warnings, left on, report)."""

    impl = "warp"

    def __init__(self, mj_model: mujoco.MjModel, jax_model: mjx.Model, worlds: int, graph_mode: str | None = None):
        if worlds < 1:
            raise ValueError(f"MuJoCo Warp needs the most envs stepped in one call (worlds >= 1), got {worlds}")
        from mujoco.mjx import warp as mjx_warp

        if not mjx_warp.WARP_INSTALLED:
            raise ImportError('impl="warp" needs warp-lang: pip install -e ".[warp]"')
        from mujoco.mjx.third_party.mujoco_warp import OverflowType
        from warp import JaxCallableGraphMode

        if graph_mode is not None and graph_mode not in JaxCallableGraphMode.__members__:
            raise ValueError(f"unknown Warp graph mode {graph_mode!r}: one of {', '.join(JaxCallableGraphMode.__members__)}")
        # MJX's default (WARP on a GPU) replays a graph only for the buffer addresses it captured it with; the
        # staged modes copy through fixed buffers instead (NVIDIA/warp issue 1039): a choice to benchmark
        model = mjx.put_model(mj_model, impl="warp",
                              graph_mode=None if graph_mode is None else JaxCallableGraphMode[graph_mode])
        # MJX-JAX stops its solver at iterations and its line search at ls_iterations without a word; Warp
        # would print both every substep (117K lines in a short Square run); overflows that drop contacts stay on
        silent = OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS
        opt = model.opt._impl.replace(warn_overflow=int(model.opt._impl.warn_overflow & ~silent))
        self.model = model.replace(opt=model.opt.replace(_impl=opt))
        # as many contact and constraint slots per env as MJX-JAX's fixed-size data: Warp drops none it keeps
        jax_data = mjx.make_data(mj_model)
        self.worlds = worlds
        self.blank = mjx.make_data(mj_model, impl="warp", naconmax=worlds * max(jax_data._impl.ncon, 1),
                                   njmax=max(jax_data._impl.efc_J.shape[0], 1))
        self.jax_model, self.jax_blank = jax_model, jax_data

    def enter(self, data: mjx.Data) -> mjx.Data:
        return self.blank.replace(**{name: getattr(data, name) for name in STATE_FIELDS})

    def leave(self, state: mjx.Data, data: mjx.Data) -> mjx.Data:
        return state.replace(**{name: getattr(data, name) for name in PUBLIC_FIELDS})

    def controllable(self, model: mjx.Model, data: mjx.Data) -> tuple[mjx.Data, mjx.Data]:
        """The controller's inputs at ``data``'s state from MJX-JAX's smooth stages, and ``data`` itself."""
        m = self.jax_model
        view = self.jax_blank.replace(qpos=data.qpos, qvel=data.qvel, mocap_pos=data.mocap_pos,
                                      mocap_quat=data.mocap_quat)
        view = mjx.crb(m, mjx.com_pos(m, mjx.kinematics(m, view)))
        return mjx.rne(m, mjx.com_vel(m, view)), data

    @staticmethod
    def advance(model: mjx.Model, data: mjx.Data) -> mjx.Data:
        return mjx.step(model, data)


def make_backend(mj_model: mujoco.MjModel, jax_model: mjx.Model, impl: Impl = "jax", worlds: int | None = None,
                 warp_graph_mode: str | None = None) -> JaxBackend | WarpBackend:
    """The backend ``impl`` for a scene (``jax_model``: its MJX-JAX model, already on the device; the last two
    arguments: WarpBackend's)."""
    if impl == "jax":
        return JaxBackend(jax_model)
    if impl == "warp":
        return WarpBackend(mj_model, jax_model, worlds or 0, warp_graph_mode)
    raise ValueError(f'impl must be "jax" or "warp", got {impl!r}')

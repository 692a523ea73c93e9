"""The actuation part: τ → thruster forces and joint torques (weighted pseudo-inverse, saturation), then an
optional first-order lag of each actuator: the generalized force B(q)u that reaches the plant.

:func:`actuation_stage` writes the period's command ``u`` (after the lag), the generalized force the plant gets
(``applied``), the one allocated before the lag (``allocated``: what the controller knows it asked for, its
observer's τ) and whether any actuator saturated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvms.actuators import FirstOrderLag, ThrusterAllocator
from uvms.actuators.allocation import allocate_kernel, lag_step
from uvms.actuators.thrusters import actuator_matrix_kernel
from uvms.linalg import matvec
from uvms.records import copy_vector, record
from uvms.sim import channels as ch
from uvms.spatial import inlined, jit

ActuationParams = record("ActuationParams", "thruster_body thruster_wrench w_inv bounds scale lag_alpha", """The
allocation's constants: each thruster's body and unit wrench (body frame), the weights W⁻¹ and the bounds of
every actuator per direction (2, n): −bounds[1] ≤ u ≤ bounds[0] (thrusters [N], then joint servos [N m]), whether
saturation scales the whole command (else it clips each actuator), and the lag's exact ZOH weights
1 − exp(−h/T_k) (empty: no lag; one kernel for both).""")

ActuationState = record("ActuationState", "lagged", """The actuators' outputs through the lag (n_actuators,
zeros at the start; unused without a lag).""")


@inlined
def actuation_stage(act, state, model, q, io):
    """The controller's τ allocated to the actuators at q: ``io.u``, ``io.applied``, ``io.allocated``,
    ``io.saturated``."""
    B = actuator_matrix_kernel(model.body, model.ints, q, act.thruster_body, act.thruster_wrench)
    _, u, applied, saturated, _ = allocate_kernel(B, io.decision.tau, act.w_inv, act.bounds, act.scale)
    _allocated_into(applied, saturated, io.allocated, io.saturated)
    _lag(act.lag_alpha, state, B, u, applied, io.u, io.applied)


@jit
def _allocated_into(applied, saturated, allocated, any_saturated):
    """The allocated force and whether any actuator saturated (the stage inlines calls only: a branch or a
    loop there would count the references of the period's ``io``, docs/engine.md, "What a period costs")."""
    copy_vector(allocated, applied)
    flag = False
    for j in range(saturated.shape[0]):
        flag = flag or saturated[j]
    any_saturated[0] = 1.0 if flag else 0.0


@jit
def _lag(alpha, state, B, u, applied, u_out, applied_out):
    """The command through the lag (none: as allocated) into ``u_out`` and the force B(q)u it gives into
    ``applied_out``."""
    if alpha.shape[0] == 0:
        copy_vector(u_out, u)
        copy_vector(applied_out, applied)
        return
    copy_vector(u_out, state.lagged)
    lag_step(u_out, u, alpha)
    applied_out[:] = matvec(B, u_out)


@inlined
def actuation_commit(act, state, io):
    """Keep the period's command through the lag (none: nothing to keep)."""
    _keep_lagged(act.lag_alpha, state.lagged, io.u)


@jit
def _keep_lagged(alpha, lagged, u):
    if alpha.shape[0] > 0:
        copy_vector(lagged, u)


@inlined
def actuation_log(io, row, o):
    """The command of every actuator (after the lag), then the saturation flag."""
    o = ch.copy_into(row, o, io.u)
    row[o] = io.saturated[0]
    return o + 1


@dataclass(eq=False)
class Actuation:
    """Allocation with saturation (:class:`~uvms.actuators.ThrusterAllocator`) and an optional lag
    (:class:`~uvms.actuators.FirstOrderLag`) at the control period ``period_s``."""

    allocator: ThrusterAllocator
    lag: FirstOrderLag | None = None
    period_s: float = 0.01
    name: str = "actuators"

    def __post_init__(self):
        m = self.allocator.model
        self.n_actuators = m.n_thrusters + m.n_joints
        self.columns = tuple(ch.actuator_columns(m.n_thrusters, m.n_joints))

    def params(self) -> ActuationParams:
        bodies, wrenches, w_inv, bounds, scale = self.allocator.kernel_parameters
        alpha = np.zeros(0) if self.lag is None else \
            np.ascontiguousarray(self.lag.alpha(self.period_s), dtype=float)
        return ActuationParams(bodies, wrenches, w_inv, bounds, bool(scale), alpha)

    def new_state(self) -> ActuationState:
        return ActuationState(np.zeros(self.n_actuators))

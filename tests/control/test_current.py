"""The torque law on a controller model with a current (issue 14, fixes found in review; docs/controller.md §3).

The model's dynamics hold in the fluid-relative velocity: M ζ̇_r + (C + D)ζ_r + g = τ with ζ_r = ζ − [R_bᵀv_c; 0]
and ζ̇_r = ζ̇ + b, b = [ω × R_bᵀv_c; 0]. The tasks see the absolute ζ. The relative-velocity law puts
(C + D)ζ_r + M b where the law without current has (C + D)ζ; with it, every level's closed loop is the designed
one. Before, τ used (C + D)ζ with C and D evaluated at ζ_r and no M b: at rest in a 0.3 m/s current τ was g and
the camera accelerated.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_close, random_state
from test_hierarchy import assert_closed_loop, closed_loop_levels, make_case
from uvms import dynamics as dyn
from uvms import load_vehicle
from uvms.control import CameraTask, HierarchicalComplianceController, JointTask, Level, TaskReference

CURRENT = (0.3, -0.1, 0.05)  # [m/s], inertial


@pytest.fixture(scope="module")
def drifting():
    return load_vehicle("aiauv", current_m_s=CURRENT)


@pytest.fixture(scope="module")
def cases(drifting):
    rng = np.random.default_rng(77)
    out = []
    for _ in range(4):
        q, zeta = random_state(drifting, rng)
        zeta *= 0.3
        for three in (False, True):
            out.append((q, zeta) + make_case(drifting, rng, q, zeta, three))
    return out


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "reference"])
def test_closed_loop_residual_in_a_current(drifting, cases, compiled):
    """Λ_i(v̇_i − v̇_i^d) + (μ_ii+δ_ii)ṽ_i + D_iẋ̃_i + K_ix̃_i = 0 for every level, the plant being the controller's
    model with the current (both the compiled step and the reference path)."""
    for q, zeta, ctl, tasks, refs, K_blocks, D_blocks in cases:
        if not compiled:
            ctl = HierarchicalComplianceController(drifting, ctl.levels, use_compiled=False)
        assert ctl.jbar_dot_method == "difference"  # (the exact J̄̇ needs a model without current)
        levels, _ = closed_loop_levels(drifting, q, zeta, ctl, tasks, refs, K_blocks, D_blocks)
        assert_closed_loop(levels, ctl.level_names, 1e-7)


def test_at_rest_in_a_current_the_camera_holds(drifting):
    """At rest in the current, camera reference zero: τ is not g (it holds against the drag) and the camera's
    acceleration is zero (it was 1e-2 m/s² and more with the old law)."""
    q = drifting.neutral_configuration()
    q[7:] = np.radians([45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0])
    zeta = np.zeros(drifting.nv)
    ctl = HierarchicalComplianceController(drifting, [Level(CameraTask(), 0.0, 300.0), Level(JointTask(), 20.0, 15.0)])
    refs = {"camera": TaskReference(velocity=np.zeros(6), acceleration=np.zeros(6)),
            "joints": TaskReference(position=q[7:].copy())}
    tau = ctl.compute(0.0, q, zeta, refs).tau
    g = dyn.restoring_forces(drifting, q)
    assert np.linalg.norm(tau - g) > 1.0, "τ must hold against the current's drag"
    J, Jdz = dyn.frame_jacobian_derivative(drifting, q, zeta, "camera")
    camera_acceleration = J @ dyn.forward_dynamics(drifting, q, zeta, tau) + Jdz
    assert_close(camera_acceleration, np.zeros(6), 0.0, atol=1e-9, what="camera acceleration at rest")

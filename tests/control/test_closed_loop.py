"""Closed loop with a perfect model (docs/controller.md §3 and §14): the plant and the controller share the AIAUV
model (linear damping, restoring on), τ is applied directly (no allocation, no saturation), and the controller
is updated at every RK4 plant step (dt = 2 ms, zero-order hold).

The top level regulates its task to a set-point with K_1 > 0. Its Lyapunov function
V_1 = ½ẋ̃_1ᵀΛ_1ẋ̃_1 + ½x̃_1ᵀK_1x̃_1 obeys V̇_1 = −ẋ̃_1ᵀ(δ_11 + D_1)ẋ̃_1 ≤ 0 (using Λ̇_1 − 2μ_11 skew). For the camera
pose error, d/dt ½x̃ᵀKx̃ = x̃ᵀKJ_cζ holds exactly when K is isotropic on the translation and on the rotation
(see test_tasks.py), so K_1 = blkdiag(k_p I_3, k_r I_3).
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import nonsingular_dropped_joint
from uvms import dynamics as dyn
from uvms.control import (
    CameraTask,
    HierarchicalComplianceController,
    JointTask,
    Level,
    SphereDistanceTask,
    TaskReference,
)
from uvms.dynamics.integrator import rk4_step
from uvms.spatial import rotation_about_axis, transform

DT_S = 0.002
DURATION_S = 3.0
ZOH_SLACK = 1e-9  # relative increase of V_1 allowed per step for the zero-order hold

K_CAMERA = np.diag([200.0] * 3 + [20.0] * 3)  # [N/m] translation, [N m/rad] rotation
D_CAMERA = np.diag([200.0] * 3 + [8.0] * 3)  # [N s/m], [N m s/rad]
K_DISTANCE = np.array([[100.0]])  # [N/m]
D_DISTANCE = np.array([[150.0]])  # [N s/m]


def start_state(model):
    q = model.neutral_configuration()
    q[0:3] = [0.5, -1.0, 2.0]
    q[7:] = [0.3, 0.1, -0.2, 0.15, 0.25, -0.1, 0.2, 0.05]
    zeta = np.random.default_rng(11).normal(0.0, 0.03, model.nv)  # not at rest: the kinetic part counts too
    return q, zeta


def camera_target(model, q):
    """The start camera pose displaced by 5 cm and turned by 3° (camera frame)."""
    axis = np.array([1.0, -1.0, 2.0]) / np.sqrt(6.0)
    offset = 0.05 * np.array([0.6, 0.0, 0.8])
    return dyn.frame_pose(model, q, "camera") @ transform(rotation_about_axis(axis, np.radians(3.0)), offset)


def hierarchy(model, q, kind):
    """(levels, references, top task, K_1, D_1) of the two hierarchies under test."""
    camera = CameraTask()
    camera_ref = TaskReference(position=camera_target(model, q))
    if kind == "camera on top":
        joints = JointTask()
        levels = [Level(camera, K_CAMERA, D_CAMERA), Level(joints, 10.0, 20.0)]
        refs = {"camera": camera_ref, "joints": TaskReference(position=joints.value(model, q))}
        return levels, refs, camera, K_CAMERA, D_CAMERA
    distance = SphereDistanceTask(center_m=tuple(q[0:3] + np.array([0.5, 1.5, 0.3])), radius_m=0.3)
    joints = JointTask().without(nonsingular_dropped_joint(model, q, [distance, camera], JointTask()))
    levels = [Level(distance, K_DISTANCE, D_DISTANCE), Level(camera, K_CAMERA, D_CAMERA),
              Level(joints, 10.0, 20.0)]
    refs = {"obstacle": TaskReference(position=distance.value(model, q) + 0.05), "camera": camera_ref,
            "joints": TaskReference(position=joints.value(model, q))}
    return levels, refs, distance, K_DISTANCE, D_DISTANCE


def simulate(model, kind):
    """V_1, the dissipation rate ẋ̃_1ᵀ(δ_11 + D_1)ẋ̃_1 and min σ_min at every control step."""
    q, zeta = start_state(model)
    levels, refs, top, K1, D1 = hierarchy(model, q, kind)
    ctl = HierarchicalComplianceController(model, levels)
    V, power, sigma = [], [], []
    for k in range(round(DURATION_S / DT_S) + 1):
        out = ctl.compute(k * DT_S, q, zeta, refs)
        M, _, D, _ = dyn.dynamics_terms(model, q, zeta)
        J = top.jacobian(model, q)
        MinvJt = np.linalg.solve(M, J.T)
        Lam = np.linalg.inv(J @ MinvJt)
        Jp = MinvJt @ Lam  # J̄_1^{M+} = J_1^{M+} at level 1
        e, ed = out.level(top.name, "task_error"), out.level(top.name)
        V.append(0.5 * ed @ Lam @ ed + 0.5 * e @ K1 @ e)
        power.append(ed @ (Jp.T @ D @ Jp + D1) @ ed)
        sigma.append(out.sigma_min.min())
        q, zeta = rk4_step(model, q, zeta, out.tau, DT_S)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(zeta))
    return np.array(V), np.array(power), np.array(sigma)


@pytest.fixture(scope="module", params=["camera on top", "distance on top"])
def run(request, aiauv):
    return request.param, simulate(aiauv, request.param)


def test_level_one_lyapunov_function_never_increases(run):
    kind, (V, _, sigma) = run
    assert sigma.min() > 1e-3, f"{kind}: the hierarchy came near a singularity (σ_min = {sigma.min():.2e})"
    steps = np.diff(V)
    worst = int(np.argmax(steps / V[:-1]))
    assert np.all(steps <= ZOH_SLACK * V[:-1]), (
        f"{kind}: V_1 rose at step {worst}: {V[worst]:.6e} → {V[worst + 1]:.6e}")


def test_level_one_lyapunov_function_decreases_overall(run):
    kind, (V, _, _) = run
    assert V[0] > 1e-3
    assert V[-1] < 0.05 * V[0], f"{kind}: V_1 went from {V[0]:.3e} to only {V[-1]:.3e} in {DURATION_S} s"


def test_level_one_energy_balance(run):
    """V_1(0) − V_1(t) = ∫ẋ̃_1ᵀ(δ_11 + D_1)ẋ̃_1 dt: the level is exactly the designed dissipative impedance."""
    kind, (V, power, _) = run
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * DT_S)])
    mismatch = np.abs(V[0] - V - dissipated).max()
    assert mismatch <= 1e-2 * V[0], f"{kind}: energy balance off by {mismatch:.3e} (V_1(0) = {V[0]:.3e})"

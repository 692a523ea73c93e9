"""The OSF baseline (uvms.control.osf): its textbook property and what contact does to it.

* With a perfect model and τ_ext = 0 the closed-loop task dynamics are the desired inertia-shaped ones:
  Λ_d,i(v̇_i − v̇_i^d) + D_iẋ̃_i + K_ix̃_i = 0 on every level, and at the top Λ_d,1ẍ̃_1 + D_1ẋ̃_1 + K_1x̃_1 = 0
  (residual 1e-9 relative to the terms).
* Under an external force they differ by the term the theory predicts, Λ_d,iΛ_i⁻¹F_i^ext with
  F_i^ext = (J̄_i^{M+})ᵀτ_ext (the compliance controller: F_i^ext itself).
* Strict priority: a lower level's gains change no higher level's acceleration.
* The compiled step equals the numpy form (by the same central difference: within the bound that rounding sets, from
  κ(J̄) and the step); with the natural inertia the OSF is the compliance law without its
  natural μ_ii + δ_ii.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_close, central_difference_rounding
from test_tpik import case  # a random state, [obstacle; camera; joints − k], references with positions
from uvms import dynamics as dyn
from uvms.control import HierarchicalComplianceController, Level
from uvms.control.hierarchy import decompose_kernel
from uvms.control.osf import OperationalSpaceController, OSFLevel

K = (60.0, np.array([200.0, 200.0, 200.0, 20.0, 20.0, 20.0]), 20.0)
D = (150.0, np.array([300.0, 300.0, 300.0, 60.0, 60.0, 60.0]), 15.0)
INERTIA = (40.0, np.array([50.0, 30.0, 45.0, 2.5, 8.0, 1.5]), np.array([4.0, 4.0, 30.0, 16.0, 100.0, 40.0, 30.0]))


def osf(model, tasks, inertias=INERTIA, stiffness=K, **options):
    return OperationalSpaceController(model, [OSFLevel(t, k, d, m) for t, k, d, m in
                                              zip(tasks, stiffness, D, inertias)], **options)


def block(x, dim):
    a = np.asarray(x, dtype=float)
    return a * np.eye(dim) if a.ndim == 0 else np.diag(a)


def closed_loop_terms(model, ctl, tasks, q, zeta, refs, tau_ext):
    """Per level (Λ_d,i(v̇_i − v̇_i^d), D_iẋ̃_i + K_ix̃_i, the predicted Λ_d,iΛ_i⁻¹F_i^ext) with ζ̇ from the plant
    (the controller's model) under τ + τ_ext, and the top level's Λ_d,1ẍ̃_1."""
    out = ctl.compute(0.0, q, zeta, refs)
    zeta_dot = dyn.forward_dynamics(model, q, zeta, out.tau + tau_ext)
    M = dyn.mass_matrix(model, q)
    A = ctl.stacked_jacobian(q)
    Jbar, Lam, Jbar_inv, T, A_inv, _ = decompose_kernel(M, A, ctl.offsets)
    Jbar_dot, A_dot = ctl.derivatives(q, zeta, "exact")
    xd = np.concatenate([refs[t.name].velocity for t in tasks])
    xdd = np.concatenate([refs[t.name].acceleration for t in tasks])
    T_dot = (Jbar_dot - T @ A_dot) @ A_inv
    v_dot_err = Jbar @ zeta_dot + Jbar_dot @ zeta - (T @ xdd + T_dot @ xd)
    F_ext = Jbar_inv.T @ tau_ext
    rows = []
    o = ctl.offsets
    for i, (t, k, d, m) in enumerate(zip(tasks, K, D, INERTIA)):
        s = slice(o[i], o[i + 1])
        Lam_d = block(m, t.dim)
        rows.append((Lam_d @ v_dot_err[s], block(d, t.dim) @ out.task_velocity_error[s] +
                     block(k, t.dim) @ out.task_error[s], Lam_d @ np.linalg.solve(Lam[s, s], F_ext[s])))
    top = tasks[0]
    x_ddot = top.jacobian(model, q) @ zeta_dot + top.jdot_zeta(model, q, zeta) - xdd[:1]
    return rows, block(INERTIA[0], 1) @ x_ddot


@pytest.mark.parametrize("seed", range(5))
def test_with_a_perfect_model_the_task_dynamics_are_the_desired_inertia_shaped_ones(aiauv, seed):
    rng = np.random.default_rng(seed)
    q, zeta, tasks, refs = case(aiauv, rng)
    ctl = osf(aiauv, tasks)
    rows, top_inertial = closed_loop_terms(aiauv, ctl, tasks, q, zeta, refs, np.zeros(aiauv.nv))
    for i, (inertial, feedback, _) in enumerate(rows):
        scale = np.linalg.norm(inertial) + np.linalg.norm(feedback)
        assert np.linalg.norm(inertial + feedback) <= 1e-9 * scale, f"level {i + 1}"
    inertial, feedback, _ = rows[0]
    assert np.linalg.norm(top_inertial + feedback) <= 1e-9 * (np.linalg.norm(top_inertial) + np.linalg.norm(feedback))


@pytest.mark.parametrize("seed", range(4))
def test_under_contact_they_differ_by_the_predicted_term(aiauv, seed):
    """τ_ext of a contact force at the camera (not measured): the residual of every level is
    Λ_d,iΛ_i⁻¹(J̄_i^{M+})ᵀτ_ext, which is not F_i^ext (the shaped inertia is wrong in contact)."""
    rng = np.random.default_rng(100 + seed)
    q, zeta, tasks, refs = case(aiauv, rng)
    J_cam = dyn.frame_jacobian(aiauv, q, "camera")
    tau_ext = J_cam.T @ np.concatenate([rng.normal(0.0, 20.0, 3), rng.normal(0.0, 2.0, 3)])
    ctl = osf(aiauv, tasks)
    rows, _ = closed_loop_terms(aiauv, ctl, tasks, q, zeta, refs, tau_ext)
    for i, (inertial, feedback, predicted) in enumerate(rows):
        scale = np.linalg.norm(inertial) + np.linalg.norm(feedback) + np.linalg.norm(predicted)
        assert np.linalg.norm(inertial + feedback - predicted) <= 1e-9 * scale, f"level {i + 1}"
    # the camera level feels the contact scaled by Λ_dΛ⁻¹, not as itself
    M = dyn.mass_matrix(aiauv, q)
    _, Lam, Jbar_inv, *_ = decompose_kernel(M, ctl.stacked_jacobian(q), ctl.offsets)
    F_cam = (Jbar_inv.T @ tau_ext)[1:7]
    assert np.linalg.norm(rows[1][2] - np.diag(INERTIA[1]) @ np.linalg.solve(Lam[1:7, 1:7], F_cam)) < 1e-9
    assert np.linalg.norm(rows[1][2] - F_cam) > 0.05 * np.linalg.norm(F_cam)


def test_strict_priority_a_lower_levels_gains_leave_the_higher_levels_accelerations(aiauv):
    rng = np.random.default_rng(7)
    q, zeta, tasks, refs = case(aiauv, rng)
    accelerations = []
    for joint_stiffness in (20.0, 500.0):
        ctl = osf(aiauv, tasks, stiffness=(K[0], K[1], joint_stiffness))
        zeta_dot = dyn.forward_dynamics(aiauv, q, zeta, ctl.compute(0.0, q, zeta, refs).tau)
        accelerations.append(ctl.stacked_jacobian(q) @ zeta_dot)
    above = slice(0, 7)
    assert_close(accelerations[0][above], accelerations[1][above], rtol=1e-10, what="ẍ of the higher levels")
    assert np.linalg.norm(accelerations[0][7:] - accelerations[1][7:]) > 1e-3


@pytest.mark.parametrize("seed", range(3))
def test_compiled_step_equals_numpy_and_the_natural_inertia_is_the_compliance_law_without_mu_delta(aiauv, seed):
    rng = np.random.default_rng(200 + seed)
    q, zeta, tasks, refs = case(aiauv, rng)
    fast, slow = osf(aiauv, tasks), osf(aiauv, tasks, use_compiled=False)
    assert fast.compiled and not slow.compiled
    a, b = fast.compute(0.0, q, zeta, refs), slow.compute(0.0, q, zeta, refs)
    assert_close(a.tau, b.tau, rtol=1e-6, what="τ (exact J̄̇ against the §4a difference)")
    # both by the §4a difference, at a step where rounding (which differs between the kernel and LAPACK, and
    # between BLAS kernels) stays far below a real difference: within its bound, set by κ(J̄) and the step
    fd_step = 1e-3
    compiled_fd = osf(aiauv, tasks, jbar_dot="difference", fd_step=fd_step).compute(0.0, q, zeta, refs)
    numpy_fd = osf(aiauv, tasks, use_compiled=False, fd_step=fd_step).compute(0.0, q, zeta, refs)
    Jbar = decompose_kernel(dyn.mass_matrix(aiauv, q), fast.stacked_jacobian(q), fast.offsets)[0]
    bound = central_difference_rounding(aiauv.nv, np.linalg.cond(Jbar), np.linalg.norm(zeta), fd_step)
    assert bound < 1e-8
    assert_close(compiled_fd.tau, numpy_fd.tau, rtol=bound, what="τ, both by the §4a difference")
    # Λ_d = Λ: F_osf = F_compliance + bd(μ + δ)ṽ, i.e. τ_osf − τ_compliance = J̄ᵀ bd(μ + δ) ṽ
    natural = osf(aiauv, tasks, inertias=(None, None, None)).compute(0.0, q, zeta, refs)
    compliance = HierarchicalComplianceController(aiauv, [Level(t, k, d) for t, k, d in zip(tasks, K, D)])
    c = compliance.compute(0.0, q, zeta, refs)
    M, C, Dm, _ = dyn.dynamics_terms(aiauv, q, zeta)
    Jbar, Lam, Jbar_inv, *_ = decompose_kernel(M, compliance.stacked_jacobian(q), compliance.offsets)
    Jbar_dot, _ = compliance.derivatives(q, zeta)
    o = compliance.offsets
    bd = np.zeros_like(M)
    for i in range(len(tasks)):
        s = slice(o[i], o[i + 1])
        Z = Jbar_inv[:, s]
        bd[s, s] = Z.T @ (C + Dm) @ Z - Lam[s, s] @ (Jbar_dot @ Z)[s]
    assert_close(natural.tau - c.tau, Jbar.T @ (bd @ c.nullspace_velocity_error), rtol=1e-9,
                 what="τ_osf(natural) − τ_compliance")

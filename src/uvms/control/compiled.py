"""One whole controller step in compiled code, for hierarchies of the built-in tasks.

The Python path of :class:`~uvms.control.controller.HierarchicalComplianceController` calls the model and every
task separately; this kernel does the same §6 algorithm in one call: the body Jacobians of one kinematic pass
give M, C + D, g and every task Jacobian at q; the directional difference of §4a needs only M and the task
Jacobians at q ⊕ ±hζ. Tasks are encoded per level as (kind, argument):

* ``FRAME`` — 6-D body Jacobian of frame ``argument`` (the camera task);
* ``JOINTS`` — the joints ``joint_list[argument : argument + m]`` (the joint task);
* ``SPHERE`` — distance from the base origin to the point ``task_floats[argument : argument + 3]``.

Everything here is the same mathematics as :mod:`uvms.control.hierarchy` (tests compare the two paths).
"""

from __future__ import annotations

import math

import numpy as np

from uvms.control.hierarchy import (
    apply_T,
    block_rows_times,
    extended_jacobian_kernel,
    lower_block_inverses,
    solve_lower_vec,
    solve_upper_vec,
    whiten,
)
from uvms.control.linalg import smallest_singular_value_lower, solve_lower, solve_upper
from uvms.dynamics.kernels import (
    _twist_to_child,
    body_jacobians,
    crba_from_rotations,
    kinematics_into,
    mass_and_bias_matrices,
    relative_velocity,
)
from uvms.sim.integrator import retract
from uvms.spatial import jit, rotation_log

FRAME, JOINTS, SPHERE = 0, 1, 2


@jit
def stack_task_jacobians(body, frames, ints, J, R_base, p_base, kinds, args, joint_list, task_floats, offsets):
    """A = [J_1; …; J_r] from the body Jacobians J (n_bodies, nv, 6) of one configuration."""
    nv = J.shape[1]
    nb = ints[0]
    A = np.zeros((nv, nv))
    col = np.empty(6)
    for lvl in range(kinds.shape[0]):
        row0 = offsets[lvl]
        kind = kinds[lvl]
        if kind == FRAME:
            f = args[lvl]
            b = ints[2 + nb + f]
            Rf = frames[f, 0:9].reshape((3, 3))
            pf = frames[f, 9:12]
            for c in range(6 + b):
                _twist_to_child(Rf, pf, J[b, c], col)
                for r in range(6):
                    A[row0 + r, c] = col[r]
        elif kind == JOINTS:
            for r in range(offsets[lvl + 1] - row0):
                A[row0 + r, 6 + joint_list[args[lvl] + r]] = 1.0
        else:  # SPHERE: J = [−n̂ᵀR_b, 0, 0]
            o = args[lvl]
            d0 = task_floats[o] - p_base[0]
            d1 = task_floats[o + 1] - p_base[1]
            d2 = task_floats[o + 2] - p_base[2]
            s = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            for c in range(3):
                A[row0, c] = -(d0 * R_base[0, c] + d1 * R_base[1, c] + d2 * R_base[2, c]) / s
    return A


@jit
def _task_jacobians_at(body, frames, ints, q, kinds, args, joint_list, task_floats, offsets, R_w, p_w, R_rel):
    """A at q; R_w, p_w, R_rel are filled with the kinematics of q (callers reuse them)."""
    kinematics_into(body, ints, q, R_w, p_w, R_rel)
    J, _ = body_jacobians(body, ints, R_rel, np.zeros(q.shape[0] - 1), False)
    return stack_task_jacobians(body, frames, ints, J, R_w[0], p_w[0], kinds, args, joint_list, task_floats, offsets)


@jit
def _frame_pose_error(frames, ints, R_w, p_w, f, pose_des, out, o):
    """out[o:o+6] = [R_cᵀ(p_c − p_d); log(R_dᵀ R_c)]: the body-frame pose error of frame f (CameraTask.error)."""
    b = ints[2 + ints[0] + f]
    Rf = frames[f, 0:9].reshape((3, 3))
    pf = frames[f, 9:12]
    Rc = R_w[b] @ Rf
    pc = p_w[b] + R_w[b] @ pf
    Rd = pose_des[0:9].reshape((3, 3))
    d = pc - pose_des[9:12]
    for r in range(3):
        out[o + r] = Rc[0, r] * d[0] + Rc[1, r] * d[1] + Rc[2, r] * d[2]
    phi = rotation_log(Rd.T @ Rc)
    for r in range(3):
        out[o + 3 + r] = phi[r]


@jit
def _mv(A, x):
    """A x by loops (numba's @ calls BLAS, whose overhead exceeds a 14×14 product)."""
    n, m = A.shape
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += A[i, k] * x[k]
        out[i] = s
    return out


@jit
def _diagonal_block_times(P, Q, v, a, b):
    """(P Q)[a:b, a:b] v[a:b] without forming P Q."""
    out = np.zeros(b - a)
    for i in range(a, b):
        s = 0.0
        for j in range(a, b):
            pq = 0.0
            for k in range(P.shape[1]):
                pq += P[i, k] * Q[k, j]
            s += pq * v[j]
        out[i - a] = s
    return out


@jit
def _mtv(A, x):
    """Aᵀ x by loops."""
    n, m = A.shape
    out = np.zeros(m)
    for k in range(n):
        xk = x[k]
        for i in range(m):
            out[i] += A[k, i] * xk
    return out


@jit
def controller_step_kernel(body, frames, ints, vc, q, zeta, kinds, args, joint_list, task_floats, offsets,
                           x_des, pose_des, has_position, xd_des, xdd_des, K, D_K, fd_step):
    """τ of the compact law (CONTROLLER.md §3) with §5 numerics and J̄̇, Ȧ by §4a, in one call.

    Position references: for levels with ``has_position``, x^d in ``x_des`` (JOINTS, SPHERE) or, for FRAME levels,
    the desired pose in row ``lvl`` of ``pose_des`` ([R (9), p (3)]); x̃ = x − x^d as the tasks' ``error``.
    Returns (τ, F, x̃, ẋ̃, ṽ, σ_min per level).
    """
    nb = ints[0]
    nv = zeta.shape[0]
    r = offsets.shape[0] - 1
    x_err = np.zeros(nv)
    for lvl in range(r):
        if has_position[lvl] == 0:
            continue
        o = offsets[lvl]
        if kinds[lvl] == JOINTS:
            for k in range(offsets[lvl + 1] - o):
                x_err[o + k] = q[7 + joint_list[args[lvl] + k]] - x_des[o + k]
        elif kinds[lvl] == SPHERE:
            t = args[lvl]
            d0, d1, d2 = task_floats[t] - q[0], task_floats[t + 1] - q[1], task_floats[t + 2] - q[2]
            x_err[o] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - x_des[o]
    # model terms and task Jacobians at q (one kinematic pass)
    M, CD, g = mass_and_bias_matrices(body, ints, q, relative_velocity(vc, q, zeta))
    R_w = np.empty((nb, 3, 3))
    p_w = np.empty((nb, 3))
    R_rel = np.empty((nb, 3, 3))
    A = _task_jacobians_at(body, frames, ints, q, kinds, args, joint_list, task_floats, offsets, R_w, p_w, R_rel)
    for lvl in range(r):
        if has_position[lvl] != 0 and kinds[lvl] == FRAME:
            _frame_pose_error(frames, ints, R_w, p_w, args[lvl], pose_des[lvl], x_err, offsets[lvl])
    # §5 at q, without forming Q, T or A⁻¹ (they are only applied to vectors)
    L, B, Lb = whiten(M, A)
    Ld_inv, Lam = lower_block_inverses(Lb, offsets)
    Jbar = block_rows_times(Lb, solve_lower(Lb, A), offsets)  # J̄ = blkdiag(L_ii) L_b⁻¹ A
    Lt = L.T.copy()
    Lbt = Lb.T.copy()
    Qt = solve_lower(Lb, B).T.copy()  # Q = L_b⁻¹ B
    Jbar_inv = solve_upper(Lt, Qt @ Ld_inv)  # J̄⁻¹ = L⁻ᵀ Qᵀ blkdiag(L_ii)⁻¹
    sigma = np.empty(r)
    for lvl in range(r):
        a, b = offsets[lvl], offsets[lvl + 1]
        sigma[lvl] = smallest_singular_value_lower(Lb[a:b, a:b].copy())
    # §4a: J̄̇ and Ȧ along q ⊕ ±hζ
    speed = 0.0
    for k in range(nv):
        speed += zeta[k] * zeta[k]
    speed = math.sqrt(speed)
    Jbar_dot = np.zeros((nv, nv))
    A_dot = np.zeros((nv, nv))
    if speed > 0.0:
        h = fd_step / speed
        for sign in (1.0, -1.0):
            qs = retract(q, sign * h * zeta)
            As = _task_jacobians_at(body, frames, ints, qs, kinds, args, joint_list, task_floats, offsets,
                                    R_w, p_w, R_rel)
            Js = extended_jacobian_kernel(crba_from_rotations(body, ints, R_rel), As, offsets)
            w = sign / (2.0 * h)
            for i in range(nv):
                for j in range(nv):
                    Jbar_dot[i, j] += w * Js[i, j]
                    A_dot[i, j] += w * As[i, j]
    # compact torque law: τ = g + (C + D)ζ + J̄ᵀF
    xd_err = _mv(A, zeta) - xd_des
    v_err = apply_T(Lb, xd_err, offsets)  # ṽ = T ẋ̃
    # ζ^d = A⁻¹ẋ^d = L⁻ᵀ Bᵀ L_b⁻ᵀ L_b⁻¹ ẋ^d
    zeta_des = solve_upper_vec(Lt, _mtv(B, solve_upper_vec(Lbt, solve_lower_vec(Lb, xd_des))))
    acc = apply_T(Lb, xdd_des - _mv(A_dot, zeta_des), offsets) + _mv(Jbar_dot, zeta_des - zeta)
    F = _mv(Lam, acc) - _mv(D_K, xd_err) - _mv(K, x_err)
    Zt = Jbar_inv.T.copy()
    CDZ = CD @ Jbar_inv
    for lvl in range(r):
        a, b = offsets[lvl], offsets[lvl + 1]
        # (μ_ii + δ_ii) ṽ_i = Z_iᵀ(C + D)Z_i ṽ_i − Λ_i (J̄̇ Z)_ii ṽ_i
        F[a:b] -= _diagonal_block_times(Zt, CDZ, v_err, a, b)
        F[a:b] += _mv(Lam[a:b, a:b], _diagonal_block_times(Jbar_dot, Jbar_inv, v_err, a, b))
    tau = g + _mv(CD, zeta) + _mtv(Jbar, F)
    return tau, F, x_err, xd_err, v_err, sigma

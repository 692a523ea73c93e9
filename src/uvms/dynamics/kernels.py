"""Numba kernels of the multibody dynamics with general 6×6 body inertias (rigid body + added mass).

The model arrives packed as :attr:`uvms.model.vehicle.VehicleModel.arrays` = ``(body, frames, ints, current)``:

* ``body`` (n_bodies, BODY_WIDTH): one row per body with its fixed parent-to-joint rotation and offset, joint
  axis, 6×6 generalized inertia (M_RB + M_A about the body origin), 6×6 linear damping, the strip-drag gain of a
  cylinder, the per-DOF quadratic damping gains and restoring terms, at the column offsets of
  :mod:`uvms.model.layout`;
* ``frames`` (n_frames, 12): rotation and position of each named frame in its body;
* ``ints``: [n_bodies, n_strips, parent of each body, body of each frame];
* ``current`` (3,): uniform current in the inertial frame.

Few, flat arrays keep the call cheap (numba unboxes each array argument, and each reshape costs as much as the
arithmetic of a small transform). Velocities passed to the dynamics kernels are **fluid-relative**; only
:func:`forward_dynamics_into` handles the current. Body ``i ≥ 1`` is moved by joint ``i − 1``: configuration
index ``6 + i``, velocity index ``5 + i``; every ancestor of body ``i`` has a smaller index, so body ``i``'s
Jacobian has non-zero columns only below ``6 + i``.

Transforms: g_i = (R_i, p_i) takes body i's coordinates to its parent's, with R_i = R_tree,i · Rot(axis_i, θ_i).
A parent twist maps to the child by Ad_{g_i⁻¹} (ν_i = R_iᵀ(v_λ + ω_λ × p_i), R_iᵀω_λ), a child wrench to the
parent by its transpose, and an inertia by Ad_{g_i⁻¹}ᵀ I Ad_{g_i⁻¹}; all three are written out in their
structured form. Jacobians are stored column by column, J[i, c] being the body-i twist of unit velocity c.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.model.layout import AXIS, DAMPING, INERTIA, P_TREE, QUADRATIC_DAMPING, R_TREE, RESTORING, STRIP_DRAG
from uvms.spatial import inlined, jit, quat_to_rotation


# --------------------------------------------------------------------------------------------------------------
# structured spatial transforms
# --------------------------------------------------------------------------------------------------------------
# The small per-body helpers below are inlined into the passes that call them (``inlined``): their arguments are
# views of the per-body arrays (R_i, ν_i, J_i[c], ...), and a call of a compiled kernel counts a reference on each
# view it passes, which costs more than the helper's own work at this size; inlined, the counts cancel.
@inlined
def _twist_to_child(R, p, nu, out):
    """out = Ad_{g⁻¹} ν for g = (R, p): [Rᵀ(v + ω × p); Rᵀω]."""
    w0, w1, w2 = nu[3], nu[4], nu[5]
    a0 = nu[0] + w1 * p[2] - w2 * p[1]
    a1 = nu[1] + w2 * p[0] - w0 * p[2]
    a2 = nu[2] + w0 * p[1] - w1 * p[0]
    for r in range(3):
        out[r] = R[0, r] * a0 + R[1, r] * a1 + R[2, r] * a2
        out[3 + r] = R[0, r] * w0 + R[1, r] * w1 + R[2, r] * w2


@inlined
def _wrench_to_parent_add(R, p, f, out):
    """out += Ad_{g⁻¹}ᵀ f = [R f_lin; R f_ang + p × R f_lin]."""
    l0 = R[0, 0] * f[0] + R[0, 1] * f[1] + R[0, 2] * f[2]
    l1 = R[1, 0] * f[0] + R[1, 1] * f[1] + R[1, 2] * f[2]
    l2 = R[2, 0] * f[0] + R[2, 1] * f[1] + R[2, 2] * f[2]
    out[0] += l0
    out[1] += l1
    out[2] += l2
    out[3] += R[0, 0] * f[3] + R[0, 1] * f[4] + R[0, 2] * f[5] + p[1] * l2 - p[2] * l1
    out[4] += R[1, 0] * f[3] + R[1, 1] * f[4] + R[1, 2] * f[5] + p[2] * l0 - p[0] * l2
    out[5] += R[2, 0] * f[3] + R[2, 1] * f[4] + R[2, 2] * f[5] + p[0] * l1 - p[1] * l0


@inlined
def _inertia_to_parent_add(R, p, I, out, tmp):
    """out += Ad_{g⁻¹}ᵀ I Ad_{g⁻¹} for a symmetric 6×6 I (tmp: 6×6 scratch).

    Ad_{g⁻¹} = blkdiag(Rᵀ, Rᵀ) T with T = [[1, −S], [0, 1]], S = S(p). First I' = blkdiag(R, R) I blkdiag(R, R)ᵀ
    (blocks A', B', C'), then Tᵀ I' T = [[A', W], [Wᵀ, C' + S B' − Wᵀ S]] with W = B' − A' S.
    """
    # tmp = blkdiag(R, R) I blkdiag(R, R)ᵀ, block by block: R X Rᵀ
    for br in range(2):
        for bc in range(2):
            o_r, o_c = 3 * br, 3 * bc
            for r in range(3):
                y0 = R[r, 0] * I[o_r, o_c] + R[r, 1] * I[o_r + 1, o_c] + R[r, 2] * I[o_r + 2, o_c]
                y1 = R[r, 0] * I[o_r, o_c + 1] + R[r, 1] * I[o_r + 1, o_c + 1] + R[r, 2] * I[o_r + 2, o_c + 1]
                y2 = R[r, 0] * I[o_r, o_c + 2] + R[r, 1] * I[o_r + 1, o_c + 2] + R[r, 2] * I[o_r + 2, o_c + 2]
                for c in range(3):
                    tmp[o_r + r, o_c + c] = y0 * R[c, 0] + y1 * R[c, 1] + y2 * R[c, 2]
    p0, p1, p2 = p[0], p[1], p[2]
    # W = B' − A' S (column c of A' S is A'(p × e_c)), kept in tmp's upper-right block
    for r in range(3):
        a0, a1, a2 = tmp[r, 0], tmp[r, 1], tmp[r, 2]
        tmp[r, 3] -= a1 * p2 - a2 * p1
        tmp[r, 4] -= a2 * p0 - a0 * p2
        tmp[r, 5] -= a0 * p1 - a1 * p0
    W = tmp[0:3, 3:6]
    for r in range(3):
        for c in range(3):
            out[r, c] += tmp[r, c]
            out[r, 3 + c] += W[r, c]
            out[3 + c, r] += W[r, c]
    # bottom right: C' + S B' − Wᵀ S, with B' from the untouched lower-left block B'ᵀ of tmp
    for c in range(3):
        b0, b1, b2 = tmp[3 + c, 0], tmp[3 + c, 1], tmp[3 + c, 2]
        sb0 = p1 * b2 - p2 * b1
        sb1 = p2 * b0 - p0 * b2
        sb2 = p0 * b1 - p1 * b0
        # (Wᵀ S)[r, c] = Σ_k W[k, r] S[k, c];  S[:, c] = p × e_c
        if c == 0:
            s0, s1, s2 = 0.0, p2, -p1
        elif c == 1:
            s0, s1, s2 = -p2, 0.0, p0
        else:
            s0, s1, s2 = p1, -p0, 0.0
        out[3, 3 + c] += tmp[3, 3 + c] + sb0 - (W[0, 0] * s0 + W[1, 0] * s1 + W[2, 0] * s2)
        out[4, 3 + c] += tmp[4, 3 + c] + sb1 - (W[0, 1] * s0 + W[1, 1] * s1 + W[2, 1] * s2)
        out[5, 3 + c] += tmp[5, 3 + c] + sb2 - (W[0, 2] * s0 + W[1, 2] * s1 + W[2, 2] * s2)


@inlined
def _inertia_times(body, i, x, out):
    """out = M_i x (body i's 6×6 inertia)."""
    for r in range(6):
        s = 0.0
        for c in range(6):
            s += body[i, INERTIA + 6 * r + c] * x[c]
        out[r] = s


@inlined
def _cross_bias(nu, Mnu, out):
    """out = −ad_νᵀ M ν = [ω × p; v × p + ω × h] with (p; h) = M ν (Kirchhoff, docs/vehicle-model.md §2.2)."""
    v0, v1, v2, w0, w1, w2 = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    p0, p1, p2, h0, h1, h2 = Mnu[0], Mnu[1], Mnu[2], Mnu[3], Mnu[4], Mnu[5]
    out[0] = w1 * p2 - w2 * p1
    out[1] = w2 * p0 - w0 * p2
    out[2] = w0 * p1 - w1 * p0
    out[3] = v1 * p2 - v2 * p1 + w1 * h2 - w2 * h1
    out[4] = v2 * p0 - v0 * p2 + w2 * h0 - w0 * h2
    out[5] = v0 * p1 - v1 * p0 + w0 * h1 - w1 * h0


@inlined
def _twist_cross_screw(nu, body, i, qd, out):
    """out = ad_ν Φ θ̇ with Φ = [0; axis]: [v × a; ω × a] θ̇."""
    a0, a1, a2 = body[i, AXIS], body[i, AXIS + 1], body[i, AXIS + 2]
    out[0] = (nu[1] * a2 - nu[2] * a1) * qd
    out[1] = (nu[2] * a0 - nu[0] * a2) * qd
    out[2] = (nu[0] * a1 - nu[1] * a0) * qd
    out[3] = (nu[4] * a2 - nu[5] * a1) * qd
    out[4] = (nu[5] * a0 - nu[3] * a2) * qd
    out[5] = (nu[3] * a1 - nu[4] * a0) * qd


@inlined
def _axis_dot_ang(body, i, f):
    """Φ_iᵀ f = axis · f_ang."""
    return body[i, AXIS] * f[3] + body[i, AXIS + 1] * f[4] + body[i, AXIS + 2] * f[5]


# --------------------------------------------------------------------------------------------------------------
# per-link hydrodynamic and hydrostatic wrenches
# --------------------------------------------------------------------------------------------------------------
@inlined
def _strip_flow(body, i, n_strips, nu, s):
    """Strip s of link i's cross-flow drag (trapezoid rule over x ∈ [0, L]): its position x_s, its coefficient
    k_s = w_s k_cross |v⊥(x_s)| and v⊥ = B_s ν = (v + x r, w − x q)."""
    L, k_cross = body[i, STRIP_DRAG], body[i, STRIP_DRAG + 1]
    h = L / (n_strips - 1)
    x = s * h
    w = h * (0.5 if (s == 0 or s == n_strips - 1) else 1.0)
    vy = nu[1] + x * nu[5]
    vz = nu[2] - x * nu[4]
    return x, w * k_cross * math.sqrt(vy * vy + vz * vz), vy, vz


@inlined
def link_damping_matrix(body, i, n_strips, nu, out):
    """D_i(ν) of one link (body frame, about its origin): linear damping plus quadratic drag written as a
    symmetric positive semi-definite matrix, D_i(ν) ν = damping force.

    Quadratic part: a cylinder's cross flow Σ_s w_s k_cross |v⊥(x_s)| B_sᵀ B_s over trapezoid strips
    x_s ∈ [0, L] with v⊥(x) = B_s ν = (v + x r, w − x q) (strip theory); then the per-DOF terms d_k |ν_k| on the
    diagonal (Fossen 2021, ch. 6, D_n(ν) = diag(d_k |ν_k|): a cylinder's surge and roll drag, a general body's X_u|u| … N_r|r|).
    """
    for r in range(6):
        for c in range(6):
            out[r, c] = body[i, DAMPING + 6 * r + c]
    if body[i, STRIP_DRAG + 1] != 0.0:
        for s in range(n_strips):
            x, k, vy, vz = _strip_flow(body, i, n_strips, nu, s)
            # B_y = e1 + x e5, B_z = e2 − x e4
            out[1, 1] += k
            out[1, 5] += k * x
            out[5, 1] += k * x
            out[5, 5] += k * x * x
            out[2, 2] += k
            out[2, 4] -= k * x
            out[4, 2] -= k * x
            out[4, 4] += k * x * x
    for r in range(6):
        d = body[i, QUADRATIC_DAMPING + r]
        if d != 0.0:
            out[r, r] += d * abs(nu[r])


@inlined
def restoring_wrench(body, i, R_world_body, out):
    """Gravity plus buoyancy on one link, in its frame (docs/vehicle-model.md §2.3):
    w = [(m − ρ∇) g_b; (m r_g − ρ∇ r_b) × g_b] with g_b = R_world_bodyᵀ e_z (unit); the row stores the products
    with g."""
    gx, gy, gz = R_world_body[2, 0], R_world_body[2, 1], R_world_body[2, 2]
    net = body[i, RESTORING]
    out[0] = net * gx
    out[1] = net * gy
    out[2] = net * gz
    rx, ry, rz = body[i, RESTORING + 1], body[i, RESTORING + 2], body[i, RESTORING + 3]
    out[3] = ry * gz - rz * gy
    out[4] = rz * gx - rx * gz
    out[5] = rx * gy - ry * gx


@inlined
def damping_force(body, i, n_strips, nu, out):
    """out = D_i(ν) ν, the damping force of one link, without forming D_i (same terms as
    :func:`link_damping_matrix`; the per-DOF part is d_k |ν_k| ν_k, Fossen 2021 ch. 6)."""
    for r in range(6):
        s = 0.0
        for c in range(6):
            s += body[i, DAMPING + 6 * r + c] * nu[c]
        out[r] = s
    if body[i, STRIP_DRAG + 1] != 0.0:
        for s in range(n_strips):
            x, k, vy, vz = _strip_flow(body, i, n_strips, nu, s)
            out[1] += k * vy
            out[5] += k * x * vy
            out[2] += k * vz
            out[4] -= k * x * vz
    for r in range(6):
        d = body[i, QUADRATIC_DAMPING + r]
        if d != 0.0:
            out[r] += d * abs(nu[r]) * nu[r]


@inlined
def _external_bias(body, i, n_strips, R_world_body, nu, w_tmp, out):
    """out = D_i(ν_i) ν_i − w_restoring,i: the damping and hydrostatic part of body i's bias."""
    damping_force(body, i, n_strips, nu, out)
    restoring_wrench(body, i, R_world_body, w_tmp)
    for r in range(6):
        out[r] -= w_tmp[r]


# --------------------------------------------------------------------------------------------------------------
# kinematics
# --------------------------------------------------------------------------------------------------------------
@jit
def relative_rotations_into(body, ints, q, R_rel):
    """The parent-to-child rotations R_rel = R_tree · Rot(axis, θ) (Rodrigues), in place."""
    nb = ints[0]
    for r in range(3):
        for c in range(3):
            R_rel[0, r, c] = 1.0 if r == c else 0.0
    for i in range(1, nb):
        angle = q[6 + i]
        c_, s_ = math.cos(angle), math.sin(angle)
        x, y, z = body[i, AXIS], body[i, AXIS + 1], body[i, AXIS + 2]
        C = 1.0 - c_
        J00, J01, J02 = c_ + x * x * C, x * y * C - z * s_, x * z * C + y * s_
        J10, J11, J12 = y * x * C + z * s_, c_ + y * y * C, y * z * C - x * s_
        J20, J21, J22 = z * x * C - y * s_, z * y * C + x * s_, c_ + z * z * C
        for r in range(3):
            t0, t1, t2 = body[i, R_TREE + 3 * r], body[i, R_TREE + 3 * r + 1], body[i, R_TREE + 3 * r + 2]
            R_rel[i, r, 0] = t0 * J00 + t1 * J10 + t2 * J20
            R_rel[i, r, 1] = t0 * J01 + t1 * J11 + t2 * J21
            R_rel[i, r, 2] = t0 * J02 + t1 * J12 + t2 * J22


@jit
def kinematics_into(body, ints, q, R_w, p_w, R_rel):
    """World poses (R_w, p_w) of every body and the parent-to-child rotations R_rel, in place."""
    relative_rotations_into(body, ints, q, R_rel)
    Q = quat_to_rotation(q[3:7])
    for r in range(3):
        p_w[0, r] = q[r]
        for c in range(3):
            R_w[0, r, c] = Q[r, c]
    for i in range(1, ints[0]):
        lam = ints[2 + i]
        px, py, pz = body[i, P_TREE], body[i, P_TREE + 1], body[i, P_TREE + 2]
        for r in range(3):
            a0, a1, a2 = R_w[lam, r, 0], R_w[lam, r, 1], R_w[lam, r, 2]
            p_w[i, r] = p_w[lam, r] + a0 * px + a1 * py + a2 * pz
            for c in range(3):
                R_w[i, r, c] = a0 * R_rel[i, 0, c] + a1 * R_rel[i, 1, c] + a2 * R_rel[i, 2, c]


@jit
def forward_kinematics(body, ints, q):
    """(R_w, p_w, R_rel) of every body."""
    nb = ints[0]
    R_w = np.empty((nb, 3, 3))
    p_w = np.empty((nb, 3))
    R_rel = np.empty((nb, 3, 3))
    kinematics_into(body, ints, q, R_w, p_w, R_rel)
    return R_w, p_w, R_rel


@jit
def body_velocities_into(body, ints, R_rel, zeta, nu):
    """ν_i = Ad_{g_i⁻¹} ν_λ + Φ_i θ̇_i (body twists in body frames)."""
    for r in range(6):
        nu[0, r] = zeta[r]
    for i in range(1, ints[0]):
        _twist_to_child(R_rel[i], body[i, P_TREE:P_TREE + 3], nu[ints[2 + i]], nu[i])
        for r in range(3):
            nu[i, 3 + r] += body[i, AXIS + r] * zeta[5 + i]


@jit
def body_jacobians(body, ints, R_rel, zeta, with_derivative):
    """Body Jacobians J[i, c] (ν_i = Σ_c J[i, c] ζ_c) and, if asked, their time derivatives along ζ:
    J_i = Ad_{g_i⁻¹} J_λ + Φ_i e_i and J̇_i = Ad_{g_i⁻¹} J̇_λ − ad_{Φ_i θ̇_i} Ad_{g_i⁻¹} J_λ."""
    nb = ints[0]
    nv = zeta.shape[0]
    J = np.zeros((nb, nv, 6))
    Jd = np.zeros((nb, nv, 6))
    for r in range(6):
        J[0, r, r] = 1.0
    for i in range(1, nb):
        lam = ints[2 + i]
        ncol = 5 + i
        p = body[i, P_TREE:P_TREE + 3]
        for c in range(ncol):
            _twist_to_child(R_rel[i], p, J[lam, c], J[i, c])
        for r in range(3):
            J[i, ncol, 3 + r] = body[i, AXIS + r]
        if with_derivative:
            qd = zeta[5 + i]
            a0, a1, a2 = body[i, AXIS] * qd, body[i, AXIS + 1] * qd, body[i, AXIS + 2] * qd
            for c in range(ncol):
                _twist_to_child(R_rel[i], p, Jd[lam, c], Jd[i, c])
                # −ad_{[0; a]} y = −[a × y_lin; a × y_ang]
                for b in range(2):
                    y0, y1, y2 = J[i, c, 3 * b], J[i, c, 3 * b + 1], J[i, c, 3 * b + 2]
                    Jd[i, c, 3 * b] -= a1 * y2 - a2 * y1
                    Jd[i, c, 3 * b + 1] -= a2 * y0 - a0 * y2
                    Jd[i, c, 3 * b + 2] -= a0 * y1 - a1 * y0
    return J, Jd


@jit
def _frame_offset(frames, f):
    """(R, p) of frame f's mount on its body (R a writable copy: one compiled signature for every caller)."""
    return frames[f, 0:9].reshape((3, 3)).copy(), frames[f, 9:12]


@jit
def frame_pose_kernel(body, frames, ints, q, f):
    """World pose (R, p) of frame f: its body's pose composed with the frame's mount."""
    R_w, p_w, _ = forward_kinematics(body, ints, q)
    b = ints[2 + ints[0] + f]
    Rf, pf = _frame_offset(frames, f)
    Rb = R_w[b]
    R = np.empty((3, 3))
    p = np.empty(3)
    for r in range(3):
        for c in range(3):
            R[r, c] = Rb[r, 0] * Rf[0, c] + Rb[r, 1] * Rf[1, c] + Rb[r, 2] * Rf[2, c]
        p[r] = p_w[b, r] + Rb[r, 0] * pf[0] + Rb[r, 1] * pf[1] + Rb[r, 2] * pf[2]
    return R, p


@jit
def link_poses_kernel(body, ints, q):
    R_w, p_w, _ = forward_kinematics(body, ints, q)
    return R_w, p_w


@jit
def body_velocities_kernel(body, ints, q, zeta):
    nb = ints[0]
    R_rel = np.empty((nb, 3, 3))
    relative_rotations_into(body, ints, q, R_rel)
    nu = np.empty((nb, 6))
    body_velocities_into(body, ints, R_rel, zeta, nu)
    return nu


@jit
def frame_jacobian_and_derivative_kernel(body, frames, ints, q, zeta, f):
    """(J_f, J̇_f ζ) of frame f: J_f = Ad_{T_bf⁻¹} J_b and J̇_f = Ad_{T_bf⁻¹} J̇_b (the mount is fixed on body b)."""
    nb = ints[0]
    nv = zeta.shape[0]
    R_rel = np.empty((nb, 3, 3))
    relative_rotations_into(body, ints, q, R_rel)
    J, Jd = body_jacobians(body, ints, R_rel, zeta, True)
    b = ints[2 + nb + f]
    Rf, pf = _frame_offset(frames, f)
    Jf = np.zeros((6, nv))
    Jdz = np.zeros(6)
    col = np.empty(6)
    for c in range(6 + b):
        _twist_to_child(Rf, pf, J[b, c], col)
        for r in range(6):
            Jf[r, c] = col[r]
        _twist_to_child(Rf, pf, Jd[b, c], col)
        for r in range(6):
            Jdz[r] += col[r] * zeta[c]
    return Jf, Jdz


# --------------------------------------------------------------------------------------------------------------
# dynamics
# --------------------------------------------------------------------------------------------------------------
@jit
def crba(body, ints, q):
    """Mass matrix M(θ) by the composite-rigid-body algorithm with general 6×6 inertias (added mass inside)."""
    nb = ints[0]
    R_rel = np.empty((nb, 3, 3))
    relative_rotations_into(body, ints, q, R_rel)
    return crba_from_rotations(body, ints, R_rel)


@jit
def crba_from_rotations(body, ints, R_rel):
    """CRBA given the parent-to-child rotations (so a caller that has them need not redo the kinematics)."""
    nb = ints[0]
    nv = 5 + nb
    buf = np.empty(36 * nb + 48)  # scratch: Ic, tmp, F, G
    Ic = buf[0:36 * nb].reshape((nb, 6, 6))
    tmp = buf[36 * nb:36 * nb + 36].reshape((6, 6))
    F = buf[36 * nb + 36:36 * nb + 42]
    G = buf[36 * nb + 42:36 * nb + 48]
    for i in range(nb):
        for r in range(6):
            for c in range(6):
                Ic[i, r, c] = body[i, INERTIA + 6 * r + c]
    for i in range(nb - 1, 0, -1):
        _inertia_to_parent_add(R_rel[i], body[i, P_TREE:P_TREE + 3], Ic[i], Ic[ints[2 + i]], tmp)
    M = np.zeros((nv, nv))
    for i in range(nb - 1, 0, -1):
        di = 5 + i
        a0, a1, a2 = body[i, AXIS], body[i, AXIS + 1], body[i, AXIS + 2]
        for r in range(6):  # F = Ic_i Φ_i
            F[r] = Ic[i, r, 3] * a0 + Ic[i, r, 4] * a1 + Ic[i, r, 5] * a2
        M[di, di] = a0 * F[3] + a1 * F[4] + a2 * F[5]
        j = i
        while True:
            for r in range(6):
                G[r] = 0.0
            _wrench_to_parent_add(R_rel[j], body[j, P_TREE:P_TREE + 3], F, G)
            j = ints[2 + j]
            for r in range(6):
                F[r] = G[r]
            if j == 0:
                break
            dj = 5 + j
            M[di, dj] = _axis_dot_ang(body, j, F)
            M[dj, di] = M[di, dj]
        for r in range(6):
            M[r, di] = F[r]
            M[di, r] = F[r]
    for r in range(6):
        for c in range(6):
            M[r, c] = Ic[0, r, c]
    return M


@jit
def rnea(body, ints, q, zeta, zeta_dot):
    """Inverse dynamics τ = M ζ̇ + C ζ + D ζ + g (recursive Newton-Euler with general body inertias)."""
    nb = ints[0]
    nv = zeta.shape[0]
    R_w, p_w, R_rel = forward_kinematics(body, ints, q)
    nu = np.empty((nb, 6))
    body_velocities_into(body, ints, R_rel, zeta, nu)
    a = np.empty((nb, 6))
    f = np.empty((nb, 6))
    tmp6 = np.empty(6)
    Mnu = np.empty(6)
    ext = np.empty(6)
    for r in range(6):
        a[0, r] = zeta_dot[r]
    for i in range(nb):
        if i > 0:
            _twist_to_child(R_rel[i], body[i, P_TREE:P_TREE + 3], a[ints[2 + i]], a[i])
            _twist_cross_screw(nu[i], body, i, zeta[5 + i], tmp6)
            for r in range(3):
                a[i, r] += tmp6[r]
                a[i, 3 + r] += tmp6[3 + r] + body[i, AXIS + r] * zeta_dot[5 + i]
        _inertia_times(body, i, a[i], f[i])
        _inertia_times(body, i, nu[i], Mnu)
        _cross_bias(nu[i], Mnu, tmp6)
        _external_bias(body, i, ints[1], R_w[i], nu[i], Mnu, ext)
        for r in range(6):
            f[i, r] += tmp6[r] + ext[r]
    tau = np.zeros(nv)
    for i in range(nb - 1, 0, -1):
        tau[5 + i] = _axis_dot_ang(body, i, f[i])
        _wrench_to_parent_add(R_rel[i], body[i, P_TREE:P_TREE + 3], f[i], f[ints[2 + i]])
    for r in range(6):
        tau[r] = f[0, r]
    return tau


@inlined
def _solve_spd6(A, b, out, L, y):
    """Solve A x = b for a 6×6 SPD matrix by Cholesky (loops; L and y are scratch)."""
    for j in range(6):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, 6):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for i in range(6):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(5, -1, -1):
        s = y[i]
        for k in range(i + 1, 6):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@jit
def aba_workspace(nb):
    """Scratch arrays of the articulated-body algorithm, carved from one allocation (reused by rollouts):
    rotations (2, nb, 3, 3), positions (nb, 3), body 6-vectors (5, nb, 6), articulated inertias (nb, 6, 6),
    joint scalars (2, nb), 6×6 scratch (3, 6, 6), 6-vector scratch (3, 6)."""
    n_rot, n_pos, n_vec, n_ia, n_s = 18 * nb, 3 * nb, 30 * nb, 36 * nb, 2 * nb
    buf = np.empty(n_rot + n_pos + n_vec + n_ia + n_s + 108 + 18)
    o1 = n_rot
    o2 = o1 + n_pos
    o3 = o2 + n_vec
    o4 = o3 + n_ia
    o5 = o4 + n_s
    o6 = o5 + 108
    return (buf[0:o1].reshape((2, nb, 3, 3)), buf[o1:o2].reshape((nb, 3)), buf[o2:o3].reshape((5, nb, 6)),
            buf[o3:o4].reshape((nb, 6, 6)), buf[o4:o5].reshape((2, nb)), buf[o5:o6].reshape((3, 6, 6)),
            buf[o6:o6 + 18].reshape((3, 6)))


@jit
def aba_into(body, ints, q, zeta, tau, ws, zeta_dot):
    """Forward dynamics ζ̇ = M⁻¹(τ − C ζ − D ζ − g) by the articulated-body algorithm (Featherstone, RBDA
    Table 7.1) with general body inertias: O(n), no mass matrix. Fluid-relative ζ; result in ``zeta_dot``."""
    rotations, p_w, vectors, IA, scalars, mats, vecs = ws
    R_w, R_rel = rotations[0], rotations[1]
    nu, pA, c, U, a = vectors[0], vectors[1], vectors[2], vectors[3], vectors[4]
    d, u = scalars[0], scalars[1]
    Ia, tmp = mats[0], mats[1]
    pa, v6, w6 = vecs[0], vecs[1], vecs[2]
    nb = ints[0]
    n_strips = ints[1]
    kinematics_into(body, ints, q, R_w, p_w, R_rel)
    body_velocities_into(body, ints, R_rel, zeta, nu)
    for i in range(nb):
        for r in range(6):
            for k in range(6):
                IA[i, r, k] = body[i, INERTIA + 6 * r + k]
        _inertia_times(body, i, nu[i], v6)
        _cross_bias(nu[i], v6, pA[i])
        _external_bias(body, i, n_strips, R_w[i], nu[i], v6, w6)
        for r in range(6):
            pA[i, r] += w6[r]
        if i > 0:
            _twist_cross_screw(nu[i], body, i, zeta[5 + i], c[i])
    for i in range(nb - 1, 0, -1):
        a0, a1, a2 = body[i, AXIS], body[i, AXIS + 1], body[i, AXIS + 2]
        for r in range(6):
            U[i, r] = IA[i, r, 3] * a0 + IA[i, r, 4] * a1 + IA[i, r, 5] * a2
        d[i] = a0 * U[i, 3] + a1 * U[i, 4] + a2 * U[i, 5]
        u[i] = tau[5 + i] - _axis_dot_ang(body, i, pA[i])
        for r in range(6):
            for k in range(6):
                Ia[r, k] = IA[i, r, k] - U[i, r] * U[i, k] / d[i]
        for r in range(6):
            s = pA[i, r] + U[i, r] * u[i] / d[i]
            for k in range(6):
                s += Ia[r, k] * c[i, k]
            pa[r] = s
        lam = ints[2 + i]
        p = body[i, P_TREE:P_TREE + 3]
        _inertia_to_parent_add(R_rel[i], p, Ia, IA[lam], tmp)
        _wrench_to_parent_add(R_rel[i], p, pa, pA[lam])
    for r in range(6):
        v6[r] = tau[r] - pA[0, r]
    _solve_spd6(IA[0], v6, a[0], tmp, w6)
    for r in range(6):
        zeta_dot[r] = a[0, r]
    for i in range(1, nb):
        _twist_to_child(R_rel[i], body[i, P_TREE:P_TREE + 3], a[ints[2 + i]], v6)
        s = u[i]
        for r in range(6):
            v6[r] += c[i, r]
            s -= U[i, r] * v6[r]
        qdd = s / d[i]
        zeta_dot[5 + i] = qdd
        for r in range(3):
            a[i, r] = v6[r]
            a[i, 3 + r] = v6[3 + r] + body[i, AXIS + r] * qdd


@jit
def aba(body, ints, q, zeta, tau):
    """Forward dynamics for fluid-relative ζ (see :func:`aba_into`)."""
    zeta_dot = np.empty(zeta.shape[0])
    aba_into(body, ints, q, zeta, tau, aba_workspace(ints[0]), zeta_dot)
    return zeta_dot


@jit
def assemble_from_jacobians(body, ints, R_w, nu, J, Jd):
    """:func:`dynamics_terms_kernel` from one kinematic pass already done: world rotations R_w, body twists ν and the
    body Jacobians J, J̇ (along the same ζ), so callers that need them too compute them once."""
    nb = ints[0]
    nv = J.shape[1]
    M = np.zeros((nv, nv))
    C = np.zeros((nv, nv))
    D = np.zeros((nv, nv))
    g = np.zeros(nv)
    P = np.empty((nv, 6))
    Q = np.empty((nv, 6))
    R = np.empty((nv, 6))
    Ci = np.zeros((6, 6))
    Di = np.empty((6, 6))
    Mi = np.empty((6, 6))
    Mnu = np.empty(6)
    w = np.empty(6)
    for i in range(nb):
        ncol = 6 + i
        for r in range(6):
            for k in range(6):
                Mi[r, k] = body[i, INERTIA + 6 * r + k]
        _inertia_times(body, i, nu[i], Mnu)
        p0, p1, p2, h0, h1, h2 = Mnu[0], Mnu[1], Mnu[2], Mnu[3], Mnu[4], Mnu[5]
        # C_i = [[0, −S(p)], [−S(p), −S(h)]] (its other entries stay zero)
        Ci[0, 4], Ci[0, 5], Ci[1, 3], Ci[1, 5], Ci[2, 3], Ci[2, 4] = p2, -p1, -p2, p0, p1, -p0
        Ci[3, 1], Ci[3, 2], Ci[4, 0], Ci[4, 2], Ci[5, 0], Ci[5, 1] = p2, -p1, -p2, p0, p1, -p0
        Ci[3, 4], Ci[3, 5], Ci[4, 3], Ci[4, 5], Ci[5, 3], Ci[5, 4] = h2, -h1, -h2, h0, h1, -h0
        link_damping_matrix(body, i, ints[1], nu[i], Di)
        for c in range(ncol):
            for r in range(6):
                sp = 0.0
                sq = 0.0
                sr = 0.0
                for k in range(6):
                    jk = J[i, c, k]
                    sp += Mi[r, k] * jk
                    sq += Mi[r, k] * Jd[i, c, k] + Ci[r, k] * jk
                    sr += Di[r, k] * jk
                P[c, r] = sp
                Q[c, r] = sq
                R[c, r] = sr
        for a in range(ncol):
            for c in range(ncol):
                sc = 0.0
                for k in range(6):
                    sc += J[i, a, k] * Q[c, k]
                C[a, c] += sc
            for c in range(a, ncol):
                sm = 0.0
                for k in range(6):
                    sm += J[i, a, k] * P[c, k]
                M[a, c] += sm
            for c in range(a, ncol):
                sd = 0.0
                for k in range(6):
                    sd += J[i, a, k] * R[c, k]
                D[a, c] += sd
        restoring_wrench(body, i, R_w[i], w)
        for a in range(ncol):
            s = 0.0
            for k in range(6):
                s += J[i, a, k] * w[k]
            g[a] -= s
    for a in range(nv):
        for c in range(a):
            M[a, c] = M[c, a]
            D[a, c] = D[c, a]
    return M, C, D, g


# --------------------------------------------------------------------------------------------------------------
# ocean current: every hydrodynamic term works on the fluid-relative velocity
# --------------------------------------------------------------------------------------------------------------
@jit
def relative_velocity(vc, q, zeta):
    """ζ_r = ζ − [R_bᵀ v_c; 0]: the base velocity relative to a uniform, constant current v_c (inertial)."""
    zr = np.empty(zeta.shape[0])
    _relative_velocity_into(vc, q, zeta, zr)
    return zr


@inlined
def forward_dynamics_into(body, ints, vc, q, zeta, tau, ws, zr, zeta_dot):
    """ζ̇ for absolute ζ. A constant uniform current leaves the fluid frame inertial, so the equations hold in
    ζ_r (Fossen 2021 §10.3 for an irrotational current): ζ̇ = ζ̇_r + d/dt[R_bᵀ v_c; 0] = ζ̇_r − [ω × R_bᵀ v_c; 0].
    (Inlined into the integrators' stages, and without a branch of its own: an inlined function with a branch
    would cost a reference count for each array it is passed, the workspace's seven among them.)"""
    c0, c1, c2 = _relative_velocity_into(vc, q, zeta, zr)
    aba_into(body, ints, q, zr, tau, ws, zeta_dot)
    w0, w1, w2 = zeta[3], zeta[4], zeta[5]
    zeta_dot[0] -= w1 * c2 - w2 * c1
    zeta_dot[1] -= w2 * c0 - w0 * c2
    zeta_dot[2] -= w0 * c1 - w1 * c0


@jit
def _relative_velocity_into(vc, q, zeta, zr):
    """ζ_r = ζ − [R_bᵀ v_c; 0] into ``zr``; returns R_bᵀ v_c (body frame; zeros without current)."""
    for r in range(zeta.shape[0]):
        zr[r] = zeta[r]
    c0 = c1 = c2 = 0.0
    if vc[0] != 0.0 or vc[1] != 0.0 or vc[2] != 0.0:
        R = quat_to_rotation(q[3:7])
        c0 = R[0, 0] * vc[0] + R[1, 0] * vc[1] + R[2, 0] * vc[2]
        c1 = R[0, 1] * vc[0] + R[1, 1] * vc[1] + R[2, 1] * vc[2]
        c2 = R[0, 2] * vc[0] + R[1, 2] * vc[1] + R[2, 2] * vc[2]
        zr[0] -= c0
        zr[1] -= c1
        zr[2] -= c2
    return c0, c1, c2


@jit
def forward_dynamics_kernel(body, ints, vc, q, zeta, tau):
    """ζ̇ for absolute ζ (with the model's current, see :func:`forward_dynamics_into`)."""
    nv = zeta.shape[0]
    buf = np.empty(2 * nv)
    zeta_dot = buf[:nv]
    forward_dynamics_into(body, ints, vc, q, zeta, tau, aba_workspace(ints[0]), buf[nv:], zeta_dot)
    return zeta_dot


@jit
def inverse_dynamics_kernel(body, ints, vc, q, zeta, zeta_dot):
    """τ for absolute ζ, ζ̇: RNEA on ζ_r and ζ̇_r = ζ̇ + [ω × R_bᵀv_c; 0]."""
    zr = relative_velocity(vc, q, zeta)
    zdr = zeta_dot.copy()
    c0, c1, c2 = zeta[0] - zr[0], zeta[1] - zr[1], zeta[2] - zr[2]
    zdr[0] += zeta[4] * c2 - zeta[5] * c1
    zdr[1] += zeta[5] * c0 - zeta[3] * c2
    zdr[2] += zeta[3] * c1 - zeta[4] * c0
    return rnea(body, ints, q, zr, zdr)


@jit
def dynamics_terms_kernel(body, ints, vc, q, zeta):
    """(M, C, D, g) at once at the fluid-relative velocity ζ_r, assembled from the body Jacobians (the controller
    needs all four as matrices).

    M = Σ J_iᵀ M_i J_i;  C = Σ J_iᵀ (M_i J̇_i + C_i(ν_i) J_i) with C_i(ν) = [[0, −S(p)], [−S(p), −S(h)]]
    (Fossen's m2c, (p; h) = M_i ν), which is skew-symmetric, so Ṁ − 2C is skew;  D = Σ J_iᵀ D_i(ν_i) J_i
    (symmetric); g = −Σ J_iᵀ w_restoring,i.
    """
    zr = relative_velocity(vc, q, zeta)
    R_w, p_w, R_rel = forward_kinematics(body, ints, q)
    nu = np.empty((ints[0], 6))
    body_velocities_into(body, ints, R_rel, zr, nu)
    J, Jd = body_jacobians(body, ints, R_rel, zr, True)
    return assemble_from_jacobians(body, ints, R_w, nu, J, Jd)

"""Numba kernels of the multibody dynamics with general 6×6 body inertias (rigid body + added mass).

All kernels take the packed model ``(fm, im)`` of :mod:`uvms.model.vehicle` and work in body frames
(VEHICLE.md §2). Velocities passed here are **fluid-relative** (the public functions subtract the current).
Body ``i ≥ 1`` is moved by joint ``i − 1``: configuration index ``6 + i``, velocity index ``5 + i``; every
ancestor of body ``i`` has a smaller index, so body ``i``'s Jacobian has non-zero columns only below ``6 + i``.

Notation: ``X[i] = Ad_{g_i⁻¹}`` maps a twist of the parent's frame into body ``i``'s frame, ``X[i]ᵀ`` maps a
wrench back. ``Φ_i = [0; axis_i]`` is the joint screw. Small products are written as loops: numba would call
BLAS for ``@`` on 3×3 and 6×6 matrices, which costs more than the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.spatial import jit, quat_to_rotation


@jit
def unpack(fm, im):
    nb, nf = im[0], im[1]
    o = im[3:12]
    R_tree = fm[o[0]:o[0] + 9 * nb].reshape((nb, 3, 3))
    p_tree = fm[o[1]:o[1] + 3 * nb].reshape((nb, 3))
    axis = fm[o[2]:o[2] + 3 * nb].reshape((nb, 3))
    inertia = fm[o[3]:o[3] + 36 * nb].reshape((nb, 6, 6))
    damping = fm[o[4]:o[4] + 36 * nb].reshape((nb, 6, 6))
    drag = fm[o[5]:o[5] + 4 * nb].reshape((nb, 4))
    restoring = fm[o[6]:o[6] + 4 * nb].reshape((nb, 4))
    frame_R = fm[o[7]:o[7] + 9 * nf].reshape((nf, 3, 3))
    frame_p = fm[o[8]:o[8] + 3 * nf].reshape((nf, 3))
    parent = im[im[12]:im[12] + nb]
    frame_body = im[im[13]:im[13] + nf]
    return R_tree, p_tree, axis, inertia, damping, drag, restoring, frame_R, frame_p, parent, frame_body


@jit
def current(fm):
    return fm[fm.shape[0] - 3:]


# --------------------------------------------------------------------------------------------------------------
# small dense helpers (loops, no allocation unless they return)
# --------------------------------------------------------------------------------------------------------------
@jit
def _mat3_mul(A, B, out):
    for r in range(3):
        for c in range(3):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]


@jit
def _ad_inv(R, p, X):
    """X = Ad_{T⁻¹} = [[Rᵀ, −Rᵀ S(p)], [0, Rᵀ]] for T = (R, p)."""
    for r in range(6):
        for c in range(6):
            X[r, c] = 0.0
    for r in range(3):
        for c in range(3):
            X[r, c] = R[c, r]
            X[3 + r, 3 + c] = R[c, r]
    # −Rᵀ S(p): column c of S(p) is p × e_c
    for r in range(3):
        X[r, 3] = -(R[1, r] * p[2] - R[2, r] * p[1])
        X[r, 4] = -(R[2, r] * p[0] - R[0, r] * p[2])
        X[r, 5] = -(R[0, r] * p[1] - R[1, r] * p[0])


@jit
def _mv6(A, x, out):
    for r in range(6):
        s = 0.0
        for c in range(6):
            s += A[r, c] * x[c]
        out[r] = s


@jit
def _mtv6_add(A, x, out):
    """out += Aᵀ x."""
    for c in range(6):
        s = 0.0
        for r in range(6):
            s += A[r, c] * x[r]
        out[c] += s


@jit
def _congruence_add(X, A, out, tmp):
    """out += Xᵀ A X (6×6)."""
    for r in range(6):
        for c in range(6):
            s = 0.0
            for k in range(6):
                s += A[r, k] * X[k, c]
            tmp[r, c] = s
    for r in range(6):
        for c in range(6):
            s = 0.0
            for k in range(6):
                s += X[k, r] * tmp[k, c]
            out[r, c] += s


@jit
def _cross_bias(nu, Mnu, out):
    """out = −ad_νᵀ M ν = [ω × p; v × p + ω × h] with (p; h) = M ν (Kirchhoff, VEHICLE.md §2.2)."""
    v0, v1, v2, w0, w1, w2 = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    p0, p1, p2, h0, h1, h2 = Mnu[0], Mnu[1], Mnu[2], Mnu[3], Mnu[4], Mnu[5]
    out[0] = w1 * p2 - w2 * p1
    out[1] = w2 * p0 - w0 * p2
    out[2] = w0 * p1 - w1 * p0
    out[3] = v1 * p2 - v2 * p1 + w1 * h2 - w2 * h1
    out[4] = v2 * p0 - v0 * p2 + w2 * h0 - w0 * h2
    out[5] = v0 * p1 - v1 * p0 + w0 * h1 - w1 * h0


@jit
def _twist_cross_screw(nu, axis, qd, out):
    """out = ad_ν Φ θ̇ with Φ = [0; axis]: [v × a; ω × a] θ̇."""
    out[0] = (nu[1] * axis[2] - nu[2] * axis[1]) * qd
    out[1] = (nu[2] * axis[0] - nu[0] * axis[2]) * qd
    out[2] = (nu[0] * axis[1] - nu[1] * axis[0]) * qd
    out[3] = (nu[4] * axis[2] - nu[5] * axis[1]) * qd
    out[4] = (nu[5] * axis[0] - nu[3] * axis[2]) * qd
    out[5] = (nu[3] * axis[1] - nu[4] * axis[0]) * qd


# --------------------------------------------------------------------------------------------------------------
# per-link hydrodynamic and hydrostatic wrenches
# --------------------------------------------------------------------------------------------------------------
@jit
def link_damping_matrix(damping, drag, n_strips, nu, out):
    """D_i(ν) of one link (body frame, about its origin): linear damping plus quadratic drag written as a
    symmetric positive semi-definite matrix, D_i(ν) ν = damping force.

    Quadratic part (VEHICLE.md rows 9-11): cross flow Σ_s w_s k_cross |v⊥(x_s)| B_sᵀ B_s over trapezoid strips
    x_s ∈ [0, L] with v⊥(x) = B_s ν = (v + x r, w − x q); surge k_surge |u|; roll k_roll |p|.
    """
    for r in range(6):
        for c in range(6):
            out[r, c] = damping[r, c]
    L, k_cross, k_surge, k_roll = drag[0], drag[1], drag[2], drag[3]
    if k_cross != 0.0:
        h = L / (n_strips - 1)
        for s in range(n_strips):
            x = s * h
            w = h * (0.5 if (s == 0 or s == n_strips - 1) else 1.0)
            vy = nu[1] + x * nu[5]
            vz = nu[2] - x * nu[4]
            k = w * k_cross * math.sqrt(vy * vy + vz * vz)
            # B_y = e1 + x e5, B_z = e2 − x e4
            out[1, 1] += k
            out[1, 5] += k * x
            out[5, 1] += k * x
            out[5, 5] += k * x * x
            out[2, 2] += k
            out[2, 4] -= k * x
            out[4, 2] -= k * x
            out[4, 4] += k * x * x
    out[0, 0] += k_surge * abs(nu[0])
    out[3, 3] += k_roll * abs(nu[3])


@jit
def restoring_wrench(restoring, R_world_body, out):
    """Gravity plus buoyancy on one link, in its frame (VEHICLE.md §2.3):
    w = [(m − ρ∇) g_b; (m r_g − ρ∇ r_b) × g_b] with g_b = R_world_bodyᵀ e_z (unit); ``restoring`` stores the
    products with g."""
    gx, gy, gz = R_world_body[2, 0], R_world_body[2, 1], R_world_body[2, 2]
    out[0] = restoring[0] * gx
    out[1] = restoring[0] * gy
    out[2] = restoring[0] * gz
    rx, ry, rz = restoring[1], restoring[2], restoring[3]
    out[3] = ry * gz - rz * gy
    out[4] = rz * gx - rx * gz
    out[5] = rx * gy - ry * gx


# --------------------------------------------------------------------------------------------------------------
# kinematics
# --------------------------------------------------------------------------------------------------------------
@jit
def _rotation_about_axis_into(axis, angle, R):
    """Rodrigues, written into R."""
    c = math.cos(angle)
    s = math.sin(angle)
    x, y, z = axis[0], axis[1], axis[2]
    C = 1.0 - c
    R[0, 0] = c + x * x * C
    R[0, 1] = x * y * C - z * s
    R[0, 2] = x * z * C + y * s
    R[1, 0] = y * x * C + z * s
    R[1, 1] = c + y * y * C
    R[1, 2] = y * z * C - x * s
    R[2, 0] = z * x * C - y * s
    R[2, 1] = z * y * C + x * s
    R[2, 2] = c + z * z * C


@jit
def forward_kinematics_into(mdl, q, R_w, p_w, X, R_rel, R_joint):
    """World poses (R_w, p_w) of every body and the parent-to-child twist transforms X, written in place."""
    R_tree, p_tree, axis, _, _, _, _, _, _, parent, _ = mdl
    nb = parent.shape[0]
    R_w[0] = quat_to_rotation(q[3:7])
    p_w[0] = q[0:3]
    for r in range(6):
        for c in range(6):
            X[0, r, c] = 1.0 if r == c else 0.0
    for i in range(1, nb):
        lam = parent[i]
        _rotation_about_axis_into(axis[i], q[6 + i], R_joint)
        _mat3_mul(R_tree[i], R_joint, R_rel)
        _mat3_mul(R_w[lam], R_rel, R_w[i])
        for r in range(3):
            p_w[i, r] = p_w[lam, r] + R_w[lam, r, 0] * p_tree[i, 0] + R_w[lam, r, 1] * p_tree[i, 1] \
                + R_w[lam, r, 2] * p_tree[i, 2]
        _ad_inv(R_rel, p_tree[i], X[i])


@jit
def forward_kinematics(mdl, q):
    """Poses of every body in the world (R, p) and the parent-to-child twist transforms X."""
    nb = mdl[9].shape[0]
    R_w = np.empty((nb, 3, 3))
    p_w = np.empty((nb, 3))
    X = np.empty((nb, 6, 6))
    forward_kinematics_into(mdl, q, R_w, p_w, X, np.empty((3, 3)), np.empty((3, 3)))
    return R_w, p_w, X


@jit
def body_velocities(mdl, X, zeta):
    """ν_i = X_i ν_λ + Φ_i θ̇_i (body twists in body frames)."""
    _, _, axis, _, _, _, _, _, _, parent, _ = mdl
    nb = parent.shape[0]
    nu = np.empty((nb, 6))
    nu[0] = zeta[0:6]
    for i in range(1, nb):
        _mv6(X[i], nu[parent[i]], nu[i])
        for r in range(3):
            nu[i, 3 + r] += axis[i, r] * zeta[5 + i]
    return nu


@jit
def body_jacobians(mdl, X, zeta, with_derivative):
    """Body Jacobians J_i (ν_i = J_i ζ) and, if asked, their time derivatives along ζ:
    J_i = X_i J_λ + Φ_i e_i and J̇_i = X_i J̇_λ − ad_{Φ_i θ̇_i} X_i J_λ (Ẋ_i = −ad_{Φ_i θ̇_i} X_i)."""
    _, _, axis, _, _, _, _, _, _, parent, _ = mdl
    nb = parent.shape[0]
    nv = zeta.shape[0]
    J = np.zeros((nb, 6, nv))
    Jd = np.zeros((nb, 6, nv))
    for r in range(6):
        J[0, r, r] = 1.0
    XJ = np.empty((6, nv))
    for i in range(1, nb):
        lam = parent[i]
        ncol = 5 + i
        for r in range(6):
            for c in range(ncol):
                s = 0.0
                for k in range(6):
                    s += X[i, r, k] * J[lam, k, c]
                XJ[r, c] = s
                J[i, r, c] = s
                if with_derivative:
                    sd = 0.0
                    for k in range(6):
                        sd += X[i, r, k] * Jd[lam, k, c]
                    Jd[i, r, c] = sd
        for r in range(3):
            J[i, 3 + r, ncol] = axis[i, r]
        if with_derivative:
            qd = zeta[5 + i]
            a0, a1, a2 = axis[i, 0] * qd, axis[i, 1] * qd, axis[i, 2] * qd
            # −ad_{[0; a]} Y = −[S(a) Y_lin; S(a) Y_ang]
            for c in range(ncol):
                for b in range(2):
                    y0, y1, y2 = XJ[3 * b, c], XJ[3 * b + 1, c], XJ[3 * b + 2, c]
                    Jd[i, 3 * b, c] -= a1 * y2 - a2 * y1
                    Jd[i, 3 * b + 1, c] -= a2 * y0 - a0 * y2
                    Jd[i, 3 * b + 2, c] -= a0 * y1 - a1 * y0
    return J, Jd


@jit
def frame_transform(mdl, R_w, p_w, frame):
    """World pose (R, p) of a frame: body pose composed with the frame's mount."""
    _, _, _, _, _, _, _, frame_R, frame_p, _, frame_body = mdl
    b = frame_body[frame]
    R = np.empty((3, 3))
    _mat3_mul(R_w[b], frame_R[frame], R)
    p = np.empty(3)
    for r in range(3):
        p[r] = p_w[b, r] + R_w[b, r, 0] * frame_p[frame, 0] + R_w[b, r, 1] * frame_p[frame, 1] \
            + R_w[b, r, 2] * frame_p[frame, 2]
    return R, p


@jit
def frame_jacobian_kernel(fm, im, q, frame):
    """Body Jacobian (6 × nv) of a frame: its twist in its own coordinates, ν_f = Ad_{T_bf⁻¹} J_b ζ."""
    mdl = unpack(fm, im)
    _, _, _, _, _, _, _, frame_R, frame_p, _, frame_body = mdl
    nv = q.shape[0] - 1
    R_w, p_w, X = forward_kinematics(mdl, q)
    J, _ = body_jacobians(mdl, X, np.zeros(nv), False)
    Xf = np.empty((6, 6))
    _ad_inv(frame_R[frame], frame_p[frame], Xf)
    b = frame_body[frame]
    out = np.zeros((6, nv))
    for r in range(6):
        for c in range(nv):
            s = 0.0
            for k in range(6):
                s += Xf[r, k] * J[b, k, c]
            out[r, c] = s
    return out


# --------------------------------------------------------------------------------------------------------------
# dynamics
# --------------------------------------------------------------------------------------------------------------
@jit
def _external_bias(damping, drag, restoring, n_strips, R_w, nu, D_tmp, w_tmp, out):
    """out = D_i(ν_i) ν_i − w_restoring,i: the hydrodynamic-damping and hydrostatic part of body i's bias
    (arguments are body i's rows)."""
    link_damping_matrix(damping, drag, n_strips, nu, D_tmp)
    _mv6(D_tmp, nu, out)
    restoring_wrench(restoring, R_w, w_tmp)
    for r in range(6):
        out[r] -= w_tmp[r]


@jit
def rnea(fm, im, q, zeta, zeta_dot):
    """Inverse dynamics τ = M ζ̇ + C ζ + D ζ + g (recursive Newton-Euler with general body inertias)."""
    mdl = unpack(fm, im)
    _, _, axis, inertia, damping, drag, restoring, _, _, parent, _ = mdl
    nb = im[0]
    nv = zeta.shape[0]
    R_w, p_w, X = forward_kinematics(mdl, q)
    nu = body_velocities(mdl, X, zeta)
    a = np.empty((nb, 6))
    f = np.empty((nb, 6))
    tmp6 = np.empty(6)
    Mnu = np.empty(6)
    ext = np.empty(6)
    D_tmp = np.empty((6, 6))
    a[0] = zeta_dot[0:6]
    for i in range(nb):
        if i > 0:
            _mv6(X[i], a[parent[i]], a[i])
            _twist_cross_screw(nu[i], axis[i], zeta[5 + i], tmp6)
            for r in range(3):
                a[i, r] += tmp6[r]
                a[i, 3 + r] += tmp6[3 + r] + axis[i, r] * zeta_dot[5 + i]
        _mv6(inertia[i], a[i], f[i])
        _mv6(inertia[i], nu[i], Mnu)
        _cross_bias(nu[i], Mnu, tmp6)
        _external_bias(damping[i], drag[i], restoring[i], im[2], R_w[i], nu[i], D_tmp, Mnu, ext)
        for r in range(6):
            f[i, r] += tmp6[r] + ext[r]
    tau = np.zeros(nv)
    for i in range(nb - 1, 0, -1):
        tau[5 + i] = axis[i, 0] * f[i, 3] + axis[i, 1] * f[i, 4] + axis[i, 2] * f[i, 5]
        _mtv6_add(X[i], f[i], f[parent[i]])
    tau[0:6] = f[0]
    return tau


@jit
def crba(fm, im, q):
    """Mass matrix M(θ) by the composite-rigid-body algorithm with general 6×6 inertias (added mass inside)."""
    mdl = unpack(fm, im)
    _, _, axis, inertia, damping, drag, restoring, _, _, parent, _ = mdl
    nb = im[0]
    nv = 5 + nb
    _, _, X = forward_kinematics(mdl, q)
    Ic = inertia.copy()
    tmp = np.empty((6, 6))
    for i in range(nb - 1, 0, -1):
        _congruence_add(X[i], Ic[i], Ic[parent[i]], tmp)
    M = np.zeros((nv, nv))
    F = np.empty(6)
    G = np.empty(6)
    for i in range(nb - 1, 0, -1):
        di = 5 + i
        # F = Ic_i Φ_i
        for r in range(6):
            F[r] = Ic[i, r, 3] * axis[i, 0] + Ic[i, r, 4] * axis[i, 1] + Ic[i, r, 5] * axis[i, 2]
        M[di, di] = axis[i, 0] * F[3] + axis[i, 1] * F[4] + axis[i, 2] * F[5]
        j = i
        while parent[j] > 0:
            for r in range(6):
                G[r] = 0.0
            _mtv6_add(X[j], F, G)
            F[:] = G
            j = parent[j]
            dj = 5 + j
            M[di, dj] = axis[j, 0] * F[3] + axis[j, 1] * F[4] + axis[j, 2] * F[5]
            M[dj, di] = M[di, dj]
        for r in range(6):
            G[r] = 0.0
        _mtv6_add(X[j], F, G)
        for r in range(6):
            M[r, di] = G[r]
            M[di, r] = G[r]
    for r in range(6):
        for c in range(6):
            M[r, c] = Ic[0, r, c]
    return M


@jit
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
    """Scratch arrays of the articulated-body algorithm, allocated once per rollout."""
    return (np.empty((nb, 3, 3)), np.empty((nb, 3)), np.empty((nb, 6, 6)), np.empty((nb, 6)),
            np.empty((nb, 6, 6)), np.empty((nb, 6)), np.empty((nb, 6)), np.empty((nb, 6)), np.empty(nb),
            np.empty(nb), np.empty((nb, 6)), np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6)),
            np.empty(6), np.empty(6), np.empty(6), np.empty((3, 3)), np.empty((3, 3)))


@jit
def aba_into(mdl, n_strips, q, zeta, tau, ws, zeta_dot):
    """Forward dynamics ζ̇ = M⁻¹(τ − C ζ − D ζ − g) by the articulated-body algorithm (Featherstone, RBDA
    Table 7.1) with general body inertias: O(n), no mass matrix. Fluid-relative ζ; result in ``zeta_dot``."""
    _, _, axis, inertia, damping, drag, restoring, _, _, parent, _ = mdl
    R_w, p_w, X, nu, IA, pA, c, U, d, u, a, Ia, tmp, D_tmp, pa, v6, w6, R_rel, R_joint = ws
    nb = parent.shape[0]
    forward_kinematics_into(mdl, q, R_w, p_w, X, R_rel, R_joint)
    for r in range(6):
        nu[0, r] = zeta[r]
    for i in range(1, nb):
        _mv6(X[i], nu[parent[i]], nu[i])
        for r in range(3):
            nu[i, 3 + r] += axis[i, r] * zeta[5 + i]
    for i in range(nb):
        for r in range(6):
            for k in range(6):
                IA[i, r, k] = inertia[i, r, k]
        _mv6(inertia[i], nu[i], v6)
        _cross_bias(nu[i], v6, pA[i])
        _external_bias(damping[i], drag[i], restoring[i], n_strips, R_w[i], nu[i], D_tmp, v6, w6)
        for r in range(6):
            pA[i, r] += w6[r]
        if i > 0:
            _twist_cross_screw(nu[i], axis[i], zeta[5 + i], c[i])
    for i in range(nb - 1, 0, -1):
        for r in range(6):
            U[i, r] = IA[i, r, 3] * axis[i, 0] + IA[i, r, 4] * axis[i, 1] + IA[i, r, 5] * axis[i, 2]
        d[i] = axis[i, 0] * U[i, 3] + axis[i, 1] * U[i, 4] + axis[i, 2] * U[i, 5]
        u[i] = tau[5 + i] - (axis[i, 0] * pA[i, 3] + axis[i, 1] * pA[i, 4] + axis[i, 2] * pA[i, 5])
        for r in range(6):
            for k in range(6):
                Ia[r, k] = IA[i, r, k] - U[i, r] * U[i, k] / d[i]
        _mv6(Ia, c[i], pa)
        for r in range(6):
            pa[r] += pA[i, r] + U[i, r] * u[i] / d[i]
        lam = parent[i]
        _congruence_add(X[i], Ia, IA[lam], tmp)
        _mtv6_add(X[i], pa, pA[lam])
    for r in range(6):
        v6[r] = tau[r] - pA[0, r]
    _solve_spd6(IA[0], v6, a[0], tmp, w6)
    for r in range(6):
        zeta_dot[r] = a[0, r]
    for i in range(1, nb):
        _mv6(X[i], a[parent[i]], v6)
        s = u[i]
        for r in range(6):
            v6[r] += c[i, r]
            s -= U[i, r] * v6[r]
        qdd = s / d[i]
        zeta_dot[5 + i] = qdd
        for r in range(3):
            a[i, r] = v6[r]
            a[i, 3 + r] = v6[3 + r] + axis[i, r] * qdd


@jit
def aba(fm, im, q, zeta, tau):
    """Forward dynamics for fluid-relative ζ (see :func:`aba_into`)."""
    mdl = unpack(fm, im)
    zeta_dot = np.empty(zeta.shape[0])
    aba_into(mdl, im[2], q, zeta, tau, aba_workspace(im[0]), zeta_dot)
    return zeta_dot


@jit
def dynamics_terms(fm, im, q, zeta):
    """M, C, D and g at once, assembled from the body Jacobians (the controller needs all four as matrices).

    M = Σ J_iᵀ M_i J_i;  C = Σ J_iᵀ (M_i J̇_i + C_i(ν_i) J_i) with C_i(ν) = [[0, −S(p)], [−S(p), −S(h)]]
    (Fossen's m2c, (p; h) = M_i ν), which is skew-symmetric, so Ṁ − 2C is skew;  D = Σ J_iᵀ D_i(ν_i) J_i;
    g = −Σ J_iᵀ w_restoring,i.
    """
    mdl = unpack(fm, im)
    _, _, _, inertia, damping, drag, restoring, _, _, _, _ = mdl
    nb = im[0]
    nv = zeta.shape[0]
    R_w, p_w, X = forward_kinematics(mdl, q)
    nu = body_velocities(mdl, X, zeta)
    J, Jd = body_jacobians(mdl, X, zeta, True)
    M = np.zeros((nv, nv))
    C = np.zeros((nv, nv))
    D = np.zeros((nv, nv))
    g = np.zeros(nv)
    P = np.empty((6, nv))
    Q = np.empty((6, nv))
    R = np.empty((6, nv))
    Ci = np.zeros((6, 6))
    Di = np.empty((6, 6))
    Mnu = np.empty(6)
    w = np.empty(6)
    for i in range(nb):
        ncol = 6 + i
        Mi = inertia[i]
        _mv6(Mi, nu[i], Mnu)
        p0, p1, p2, h0, h1, h2 = Mnu[0], Mnu[1], Mnu[2], Mnu[3], Mnu[4], Mnu[5]
        # C_i = [[0, −S(p)], [−S(p), −S(h)]]
        Ci[0, 4], Ci[0, 5], Ci[1, 3], Ci[1, 5], Ci[2, 3], Ci[2, 4] = p2, -p1, -p2, p0, p1, -p0
        Ci[3, 1], Ci[3, 2], Ci[4, 0], Ci[4, 2], Ci[5, 0], Ci[5, 1] = p2, -p1, -p2, p0, p1, -p0
        Ci[3, 4], Ci[3, 5], Ci[4, 3], Ci[4, 5], Ci[5, 3], Ci[5, 4] = h2, -h1, -h2, h0, h1, -h0
        link_damping_matrix(damping[i], drag[i], im[2], nu[i], Di)
        for r in range(6):
            for c in range(ncol):
                sp = 0.0
                sq = 0.0
                sr = 0.0
                for k in range(6):
                    jkc = J[i, k, c]
                    sp += Mi[r, k] * jkc
                    sq += Mi[r, k] * Jd[i, k, c] + Ci[r, k] * jkc
                    sr += Di[r, k] * jkc
                P[r, c] = sp
                Q[r, c] = sq
                R[r, c] = sr
        for a in range(ncol):
            for c in range(ncol):
                sm = 0.0
                sc = 0.0
                sd = 0.0
                for k in range(6):
                    jka = J[i, k, a]
                    sm += jka * P[k, c]
                    sc += jka * Q[k, c]
                    sd += jka * R[k, c]
                M[a, c] += sm
                C[a, c] += sc
                D[a, c] += sd
        restoring_wrench(restoring[i], R_w[i], w)
        for a in range(ncol):
            s = 0.0
            for k in range(6):
                s += J[i, k, a] * w[k]
            g[a] -= s
    return M, C, D, g


# --------------------------------------------------------------------------------------------------------------
# ocean current: every hydrodynamic term works on the fluid-relative velocity
# --------------------------------------------------------------------------------------------------------------
@jit
def relative_velocity(fm, q, zeta):
    """ζ_r = ζ − [R_bᵀ v_c; 0]: the base velocity relative to a uniform, constant current v_c (inertial)."""
    vc = current(fm)
    zr = zeta.copy()
    if vc[0] != 0.0 or vc[1] != 0.0 or vc[2] != 0.0:
        R = quat_to_rotation(q[3:7])
        for r in range(3):
            zr[r] -= R[0, r] * vc[0] + R[1, r] * vc[1] + R[2, r] * vc[2]
    return zr


@jit
def forward_dynamics_into(mdl, n_strips, vc, q, zeta, tau, ws, zr, zeta_dot):
    """ζ̇ for absolute ζ. A constant uniform current leaves the fluid frame inertial, so the equations hold in
    ζ_r (Fossen 2021 §10.3 for an irrotational current): ζ̇ = ζ̇_r + d/dt[R_bᵀ v_c; 0] = ζ̇_r − [ω × R_bᵀ v_c; 0]."""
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
    aba_into(mdl, n_strips, q, zr, tau, ws, zeta_dot)
    w0, w1, w2 = zeta[3], zeta[4], zeta[5]
    zeta_dot[0] -= w1 * c2 - w2 * c1
    zeta_dot[1] -= w2 * c0 - w0 * c2
    zeta_dot[2] -= w0 * c1 - w1 * c0


@jit
def forward_dynamics_kernel(fm, im, q, zeta, tau):
    """ζ̇ for absolute ζ (with the model's current, see :func:`forward_dynamics_into`)."""
    nv = zeta.shape[0]
    zeta_dot = np.empty(nv)
    forward_dynamics_into(unpack(fm, im), im[2], current(fm), q, zeta, tau, aba_workspace(im[0]), np.empty(nv),
                          zeta_dot)
    return zeta_dot


@jit
def link_poses_kernel(fm, im, q):
    R_w, p_w, _ = forward_kinematics(unpack(fm, im), q)
    return R_w, p_w


@jit
def frame_pose_kernel(fm, im, q, frame):
    mdl = unpack(fm, im)
    R_w, p_w, _ = forward_kinematics(mdl, q)
    return frame_transform(mdl, R_w, p_w, frame)


@jit
def body_velocities_kernel(fm, im, q, zeta):
    mdl = unpack(fm, im)
    _, _, X = forward_kinematics(mdl, q)
    return body_velocities(mdl, X, zeta)


@jit
def frame_jacobian_and_derivative_kernel(fm, im, q, zeta, frame):
    """(J_f, J̇_f ζ) of a frame: J_f = X_f J_b and J̇_f = X_f J̇_b (the mount is fixed on body b)."""
    mdl = unpack(fm, im)
    _, _, _, _, _, _, _, frame_R, frame_p, _, frame_body = mdl
    nv = zeta.shape[0]
    _, _, X = forward_kinematics(mdl, q)
    J, Jd = body_jacobians(mdl, X, zeta, True)
    Xf = np.empty((6, 6))
    _ad_inv(frame_R[frame], frame_p[frame], Xf)
    b = frame_body[frame]
    Jf = np.zeros((6, nv))
    Jdz = np.zeros(6)
    for r in range(6):
        for c in range(nv):
            s = 0.0
            sd = 0.0
            for k in range(6):
                s += Xf[r, k] * J[b, k, c]
                sd += Xf[r, k] * Jd[b, k, c]
            Jf[r, c] = s
            Jdz[r] += sd * zeta[c]
    return Jf, Jdz

"""Signed distances between vehicle shapes and environment shapes, with witness points, normals, Jacobian rows
and J̇ζ, compiled.

For a vehicle shape on body b and a static environment shape, the narrow phase (:mod:`uvms.geometry.narrow`)
gives the signed distance d = ρ − r_v − r_e of the inflated cores, the unit normal n (from the environment towards
the vehicle), the core witnesses x_v, x_e (x_v − x_e = ρ n) and the surface witnesses w_v = x_v − r_v n,
w_e = x_e + r_e n (w_v − w_e = d n).

**Jacobian.** d is the minimum of ρ(t, s) = ‖x_v(t, s_v) − x_e(s_e)‖ (or its signed form for a face or two
crossing lines) over the witnesses' parameters s. At the minimum ∂ρ/∂s = 0 (or s is clamped), so (envelope
theorem) only the motion of the material point of body b at x_v counts, and the environment is fixed:

    ḋ = nᵀ(ẋ_v − 0) = nᵀ v_b(x_v),   v_b(x) = ṗ_b + ω_b × (x − p_b),   so J = nᵀ J_p(b; x_v),

with J_p the world-frame linear Jacobian of that material point (:func:`point_normal_jacobian`, the one
point-on-body Jacobian every pair uses): n·R_0 e_c for the base's linear velocity, (R_0 e_c)·((x − p_0) × n) for
its angular velocity, â_i·((x − p_i) × n) for a joint i between the base and body b (â_i its world axis).
ν = J ζ with the same ζ as every task (base twist in the base frame, joint rates).

**J̇ζ** (the part of d̈ = J ζ̇ + J̇ζ that does not depend on ζ̇). With Δ(t, s) = x_v − x_e and the free (interior)
parameters s stacked, E = ∂Δ/∂s (unit directions, +e on the vehicle, −e on the environment), the implicit function
theorem on ∂ρ/∂s = 0 gives d̈ = ρ_tt − ρ_tsᵀ ρ_ss⁻¹ ρ_st; written out (:func:`feature_pair_jdot_zeta`):

    J̇ζ = nᵀa + ‖r‖²/ρ + yᵀK y − 2 Wᵀy − ρ Wᵀ M⁻¹ W,

    v = Δ_t = v_b(x_v),  a = the acceleration of that material point at ζ̇ = 0,
    M = EᵀE + ρ K (K = diag nᵀ∂²Δ/∂s², non-zero only on a funnel's hoop circle),  g = Eᵀv,  y = M⁻¹ g,
    W_i = nᵀ(ω_b × e_i) for a vehicle direction (it turns with the body), 0 for an environment one,
    r = (I − nnᵀ) v − E y   (the part of the tangential velocity that the sliding witnesses cannot follow).

Cases: two points (spheres, a capsule's end): E empty, J̇ζ = nᵀa + ‖(I − nnᵀ)v‖²/ρ. Point–line: the term
(eᵀv)² leaves ‖r‖². Point–face, point–plane, two crossing lines: E spans the tangent plane, r = 0, and the formula
holds through ρ = 0 into penetration. A direction that depends on the others (a segment parallel to a face) has a
non-unique witness; it is dropped (a zero pivot of M) and the witness moves with the body. Where the closest
features change (a capsule's witness reaching its end, a box's vertex becoming an edge) d stays continuous and
C¹ for smooth contact, but J̇ζ jumps: a controller sees a step in the curvature term, as with any task whose
active constraint switches; set-based tasks tolerate it because their activation looks at σ and σ̇, which stay
continuous.

**Broad phase.** Each pair's bounding spheres (about the shape frames' origins, radius SHAPE_BOUND; a plane's
signed height instead) give a lower bound of d; a pair whose bound exceeds the margin is skipped. Every pair with
d > margin reads d = +inf, NaN witnesses and normal, a zero Jacobian row and J̇ζ = 0, whether the broad or the narrow
phase rejected it, so the result does not depend on how loose the bounding spheres are.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.dynamics.kernels import kinematics_into
from uvms.geometry.narrow import (
    CONTACT_WIDTH,
    COUNT_E,
    COUNT_V,
    DIRS_E,
    DIRS_V,
    KAPPA_E,
    KAPPA_V,
    RHO,
    X_E,
    X_V,
    core_contact,
)
from uvms.geometry.narrow import N as NORMAL
from uvms.geometry.vec3 import add, cross, dot, norm, sub
from uvms.model.layout import (
    AXIS,
    KIND_PLANE,
    SHAPE_BODY,
    SHAPE_BOUND,
    SHAPE_KIND,
    SHAPE_P,
    SHAPE_PARAMS,
    SHAPE_R,
)
from uvms.spatial import jit

# world-frame motion of a body, one row per body (see world_motion_into)
OMEGA, P_DOT, ALPHA, P_DDOT, AXIS_WORLD = 0, 3, 6, 9, 12
MOTION_WIDTH = 15
PIVOT = 1e-10  # a pivot of M below PIVOT · M_jj drops that direction (its witness is not unique)


# --------------------------------------------------------------------------------------------------------------
# kinematics of material points
# --------------------------------------------------------------------------------------------------------------
@jit
def _vec(a, at):
    return (a[at], a[at + 1], a[at + 2])


@jit
def _put(a, at, x):
    a[at], a[at + 1], a[at + 2] = x[0], x[1], x[2]


@jit
def world_motion_into(body, ints, R_w, p_w, zeta, motion):
    """World-frame velocities and ζ̇ = 0 accelerations of every body, in place (rows of MOTION_WIDTH):

    base:   ω_0 = R_0 ω,  ṗ_0 = R_0 v,  α_0 = 0,  p̈_0 = ω_0 × ṗ_0   (v, ω fixed in the base frame);
    body i (parent λ, d = p_i − p_λ, â_i = R_i axis_i, θ̇ = ζ_{5+i}):
            ω_i = ω_λ + â_i θ̇,  ṗ_i = ṗ_λ + ω_λ × d,  α_i = α_λ + (ω_λ × â_i) θ̇,
            p̈_i = p̈_λ + α_λ × d + ω_λ × (ω_λ × d).
    """
    R0 = R_w[0]
    w = (R0[0, 0] * zeta[3] + R0[0, 1] * zeta[4] + R0[0, 2] * zeta[5],
         R0[1, 0] * zeta[3] + R0[1, 1] * zeta[4] + R0[1, 2] * zeta[5],
         R0[2, 0] * zeta[3] + R0[2, 1] * zeta[4] + R0[2, 2] * zeta[5])
    v = (R0[0, 0] * zeta[0] + R0[0, 1] * zeta[1] + R0[0, 2] * zeta[2],
         R0[1, 0] * zeta[0] + R0[1, 1] * zeta[1] + R0[1, 2] * zeta[2],
         R0[2, 0] * zeta[0] + R0[2, 1] * zeta[1] + R0[2, 2] * zeta[2])
    _put(motion[0], OMEGA, w)
    _put(motion[0], P_DOT, v)
    _put(motion[0], ALPHA, (0.0, 0.0, 0.0))
    _put(motion[0], P_DDOT, cross(w, v))
    _put(motion[0], AXIS_WORLD, (0.0, 0.0, 0.0))
    for i in range(1, ints[0]):
        lam = ints[2 + i]
        Ri = R_w[i]
        ax, ay, az = body[i, AXIS], body[i, AXIS + 1], body[i, AXIS + 2]
        a_hat = (Ri[0, 0] * ax + Ri[0, 1] * ay + Ri[0, 2] * az,
                 Ri[1, 0] * ax + Ri[1, 1] * ay + Ri[1, 2] * az,
                 Ri[2, 0] * ax + Ri[2, 1] * ay + Ri[2, 2] * az)
        qd = zeta[5 + i]
        d = (p_w[i, 0] - p_w[lam, 0], p_w[i, 1] - p_w[lam, 1], p_w[i, 2] - p_w[lam, 2])
        w_l = _vec(motion[lam], OMEGA)
        al_l = _vec(motion[lam], ALPHA)
        w_d = cross(w_l, d)
        _put(motion[i], OMEGA, (w_l[0] + a_hat[0] * qd, w_l[1] + a_hat[1] * qd, w_l[2] + a_hat[2] * qd))
        _put(motion[i], P_DOT, add(_vec(motion[lam], P_DOT), w_d))
        wa = cross(w_l, a_hat)
        _put(motion[i], ALPHA, (al_l[0] + wa[0] * qd, al_l[1] + wa[1] * qd, al_l[2] + wa[2] * qd))
        _put(motion[i], P_DDOT, add(add(_vec(motion[lam], P_DDOT), cross(al_l, d)), cross(w_l, w_d)))
        _put(motion[i], AXIS_WORLD, a_hat)


@jit
def point_normal_jacobian(ints, R_w, p_w, motion, b, x, n, J):
    """The row J (nv, filled in place) with nᵀẋ = J ζ for the material point of body b at world position x, and
    that point's velocity v = ṗ_b + ω_b × (x − p_b), ω_b, and nᵀa with a = p̈_b + α_b × r + ω_b × (ω_b × r),
    r = x − p_b, its acceleration at ζ̇ = 0. Columns: n·R_0 e_c (base linear), (R_0 e_c)·((x − p_0) × n) (base
    angular), â_i·((x − p_i) × n) for every joint between the base and body b, 0 elsewhere."""
    for c in range(J.shape[0]):
        J[c] = 0.0
    R0 = R_w[0]
    m = cross((x[0] - p_w[0, 0], x[1] - p_w[0, 1], x[2] - p_w[0, 2]), n)
    for c in range(3):
        J[c] = n[0] * R0[0, c] + n[1] * R0[1, c] + n[2] * R0[2, c]
        J[3 + c] = m[0] * R0[0, c] + m[1] * R0[1, c] + m[2] * R0[2, c]
    i = b
    while i > 0:
        J[5 + i] = dot(_vec(motion[i], AXIS_WORLD),
                       cross((x[0] - p_w[i, 0], x[1] - p_w[i, 1], x[2] - p_w[i, 2]), n))
        i = ints[2 + i]
    r = (x[0] - p_w[b, 0], x[1] - p_w[b, 1], x[2] - p_w[b, 2])
    w = _vec(motion[b], OMEGA)
    wr = cross(w, r)
    v = add(_vec(motion[b], P_DOT), wr)
    a = add(add(_vec(motion[b], P_DDOT), cross(_vec(motion[b], ALPHA), r)), cross(w, wr))
    return v, w, dot(n, a)


# --------------------------------------------------------------------------------------------------------------
# the curvature part of J̇ζ, one formula for every feature pair
# --------------------------------------------------------------------------------------------------------------
@jit
def _ldl_factor(M, k, L, D):
    """M = L D Lᵀ for a symmetric positive semi-definite k×k M; a pivot below PIVOT·M_jj drops direction j
    (D_j = 0 and column j of L zero): the factor of M on the independent directions."""
    for j in range(k):
        d = M[j, j]
        for m in range(j):
            d -= L[j, m] * L[j, m] * D[m]
        if d <= PIVOT * abs(M[j, j]) or d <= 0.0:
            D[j] = 0.0
            for i in range(j + 1, k):
                L[i, j] = 0.0
            continue
        D[j] = d
        for i in range(j + 1, k):
            s = M[i, j]
            for m in range(j):
                s -= L[i, m] * L[j, m] * D[m]
            L[i, j] = s / d


@jit
def _ldl_solve(L, D, k, b, x):
    """x = M⁺b from :func:`_ldl_factor` (x_j = 0 and equation j ignored for a dropped direction)."""
    for j in range(k):  # L u = b
        s = b[j]
        for m in range(j):
            s -= L[j, m] * x[m]
        x[j] = s if D[j] > 0.0 else 0.0
    for j in range(k - 1, -1, -1):  # D Lᵀ x = u
        if D[j] > 0.0:
            s = x[j] / D[j]
            for i in range(j + 1, k):
                s -= L[i, j] * x[i]
            x[j] = s
        else:
            x[j] = 0.0


@jit
def feature_pair_jdot_zeta(c, v, w, n_a, scratch):
    """J̇ζ of a contact record c (see the module docstring):
    nᵀa + ‖r‖²/ρ + yᵀKy − 2Wᵀy − ρWᵀM⁻¹W with M = EᵀE + ρK, y = M⁻¹Eᵀv, r = (I − nnᵀ)v − Ey.

    ``v`` and ``w`` are the velocity of the vehicle's material point at x_v and its body's angular velocity
    (world), ``n_a`` = nᵀa; ``scratch`` is a (4, 17) work array."""
    rho = c[RHO]
    n = (c[NORMAL], c[NORMAL + 1], c[NORMAL + 2])
    E, M, L = scratch[:, 0:3], scratch[:, 3:7], scratch[:, 7:11]
    W, kappa, g, D, y, z = scratch[:, 11], scratch[:, 12], scratch[:, 13], scratch[:, 14], scratch[:, 15], \
        scratch[:, 16]
    count_v = int(c[COUNT_V])
    k = count_v + int(c[COUNT_E])
    turning = False
    for i in range(k):
        on_vehicle = i < count_v
        at = DIRS_V + 3 * i if on_vehicle else DIRS_E + 3 * (i - count_v)
        sign = 1.0 if on_vehicle else -1.0  # ∂Δ/∂s: +e on the vehicle, −e on the environment (Δ = x_v − x_e)
        e = (sign * c[at], sign * c[at + 1], sign * c[at + 2])
        _put(E[i], 0, e)
        W[i] = dot(n, cross(w, e)) if on_vehicle else 0.0
        turning = turning or W[i] != 0.0
        kappa[i] = c[KAPPA_V + i] if on_vehicle else c[KAPPA_E + i - count_v]
        g[i] = dot(e, v)
    for i in range(k):
        for j in range(k):
            M[i, j] = E[i, 0] * E[j, 0] + E[i, 1] * E[j, 1] + E[i, 2] * E[j, 2] + (rho * kappa[i] if i == j else 0.0)
    _ldl_factor(M, k, L, D)
    _ldl_solve(L, D, k, g, y)
    nv = dot(n, v)
    r0, r1, r2 = v[0] - n[0] * nv, v[1] - n[1] * nv, v[2] - n[2] * nv
    out = n_a
    for i in range(k):
        r0 -= E[i, 0] * y[i]
        r1 -= E[i, 1] * y[i]
        r2 -= E[i, 2] * y[i]
        out += kappa[i] * y[i] * y[i] - 2.0 * W[i] * y[i]
    rr = r0 * r0 + r1 * r1 + r2 * r2
    if rho != 0.0 and rr > 1e-24 * dot(v, v):  # else r vanishes: E spans the tangent plane (to rounding)
        out += rr / rho
    if turning:
        _ldl_solve(L, D, k, W, z)
        for i in range(k):
            out -= rho * W[i] * z[i]
    return out


# --------------------------------------------------------------------------------------------------------------
# all pairs of two shape lists
# --------------------------------------------------------------------------------------------------------------
@jit
def _shape_pose(row, R_w, p_w):
    """World pose of a packed shape: origin p and axes (the columns of R_world_shape) as tuples."""
    b = int(row[SHAPE_BODY])
    R = row[SHAPE_R:SHAPE_R + 9]
    P = row[SHAPE_P:SHAPE_P + 3]
    if b < 0:
        p = (P[0], P[1], P[2])
        axes = ((R[0], R[3], R[6]), (R[1], R[4], R[7]), (R[2], R[5], R[8]))
        return p, axes
    Rb = R_w[b]
    p = (p_w[b, 0] + Rb[0, 0] * P[0] + Rb[0, 1] * P[1] + Rb[0, 2] * P[2],
         p_w[b, 1] + Rb[1, 0] * P[0] + Rb[1, 1] * P[1] + Rb[1, 2] * P[2],
         p_w[b, 2] + Rb[2, 0] * P[0] + Rb[2, 1] * P[1] + Rb[2, 2] * P[2])
    a0 = (Rb[0, 0] * R[0] + Rb[0, 1] * R[3] + Rb[0, 2] * R[6], Rb[1, 0] * R[0] + Rb[1, 1] * R[3] + Rb[1, 2] * R[6],
          Rb[2, 0] * R[0] + Rb[2, 1] * R[3] + Rb[2, 2] * R[6])
    a1 = (Rb[0, 0] * R[1] + Rb[0, 1] * R[4] + Rb[0, 2] * R[7], Rb[1, 0] * R[1] + Rb[1, 1] * R[4] + Rb[1, 2] * R[7],
          Rb[2, 0] * R[1] + Rb[2, 1] * R[4] + Rb[2, 2] * R[7])
    a2 = (Rb[0, 0] * R[2] + Rb[0, 1] * R[5] + Rb[0, 2] * R[8], Rb[1, 0] * R[2] + Rb[1, 1] * R[5] + Rb[1, 2] * R[8],
          Rb[2, 0] * R[2] + Rb[2, 1] * R[5] + Rb[2, 2] * R[8])
    return p, (a0, a1, a2)


@jit
def _lower_bound(kind_e, p_v, bound_v, p_e, axes_e, bound_e):
    """A lower bound of the pair's distance: bounding spheres, or a plane's signed height of the sphere."""
    if kind_e == KIND_PLANE:
        return dot(sub(p_v, p_e), axes_e[2]) - bound_v
    return norm(sub(p_v, p_e)) - bound_v - bound_e


@jit
def pair_workspace(n_bodies):
    """Scratch of :func:`pair_distances`: body poses (R_w, p_w), parent-to-child rotations, world motion, two
    contact records, the (4, 17) work array of :func:`feature_pair_jdot_zeta`."""
    return (np.empty((n_bodies, 3, 3)), np.empty((n_bodies, 3)), np.empty((n_bodies, 3, 3)),
            np.empty((n_bodies, MOTION_WIDTH)), np.empty(CONTACT_WIDTH), np.empty(CONTACT_WIDTH),
            np.zeros((4, 17)))


@jit
def pair_outputs(n_vehicle, n_environment, nv):
    """The arrays :func:`pair_distances` fills: distance (nV, nE) m, vehicle and environment witnesses (nV, nE,
    3) m, normal (nV, nE, 3), Jacobian rows (nV, nE, nv), J̇ζ (nV, nE) m/s²."""
    return (np.empty((n_vehicle, n_environment)), np.empty((n_vehicle, n_environment, 3)),
            np.empty((n_vehicle, n_environment, 3)), np.empty((n_vehicle, n_environment, 3)),
            np.empty((n_vehicle, n_environment, nv)), np.empty((n_vehicle, n_environment)))


@jit
def pair_distances(body, ints, vehicle, environment, q, zeta, margin_m, out, ws):
    """Every pair (vehicle shape i, environment shape j) at the configuration q and velocity ζ: the signed
    distance, witnesses, normal, Jacobian row and J̇ζ into ``out`` (:func:`pair_outputs`); returns the number of
    pairs with d ≤ margin_m. ``vehicle`` and ``environment`` are packed shape rows (uvms.model.shapes.pack_shapes),
    the first on vehicle bodies, the second in the world; ``ws`` is :func:`pair_workspace`. A pair with d >
    margin_m gets d = inf, NaN witnesses and normal, a zero row and J̇ζ = 0 (margin_m = inf: no broad phase)."""
    distance, witness_v, witness_e, normal, J, jdz = out
    R_w, p_w, R_rel, motion, c, tmp, scratch = ws
    kinematics_into(body, ints, q, R_w, p_w, R_rel)
    moving = False
    found = 0
    for i in range(vehicle.shape[0]):
        row_v = vehicle[i]
        b = int(row_v[SHAPE_BODY])
        p_v, axes_v = _shape_pose(row_v, R_w, p_w)
        for j in range(environment.shape[0]):
            row_e = environment[j]
            p_e, axes_e = _shape_pose(row_e, R_w, p_w)
            kind_e = int(row_e[SHAPE_KIND])
            d = math.inf
            if _lower_bound(kind_e, p_v, row_v[SHAPE_BOUND], p_e, axes_e, row_e[SHAPE_BOUND]) <= margin_m:
                r_v, r_e = core_contact(int(row_v[SHAPE_KIND]), p_v, axes_v, row_v[SHAPE_PARAMS:],
                                        kind_e, p_e, axes_e, row_e[SHAPE_PARAMS:], c, tmp)
                d = c[RHO] - r_v - r_e
            if not d <= margin_m:
                distance[i, j] = math.inf
                jdz[i, j] = 0.0
                for r in range(3):
                    witness_v[i, j, r] = math.nan
                    witness_e[i, j, r] = math.nan
                    normal[i, j, r] = math.nan
                for r in range(J.shape[2]):
                    J[i, j, r] = 0.0
                continue
            if not moving:
                world_motion_into(body, ints, R_w, p_w, zeta, motion)
                moving = True
            n = _vec(c, NORMAL)
            x_v = _vec(c, X_V)
            x_e = _vec(c, X_E)
            distance[i, j] = d
            for r in range(3):
                normal[i, j, r] = n[r]
                witness_v[i, j, r] = x_v[r] - r_v * n[r]
                witness_e[i, j, r] = x_e[r] + r_e * n[r]
            v, w, n_a = point_normal_jacobian(ints, R_w, p_w, motion, b, x_v, n, J[i, j])
            jdz[i, j] = feature_pair_jdot_zeta(c, v, w, n_a, scratch)
            found += 1
    return found

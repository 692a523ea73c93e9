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
its angular velocity, â_i·((x − p_i) × n) for a joint i between the base and body b (â_i its world axis), 0 for
the other joints; ḋ = J ζ with the ζ of every task (base twist in the base frame, joint rates).

**J̇ζ** (the part of d̈ = J ζ̇ + J̇ζ that does not depend on ζ̇). With Δ(t, s) = x_v − x_e and the free (interior)
parameters s stacked, E = ∂Δ/∂s (unit directions, +e on the vehicle, −e on the environment), the implicit function
theorem on ∂ρ/∂s = 0 gives d̈ = ρ_tt − ρ_tsᵀ ρ_ss⁻¹ ρ_st; written out (:func:`feature_pair_jdot_zeta`):

    J̇ζ = nᵀa + ‖r‖²/ρ + yᵀK y − 2 Wᵀy − ρ Wᵀ M⁻¹ W,

    v = Δ_t = v_b(x_v),  a = the acceleration of that material point at ζ̇ = 0,
    M = EᵀE + ρ K (K = diag nᵀ∂²Δ/∂s², non-zero only on a funnel's hoop circle),  g = Eᵀv,  y = M⁻¹ g,
    W_i = nᵀ(ω_b × e_i) for a vehicle direction (it turns with the body), 0 for an environment one,
    r = (I − nnᵀ) v − E y   (the part of the tangential velocity that the sliding witnesses cannot follow).

The cases, written out (P = I − nnᵀ):

* two points (sphere–sphere, a capsule's end, a box vertex against a sphere): E empty,
  J̇ζ = nᵀa + ‖P v‖²/ρ;
* a vehicle point against an environment line (sphere–capsule interior, a point against a box edge e):
  J̇ζ = nᵀa + (‖P v‖² − (eᵀv)²)/ρ;
* a vehicle line e against an environment point (capsule interior–sphere), W = nᵀ(ω_b × e):
  J̇ζ = nᵀa + (‖P v‖² − (eᵀv)²)/ρ − 2 W eᵀv − ρ W²;
* a vehicle point against an environment face or plane (tangents t_1, t_2): E spans the tangent plane, r = 0,
  J̇ζ = nᵀa (a material point against a fixed plane);
* a vehicle face (box) against an environment point: J̇ζ = nᵀa − Σ_i (2 W_i t_iᵀv + ρ W_i²);
* two lines (capsule–capsule interiors, an edge against an edge, penetrating or not): the 2×2 M = EᵀE, r = 0;
* a funnel's wall: its hoop direction has K = n·e_r / r_circle (inside the funnel n·e_r < 0: the wall wraps
  around the probe, M shrinks), its generator K = 0.

Wherever E spans the tangent plane (r = 0) the formula holds through ρ = 0 into penetration. A direction that
depends on the others (a segment parallel to a face) has a non-unique witness; it is dropped (a zero pivot of M)
and the witness moves with the body. Where the closest features change (a capsule's witness reaching its end, a
box's vertex becoming an edge) d stays continuous and, for convex shapes apart, differentiable, but J̇ζ jumps;
where the witness itself jumps (parallel faces, a capsule across a funnel) J jumps too. A controller sees a step
in the curvature term, as with any task whose active constraint switches; set-based tasks cope because their
activation looks at σ and σ̇, which stay continuous (docs/geometry.md §2 for the switch between links).

**J̇ as a row** (the exact J̄̇ of a hierarchy needs every task's J̇ along ζ as a matrix, not only J̇ζ). With
G_c(x) the world velocity of the material point at x per unit ζ_c (the columns of J_p: R_0e_c; (R_0e_c) × (x − p_0);
â_i × (x − p_i)), J_c = nᵀG_c(x_v), so J̇_c = ṅᵀG_c(x_v) + nᵀĠ_c with

    Ġ_c = ω_0 × R_0e_c;   (ω_0 × R_0e_c) × (x_v − p_0) + R_0e_c × (ẋ_v − ṗ_0);   (ω_i × â_i) × (x_v − p_i) + â_i × (ẋ_v − ṗ_i),

where the witnesses slide at ṡ = −M⁻¹(g + ρW) (the implicit function theorem on Eᵀn = 0), so that
ẋ_v = v + E_vṡ_v (its vehicle directions) and ṅ = (I − nnᵀ)(v + Eṡ)/ρ (:func:`feature_pair_rates`). Contracted with
ζ this is the J̇ζ above, term by term (docs/controller.md §12).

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
    KIND_BOX,
    KIND_CAPSULE,
    KIND_PLANE,
    KIND_SPHERE,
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
def _get(a, i, at):
    return (a[i, at], a[i, at + 1], a[i, at + 2])


@jit
def _set(a, i, at, x):
    a[i, at], a[i, at + 1], a[i, at + 2] = x[0], x[1], x[2]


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
    _set(motion, 0, OMEGA, w)
    _set(motion, 0, P_DOT, v)
    _set(motion, 0, ALPHA, (0.0, 0.0, 0.0))
    _set(motion, 0, P_DDOT, cross(w, v))
    _set(motion, 0, AXIS_WORLD, (0.0, 0.0, 0.0))
    for i in range(1, ints[0]):
        lam = ints[2 + i]
        Ri = R_w[i]
        ax, ay, az = body[i, AXIS], body[i, AXIS + 1], body[i, AXIS + 2]
        a_hat = (Ri[0, 0] * ax + Ri[0, 1] * ay + Ri[0, 2] * az,
                 Ri[1, 0] * ax + Ri[1, 1] * ay + Ri[1, 2] * az,
                 Ri[2, 0] * ax + Ri[2, 1] * ay + Ri[2, 2] * az)
        qd = zeta[5 + i]
        d = (p_w[i, 0] - p_w[lam, 0], p_w[i, 1] - p_w[lam, 1], p_w[i, 2] - p_w[lam, 2])
        w_l = _get(motion, lam, OMEGA)
        al_l = _get(motion, lam, ALPHA)
        w_d = cross(w_l, d)
        _set(motion, i, OMEGA, (w_l[0] + a_hat[0] * qd, w_l[1] + a_hat[1] * qd, w_l[2] + a_hat[2] * qd))
        _set(motion, i, P_DOT, add(_get(motion, lam, P_DOT), w_d))
        wa = cross(w_l, a_hat)
        _set(motion, i, ALPHA, (al_l[0] + wa[0] * qd, al_l[1] + wa[1] * qd, al_l[2] + wa[2] * qd))
        _set(motion, i, P_DDOT, add(add(_get(motion, lam, P_DDOT), cross(al_l, d)), cross(w_l, w_d)))
        _set(motion, i, AXIS_WORLD, a_hat)


@jit
def point_normal_jacobian(ints, R_w, p_w, motion, b, x, n, J, i_row, j_row, at):
    """The row J[i_row, j_row, at:at + nv] (filled in place) with nᵀẋ = J ζ for the material point of body b at
    world position x, and
    that point's velocity v = ṗ_b + ω_b × (x − p_b), ω_b, and nᵀa with a = p̈_b + α_b × r + ω_b × (ω_b × r),
    r = x − p_b, its acceleration at ζ̇ = 0. Columns: n·R_0 e_c (base linear), (R_0 e_c)·((x − p_0) × n) (base
    angular), â_i·((x − p_i) × n) for every joint between the base and body b, 0 elsewhere."""
    for c in range(5 + ints[0]):
        J[i_row, j_row, at + c] = 0.0
    R0 = R_w[0]
    m = cross((x[0] - p_w[0, 0], x[1] - p_w[0, 1], x[2] - p_w[0, 2]), n)
    for c in range(3):
        J[i_row, j_row, at + c] = n[0] * R0[0, c] + n[1] * R0[1, c] + n[2] * R0[2, c]
        J[i_row, j_row, at + 3 + c] = m[0] * R0[0, c] + m[1] * R0[1, c] + m[2] * R0[2, c]
    i = b
    while i > 0:
        J[i_row, j_row, at + 5 + i] = dot(_get(motion, i, AXIS_WORLD),
                                          cross((x[0] - p_w[i, 0], x[1] - p_w[i, 1], x[2] - p_w[i, 2]), n))
        i = ints[2 + i]
    r = (x[0] - p_w[b, 0], x[1] - p_w[b, 1], x[2] - p_w[b, 2])
    w = _get(motion, b, OMEGA)
    wr = cross(w, r)
    v = add(_get(motion, b, P_DOT), wr)
    a = add(add(_get(motion, b, P_DDOT), cross(_get(motion, b, ALPHA), r)), cross(w, wr))
    return v, w, dot(n, a)


# --------------------------------------------------------------------------------------------------------------
# the curvature part of J̇ζ, one formula for every feature pair
# --------------------------------------------------------------------------------------------------------------
# the flat work array of feature_pair_jdot_zeta: k ≤ 4 directions E (k × 3), M and its factor L (4 × 4 each),
# then the vectors W, κ, g = Eᵀv, the pivots D, y = M⁻¹g, z = M⁻¹W
_E, _M, _L, _W, _KAPPA, _G, _D, _Y, _Z = 0, 12, 28, 44, 48, 52, 56, 60, 64
SCRATCH_WIDTH = 68


@jit
def _ldl_factor(S, k):
    """M = L D Lᵀ for the symmetric positive semi-definite k×k M in S; a pivot below PIVOT·M_jj drops direction j
    (D_j = 0 and column j of L zero): the factor of M on the independent directions."""
    for j in range(k):
        d = S[_M + 4 * j + j]
        for m in range(j):
            d -= S[_L + 4 * j + m] * S[_L + 4 * j + m] * S[_D + m]
        if d <= PIVOT * abs(S[_M + 4 * j + j]) or d <= 0.0:
            S[_D + j] = 0.0
            for i in range(j + 1, k):
                S[_L + 4 * i + j] = 0.0
            continue
        S[_D + j] = d
        for i in range(j + 1, k):
            t = S[_M + 4 * i + j]
            for m in range(j):
                t -= S[_L + 4 * i + m] * S[_L + 4 * j + m] * S[_D + m]
            S[_L + 4 * i + j] = t / d


@jit
def _ldl_solve(S, k, b, x):
    """S[x:x+k] = M⁺ S[b:b+k] from :func:`_ldl_factor` (x_j = 0, equation j ignored, for a dropped direction)."""
    for j in range(k):  # L u = b
        t = S[b + j]
        for m in range(j):
            t -= S[_L + 4 * j + m] * S[x + m]
        S[x + j] = t if S[_D + j] > 0.0 else 0.0
    for j in range(k - 1, -1, -1):  # D Lᵀ x = u
        if S[_D + j] > 0.0:
            t = S[x + j] / S[_D + j]
            for i in range(j + 1, k):
                t -= S[_L + 4 * i + j] * S[x + i]
            S[x + j] = t
        else:
            S[x + j] = 0.0


@jit
def feature_pair_jdot_zeta(c, v, w, n_a, S):
    """J̇ζ of a contact record c (see the module docstring):
    nᵀa + ‖r‖²/ρ + yᵀKy − 2Wᵀy − ρWᵀM⁻¹W with M = EᵀE + ρK, y = M⁻¹Eᵀv, r = (I − nnᵀ)v − Ey.

    ``v`` and ``w`` are the velocity of the vehicle's material point at x_v and its body's angular velocity
    (world), ``n_a`` = nᵀa; ``S`` is a work array of SCRATCH_WIDTH floats."""
    rho = c[RHO]
    n = (c[NORMAL], c[NORMAL + 1], c[NORMAL + 2])
    count_v = int(c[COUNT_V])
    k = count_v + int(c[COUNT_E])
    out = n_a
    nv = dot(n, v)
    r0, r1, r2 = v[0] - n[0] * nv, v[1] - n[1] * nv, v[2] - n[2] * nv  # (I − nnᵀ) v
    if k == 0:  # two points
        rr = r0 * r0 + r1 * r1 + r2 * r2
        return out + rr / rho if rho != 0.0 and rr > 1e-24 * dot(v, v) else out
    if count_v == 0 and k == 2 and c[KAPPA_E] == 0.0 and c[KAPPA_E + 1] == 0.0:
        return out  # a vehicle point against a flat face or plane: r = 0, W = 0, K = 0
    turning = False
    for i in range(k):
        on_vehicle = i < count_v
        at = DIRS_V + 3 * i if on_vehicle else DIRS_E + 3 * (i - count_v)
        sign = 1.0 if on_vehicle else -1.0  # ∂Δ/∂s: +e on the vehicle, −e on the environment (Δ = x_v − x_e)
        e = (sign * c[at], sign * c[at + 1], sign * c[at + 2])
        S[_E + 3 * i], S[_E + 3 * i + 1], S[_E + 3 * i + 2] = e[0], e[1], e[2]
        S[_W + i] = dot(n, cross(w, e)) if on_vehicle else 0.0
        turning = turning or S[_W + i] != 0.0
        S[_KAPPA + i] = c[KAPPA_V + i] if on_vehicle else c[KAPPA_E + i - count_v]
        S[_G + i] = dot(e, v)
    for i in range(k):
        for j in range(k):
            m_ij = S[_E + 3 * i] * S[_E + 3 * j] + S[_E + 3 * i + 1] * S[_E + 3 * j + 1] \
                + S[_E + 3 * i + 2] * S[_E + 3 * j + 2]
            S[_M + 4 * i + j] = m_ij + rho * S[_KAPPA + i] if i == j else m_ij
    _ldl_factor(S, k)
    _ldl_solve(S, k, _G, _Y)
    for i in range(k):
        y = S[_Y + i]
        r0 -= S[_E + 3 * i] * y
        r1 -= S[_E + 3 * i + 1] * y
        r2 -= S[_E + 3 * i + 2] * y
        out += S[_KAPPA + i] * y * y - 2.0 * S[_W + i] * y
    rr = r0 * r0 + r1 * r1 + r2 * r2
    if rho != 0.0 and rr > 1e-24 * dot(v, v):  # else r vanishes: E spans the tangent plane (to rounding)
        out += rr / rho
    if turning:
        _ldl_solve(S, k, _W, _Z)
        for i in range(k):
            out -= rho * S[_W + i] * S[_Z + i]
    return out


@jit
def feature_pair_rates(c, v, S):
    """(ṅ, ẋ_v − v) of a contact record after :func:`feature_pair_jdot_zeta` (c, v, ·, ·, S) has run on it: the
    rate of the unit normal and the velocity at which the vehicle's core witness slides over its shape, from
    ṡ = −M⁻¹(g + ρW) (module docstring, "J̇ as a row")."""
    rho = c[RHO]
    n = (c[NORMAL], c[NORMAL + 1], c[NORMAL + 2])
    count_v = int(c[COUNT_V])
    k = count_v + int(c[COUNT_E])
    nv = dot(n, v)
    d0, d1, d2 = v[0] - n[0] * nv, v[1] - n[1] * nv, v[2] - n[2] * nv  # (I − nnᵀ)(v + Eṡ), E ⊥ n
    s0 = s1 = s2 = 0.0
    if count_v == 0 and k == 2 and c[KAPPA_E] == 0.0 and c[KAPPA_E + 1] == 0.0:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)  # a vehicle point against a flat face: n is fixed
    if k > 0:
        turning = False
        for i in range(k):
            turning = turning or S[_W + i] != 0.0
        for i in range(k):
            rate = -S[_Y + i] - (rho * S[_Z + i] if turning else 0.0)
            e0, e1, e2 = S[_E + 3 * i], S[_E + 3 * i + 1], S[_E + 3 * i + 2]
            d0 += e0 * rate
            d1 += e1 * rate
            d2 += e2 * rate
            if i < count_v:
                s0 += e0 * rate
                s1 += e1 * rate
                s2 += e2 * rate
    if rho == 0.0:
        return (0.0, 0.0, 0.0), (s0, s1, s2)
    return (d0 / rho, d1 / rho, d2 / rho), (s0, s1, s2)


@jit
def point_normal_jacobian_rate(ints, R_w, p_w, motion, b, x, x_dot, n, n_dot, rows, i_row, j_row):
    """rows[i_row, j_row, :] (filled in place) = J̇ of the row J = nᵀG(x) of :func:`point_normal_jacobian` along ζ,
    for the point x on body b moving at ``x_dot`` (its material velocity plus any sliding) and the normal turning at
    ``n_dot`` (module docstring, "J̇ as a row")."""
    for c in range(rows.shape[2]):
        rows[i_row, j_row, c] = 0.0
    R0 = R_w[0]
    w0 = _get(motion, 0, OMEGA)
    r0 = (x[0] - p_w[0, 0], x[1] - p_w[0, 1], x[2] - p_w[0, 2])
    v0 = sub(x_dot, _get(motion, 0, P_DOT))
    for c in range(3):
        e = (R0[0, c], R0[1, c], R0[2, c])
        e_dot = cross(w0, e)
        rows[i_row, j_row, c] = dot(n_dot, e) + dot(n, e_dot)
        rows[i_row, j_row, 3 + c] = dot(n_dot, cross(e, r0)) + dot(n, add(cross(e_dot, r0), cross(e, v0)))
    i = b
    while i > 0:
        a = _get(motion, i, AXIS_WORLD)
        a_dot = cross(_get(motion, i, OMEGA), a)
        r = (x[0] - p_w[i, 0], x[1] - p_w[i, 1], x[2] - p_w[i, 2])
        v = sub(x_dot, _get(motion, i, P_DOT))
        rows[i_row, j_row, 5 + i] = dot(n_dot, cross(a, r)) + dot(n, add(cross(a_dot, r), cross(a, v)))
        i = ints[2 + i]


# --------------------------------------------------------------------------------------------------------------
# all pairs of two shape lists
# --------------------------------------------------------------------------------------------------------------
@jit
def shape_origin(rows, i, R_w, p_w):
    """World position of packed shape i's origin (its frame's pose composed with its offset)."""
    b = int(rows[i, SHAPE_BODY])
    P0, P1, P2 = rows[i, SHAPE_P], rows[i, SHAPE_P + 1], rows[i, SHAPE_P + 2]
    if b < 0:
        return (P0, P1, P2)
    return (p_w[b, 0] + R_w[b, 0, 0] * P0 + R_w[b, 0, 1] * P1 + R_w[b, 0, 2] * P2,
            p_w[b, 1] + R_w[b, 1, 0] * P0 + R_w[b, 1, 1] * P1 + R_w[b, 1, 2] * P2,
            p_w[b, 2] + R_w[b, 2, 0] * P0 + R_w[b, 2, 1] * P1 + R_w[b, 2, 2] * P2)


@jit
def shape_axes(rows, i, R_w):
    """World axes of packed shape i (the columns of R_world_shape = R_world_frame R_frame_shape) as tuples."""
    b = int(rows[i, SHAPE_BODY])
    R = SHAPE_R
    if b < 0:
        return ((rows[i, R], rows[i, R + 3], rows[i, R + 6]), (rows[i, R + 1], rows[i, R + 4], rows[i, R + 7]),
                (rows[i, R + 2], rows[i, R + 5], rows[i, R + 8]))
    Rb = R_w[b]
    a0 = (Rb[0, 0] * rows[i, R] + Rb[0, 1] * rows[i, R + 3] + Rb[0, 2] * rows[i, R + 6],
          Rb[1, 0] * rows[i, R] + Rb[1, 1] * rows[i, R + 3] + Rb[1, 2] * rows[i, R + 6],
          Rb[2, 0] * rows[i, R] + Rb[2, 1] * rows[i, R + 3] + Rb[2, 2] * rows[i, R + 6])
    a1 = (Rb[0, 0] * rows[i, R + 1] + Rb[0, 1] * rows[i, R + 4] + Rb[0, 2] * rows[i, R + 7],
          Rb[1, 0] * rows[i, R + 1] + Rb[1, 1] * rows[i, R + 4] + Rb[1, 2] * rows[i, R + 7],
          Rb[2, 0] * rows[i, R + 1] + Rb[2, 1] * rows[i, R + 4] + Rb[2, 2] * rows[i, R + 7])
    a2 = (Rb[0, 0] * rows[i, R + 2] + Rb[0, 1] * rows[i, R + 5] + Rb[0, 2] * rows[i, R + 8],
          Rb[1, 0] * rows[i, R + 2] + Rb[1, 1] * rows[i, R + 5] + Rb[1, 2] * rows[i, R + 8],
          Rb[2, 0] * rows[i, R + 2] + Rb[2, 1] * rows[i, R + 5] + Rb[2, 2] * rows[i, R + 8])
    return (a0, a1, a2)


@jit
def shape_params(rows, i):
    """The SHAPE_N_PARAMS parameters of packed shape i, as a tuple."""
    return (rows[i, SHAPE_PARAMS], rows[i, SHAPE_PARAMS + 1], rows[i, SHAPE_PARAMS + 2], rows[i, SHAPE_PARAMS + 3])


@jit
def pair_lower_bound(environment, j, p_v, bound_v, p_e):
    """A lower bound of a pair's distance: the bounding spheres' gap; for a plane the signed height of the
    vehicle shape's bounding sphere; for a box the distance of that sphere's centre to the box minus its radius
    (the box's bounding sphere would be loose around a flat station)."""
    kind = int(environment[j, SHAPE_KIND])
    r = sub(p_v, p_e)
    if kind == KIND_PLANE:
        return dot(r, (environment[j, SHAPE_R + 2], environment[j, SHAPE_R + 5], environment[j, SHAPE_R + 8])) - bound_v
    if kind == KIND_BOX:
        outside = 0.0
        for k in range(3):  # the box frame's axis k is column k of R_world_shape
            u = r[0] * environment[j, SHAPE_R + k] + r[1] * environment[j, SHAPE_R + 3 + k] \
                + r[2] * environment[j, SHAPE_R + 6 + k]
            excess = abs(u) - environment[j, SHAPE_PARAMS + k]
            if excess > 0.0:
                outside += excess * excess
        return math.sqrt(outside) - bound_v
    return norm(r) - bound_v - environment[j, SHAPE_BOUND]


@jit
def pair_upper_bound(environment, j, kind_v, p_v, bound_v, p_e):
    """An upper bound of a pair's signed distance, from the vehicle shape's origin p_v, which lies in a sphere,
    capsule or box (the distance of p_v to the environment shape bounds the shape's own; a shape of another kind
    adds its bounding radius): the height of p_v over a plane, its distance to a box or a sphere, and its distance
    to the origin of any other shape plus that shape's bounding radius."""
    kind = int(environment[j, SHAPE_KIND])
    r = sub(p_v, p_e)
    slack = 0.0 if kind_v == KIND_SPHERE or kind_v == KIND_CAPSULE or kind_v == KIND_BOX else bound_v
    if kind == KIND_PLANE:
        return dot(r, (environment[j, SHAPE_R + 2], environment[j, SHAPE_R + 5], environment[j, SHAPE_R + 8])) + slack
    if kind == KIND_BOX:
        return pair_lower_bound(environment, j, p_v, 0.0, p_e) + slack
    if kind == KIND_SPHERE:
        return norm(r) - environment[j, SHAPE_PARAMS] + slack
    return norm(r) + environment[j, SHAPE_BOUND] + slack


@jit
def nearest_upper_bound(vehicle, environment, R_w, p_w):
    """The least :func:`pair_upper_bound` over every pair: the nearest pair is at most that far."""
    bound = math.inf
    for i in range(vehicle.shape[0]):
        p_v = shape_origin(vehicle, i, R_w, p_w)
        for j in range(environment.shape[0]):
            bound = min(bound, pair_upper_bound(environment, j, int(vehicle[i, SHAPE_KIND]), p_v,
                                                vehicle[i, SHAPE_BOUND], shape_origin(environment, j, R_w, p_w)))
    return bound


# one pair's entry in the output of pair_distances: out[i, j, :] for vehicle shape i and environment shape j
PAIR_DISTANCE = 0  # signed distance d (m), +inf beyond the margin
PAIR_WITNESS_V = 1  # 1..3: the vehicle shape's surface witness w_v (world, m)
PAIR_WITNESS_E = 4  # 4..6: the environment shape's surface witness w_e (world, m)
PAIR_NORMAL = 7  # 7..9: unit normal n from the environment towards the vehicle (w_v − w_e = d n)
PAIR_JDOT_ZETA = 10  # J̇ζ (m/s²)
PAIR_JACOBIAN = 11  # 11..11+nv: the row J with ḋ = J ζ


def pair_width(nv: int) -> int:
    """The length of one pair's entry in the output of :func:`pair_distances`."""
    return PAIR_JACOBIAN + nv


@jit
def pair_workspace(n_bodies):
    """Scratch of :func:`pair_distances`, one flat array: body rotations and parent-to-child rotations (9 each per
    body), positions (3), world motion (MOTION_WIDTH), two contact records, the work array of
    :func:`feature_pair_jdot_zeta`."""
    return np.zeros(n_bodies * (21 + MOTION_WIDTH) + 2 * CONTACT_WIDTH + SCRATCH_WIDTH)


@jit
def workspace_views(ws, nb):
    """The parts of a :func:`pair_workspace` of ``nb`` bodies: (R_w, R_rel, p_w, world motion, two contact
    records, the J̇ζ scratch)."""
    R_w = ws[0:9 * nb].reshape((nb, 3, 3))
    R_rel = ws[9 * nb:18 * nb].reshape((nb, 3, 3))
    p_w = ws[18 * nb:21 * nb].reshape((nb, 3))
    motion = ws[21 * nb:(21 + MOTION_WIDTH) * nb].reshape((nb, MOTION_WIDTH))
    at = (21 + MOTION_WIDTH) * nb
    c = ws[at:at + CONTACT_WIDTH]
    tmp = ws[at + CONTACT_WIDTH:at + 2 * CONTACT_WIDTH]
    return R_w, R_rel, p_w, motion, c, tmp, ws[at + 2 * CONTACT_WIDTH:at + 2 * CONTACT_WIDTH + SCRATCH_WIDTH]


@jit
def pair_distances(body, ints, vehicle, environment, q, zeta, margin_m, out, ws):
    """Every pair (vehicle shape i, environment shape j) at the configuration q and velocity ζ into
    ``out[i, j, :]`` (columns PAIR_*: signed distance, witnesses, normal, J̇ζ, Jacobian row; shape (nV, nE,
    pair_width(nv))); returns the number of pairs with d ≤ margin_m. ``vehicle`` and ``environment`` are packed
    shape rows (uvms.model.shapes.pack_shapes), the first on vehicle bodies, the second in the world; ``ws`` is
    :func:`pair_workspace`. A pair with d > margin_m gets d = +inf, NaN witnesses and normal, J̇ζ = 0 and a zero
    row (margin_m = inf: no broad phase)."""
    return pair_distances_and_rates(body, ints, vehicle, environment, q, zeta, margin_m, out, ws,
                                    np.empty((0, 0, 0)))


@jit
def pair_distances_and_rates(body, ints, vehicle, environment, q, zeta, margin_m, out, ws, jdot_rows):
    """:func:`pair_distances`, and with a ``jdot_rows`` of shape (nV, nE, nv) also J̇ of every pair's row along ζ
    (:func:`point_normal_jacobian_rate`; zero for the pairs beyond the margin); an empty ``jdot_rows`` skips it."""
    R_w, R_rel, p_w, _, _, _, _ = workspace_views(ws, ints[0])
    kinematics_into(body, ints, q, R_w, p_w, R_rel)
    return posed_pair_distances(body, ints, vehicle, environment, zeta, margin_m, out, ws, jdot_rows)


@jit
def posed_pair_distances(body, ints, vehicle, environment, zeta, margin_m, out, ws, jdot_rows):
    """:func:`pair_distances_and_rates` with the poses of q in ``ws`` already (:func:`workspace_views`)."""
    with_rows = jdot_rows.shape[0] > 0
    R_w, _, p_w, motion, c, tmp, scratch = workspace_views(ws, ints[0])
    moving = False
    found = 0
    for i in range(vehicle.shape[0]):
        b = int(vehicle[i, SHAPE_BODY])
        p_v = shape_origin(vehicle, i, R_w, p_w)
        axes_v = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        posed = False
        for j in range(environment.shape[0]):
            p_e = shape_origin(environment, j, R_w, p_w)
            d = math.inf
            if pair_lower_bound(environment, j, p_v, vehicle[i, SHAPE_BOUND], p_e) <= margin_m:
                if not posed:
                    axes_v = shape_axes(vehicle, i, R_w)
                    posed = True
                r_v, r_e = core_contact(int(vehicle[i, SHAPE_KIND]), p_v, axes_v, shape_params(vehicle, i),
                                        int(environment[j, SHAPE_KIND]), p_e, shape_axes(environment, j, R_w),
                                        shape_params(environment, j), c, tmp)
                d = c[RHO] - r_v - r_e
            if not d <= margin_m:
                out[i, j, PAIR_DISTANCE] = math.inf
                for r in range(PAIR_WITNESS_V, PAIR_JDOT_ZETA):
                    out[i, j, r] = math.nan
                for r in range(PAIR_JDOT_ZETA, out.shape[2]):
                    out[i, j, r] = 0.0
                if with_rows:
                    for r in range(jdot_rows.shape[2]):
                        jdot_rows[i, j, r] = 0.0
                continue
            if not moving:
                world_motion_into(body, ints, R_w, p_w, zeta, motion)
                moving = True
            n = _vec(c, NORMAL)
            x_v = _vec(c, X_V)
            out[i, j, PAIR_DISTANCE] = d
            for r in range(3):
                out[i, j, PAIR_NORMAL + r] = n[r]
                out[i, j, PAIR_WITNESS_V + r] = x_v[r] - r_v * n[r]
                out[i, j, PAIR_WITNESS_E + r] = c[X_E + r] + r_e * n[r]
            v, w, n_a = point_normal_jacobian(ints, R_w, p_w, motion, b, x_v, n, out, i, j, PAIR_JACOBIAN)
            out[i, j, PAIR_JDOT_ZETA] = feature_pair_jdot_zeta(c, v, w, n_a, scratch)
            if with_rows:
                n_dot, slide = feature_pair_rates(c, v, scratch)
                point_normal_jacobian_rate(ints, R_w, p_w, motion, b, x_v, add(v, slide), n, n_dot, jdot_rows, i, j)
            found += 1
    return found

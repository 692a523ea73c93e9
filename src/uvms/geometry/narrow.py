"""Narrow phase: the closest features of two shapes in world coordinates (no vehicle, no velocities).

Every shape is a *core* inflated by a radius: a sphere is a point and its radius, a capsule a segment and its
radius, a box itself (radius 0), a plane its half space (radius 0), a funnel its conical mid-surface and half its
wall thickness. For convex cores the signed distance of the inflated shapes is that of the cores minus both radii,
exactly (support functions add under Minkowski sums), so the routines here work on cores only:

    d = ρ − r_vehicle − r_environment,    x_v − x_e = ρ n,

with ρ the signed distance of the cores (negative when they overlap: minus the penetration depth), x_v and x_e
the core witness points and n the unit normal from the environment shape towards the vehicle shape. The surface
witnesses are w_v = x_v − r_v n and w_e = x_e + r_e n, so w_v − w_e = d n.

Each routine also records, for the derivatives (:func:`uvms.geometry.distance.feature_pair_jdot_zeta`), the
*features* that touch: the directions in which each witness may slide (none for a point, a vertex or a segment's
end; the axis for a segment's interior or a box edge; two tangents for a box face, a plane or a funnel wall) and,
for a curved feature, nᵀ∂²Δ/∂s² along that direction (Δ = x_v − x_e, s the arc length: the funnel's hoop circle).
They are written into one contact record ``c`` (:data:`CONTACT_WIDTH` floats, offsets below).

Algorithms (all exact but the capsule–funnel search):
* point–point, point–segment (clamped projection), segment–segment (Ericson, *Real-Time Collision Detection*
  §5.1.9), point–box (clamp in the box frame; inside: the nearest face), point–plane, segment–plane (the lower
  end), box–plane (the lowest vertex);
* segment–box and box–box: the separating-axis test on the face normals and the edge cross products (6 axes for a
  segment, 15 for two boxes). These axes hold every facet normal of the Minkowski difference (a zonotope), so when
  the cores overlap the smallest overlap is the penetration depth, exactly. When they are apart the closest pair
  is found by enumeration: the segment's ends against the box and the segment against the 12 box edges (each box
  edge against the other box and the other box's vertices against the first, for two boxes); a closest pair with a
  point inside a segment and a point inside a face means the segment lies parallel to the face, where an end or an
  edge attains the same distance;
* point–funnel: the 2-D point-to-segment distance in the half plane (axial, radial) through the funnel's axis,
  whose wall is the segment from (0, r_seat) to (depth, r_mouth); exact;
* segment–funnel (capsule–funnel): the minimum over the segment of the point–funnel distance, which is not convex
  (a segment across the funnel has a minimum near each wall). It is sampled at :data:`CONE_SAMPLES` points; every
  local minimum that two neighbouring samples bracket (the slope nᵀe turns from − to +) is refined by bisection on
  the slope to rounding, and the ends count when the distance rises from s = 0 or falls towards s = L; when none
  of them beats the best sample, the interval from it towards the side where the distance falls is scanned in 16
  steps for the slope's turn. The result is the exact minimum unless the global minimum and another sign change of
  the slope share one of those finer steps (or two minima share a sample interval and the other is lower); in any
  case it is never more than h/2 = L / (2 (CONE_SAMPLES − 1)) above the true minimum, because the distance is
  1-Lipschitz along the segment and the best sample stands in when nothing beats it (tests/geometry/test_cone.py
  measures the error). The wall is not convex: a negative d is the depth along the local wall normal, not a
  minimum translation, and when a capsule's axis pierces the mid-surface (ψ = 0) d saturates at −(r_v + t/2), n
  being the wall's outer normal at the crossing (a direction to push out along, not the gradient of a saturated
  d; a contact model keeps penetrations far below the capsule's radius).

Ties (a box face parallel to a plane or to another face, a segment parallel to a face or to another segment):
the witness is the centroid of the touching region (clipped against the reference face, or the middle of the two
segments' overlap), within :data:`TIE_M`; face axes win the separating-axis test's ties against edge axes.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.geometry.vec3 import (
    TINY,
    axpy,
    clamp,
    combine,
    coordinates,
    cross,
    dot,
    norm,
    perpendicular,
    scale,
    sub,
)
from uvms.model.layout import KIND_BOX, KIND_CAPSULE, KIND_CONE, KIND_PLANE, KIND_SPHERE
from uvms.spatial import jit

# --- the contact record ----------------------------------------------------------------------------------------
RHO = 0  # ρ: signed distance of the cores (m)
N = 1  # 1..3: unit normal, from the environment towards the vehicle
X_V = 4  # 4..6: vehicle core witness (world, m)
X_E = 7  # 7..9: environment core witness (world, m)
COUNT_V = 10  # number of vehicle directions (0..2)
COUNT_E = 11  # number of environment directions (0..2)
DIRS_V = 12  # 12..17: vehicle directions (unit, world), two rows of 3
DIRS_E = 18  # 18..23: environment directions
KAPPA_V = 24  # 24..25: nᵀ∂²Δ/∂s² along each vehicle direction (Δ = x_v − x_e, s its arc length; 1/m)
KAPPA_E = 26  # 26..27: the same for the environment directions
CONTACT_WIDTH = 28

CONE_SAMPLES = 17  # samples of a capsule's segment against a funnel
TIE_M = 1e-10  # two candidate witnesses closer in depth than this are a tie (their region's centroid is taken)
AXIS_EPS = 1e-9  # a cross-product axis shorter than this (parallel edges) is skipped
INF = math.inf


# --- writing the record ----------------------------------------------------------------------------------------
@jit
def _store(c, rho, n, x_first, x_second):
    """Start a record: ρ, n and the witnesses of the first (vehicle slots) and second (environment) core."""
    c[RHO] = rho
    for r in range(3):
        c[N + r] = n[r]
        c[X_V + r] = x_first[r]
        c[X_E + r] = x_second[r]
    c[COUNT_V] = 0.0
    c[COUNT_E] = 0.0


@jit
def _add_dir(c, second, e, kappa):
    """Record a direction e (unit) along which the first (second=False) or second core's witness may slide."""
    count = COUNT_E if second else COUNT_V
    k = int(c[count])
    if k >= 2:  # a third direction of one core is never independent
        return
    at = (DIRS_E if second else DIRS_V) + 3 * k
    c[at], c[at + 1], c[at + 2] = e[0], e[1], e[2]
    c[(KAPPA_E if second else KAPPA_V) + k] = kappa
    c[count] = k + 1.0


@jit
def swap_roles(c):
    """Swap the first and second core of a record (x_1 − x_2 = ρ n becomes x_2 − x_1 = ρ (−n))."""
    for r in range(3):
        c[N + r] = -c[N + r]
        c[X_V + r], c[X_E + r] = c[X_E + r], c[X_V + r]
    for r in range(6):
        c[DIRS_V + r], c[DIRS_E + r] = c[DIRS_E + r], c[DIRS_V + r]
    for r in range(2):
        c[KAPPA_V + r], c[KAPPA_E + r] = c[KAPPA_E + r], c[KAPPA_V + r]
    c[COUNT_V], c[COUNT_E] = c[COUNT_E], c[COUNT_V]


@jit
def _copy(src, dst):
    for r in range(CONTACT_WIDTH):
        dst[r] = src[r]


@jit
def _unit_or(d, rho, fallback):
    return scale(d, 1.0 / rho) if rho > TINY else fallback


# --- points and segments ---------------------------------------------------------------------------------------
@jit
def point_point(x, y, c):
    """Two points: ρ = ‖x − y‖ (coincident points: n = +x of the world)."""
    d = sub(x, y)
    rho = norm(d)
    _store(c, rho, _unit_or(d, rho, (1.0, 0.0, 0.0)), x, y)


@jit
def point_segment(x, a, e, L, c):
    """Point x (first) and the segment a + s e, s ∈ [0, L] (second): s* = clip((x − a)·e, 0, L)."""
    s = clamp(dot(sub(x, a), e), 0.0, L)
    y = axpy(s, e, a)
    d = sub(x, y)
    rho = norm(d)
    _store(c, rho, _unit_or(d, rho, perpendicular(e)), x, y)
    if 0.0 < s < L:
        _add_dir(c, True, e, 0.0)


@jit
def closest_segment_segment(a1, e1, L1, a2, e2, L2):
    """Parameters (s, t) of the closest points a1 + s e1, a2 + t e2 of two segments (unit e, lengths L):
    the unconstrained minimum of the two lines, clamped (Ericson, RTCD §5.1.9). Parallel segments: the middle of
    the overlap of their projections on the first (its nearer end if they do not overlap)."""
    r = sub(a1, a2)
    b = dot(e1, e2)
    c1 = dot(e1, r)
    f = dot(e2, r)
    denom = 1.0 - b * b
    if denom > 1e-14:
        s = clamp((b * f - c1) / denom, 0.0, L1)
    else:  # the second segment spans s ∈ [−c1, −c1 + b L2] on the first's line
        u0, u1 = min(-c1, -c1 + b * L2), max(-c1, -c1 + b * L2)
        lo, hi = max(0.0, u0), min(L1, u1)
        s = 0.5 * (lo + hi) if lo <= hi else (0.0 if u1 < 0.0 else L1)
    t = b * s + f
    if t < 0.0:
        t = 0.0
        s = clamp(-c1, 0.0, L1)
    elif t > L2:
        t = L2
        s = clamp(b * L2 - c1, 0.0, L1)
    return s, t


@jit
def segment_segment(a1, e1, L1, a2, e2, L2, c):
    """Two segments; a crossing (ρ = 0) takes n = e1 × e2 normalized."""
    s, t = closest_segment_segment(a1, e1, L1, a2, e2, L2)
    x = axpy(s, e1, a1)
    y = axpy(t, e2, a2)
    d = sub(x, y)
    rho = norm(d)
    m = cross(e1, e2)
    mn = norm(m)
    _store(c, rho, _unit_or(d, rho, scale(m, 1.0 / mn) if mn > AXIS_EPS else perpendicular(e1)), x, y)
    if 0.0 < s < L1:
        _add_dir(c, False, e1, 0.0)
    if 0.0 < t < L2:
        _add_dir(c, True, e2, 0.0)


# --- planes ----------------------------------------------------------------------------------------------------
@jit
def point_plane(x, o, axes, c):
    """Point x and the plane through o with normal axes[2] (solid below): ρ = nᵀ(x − o)."""
    n = axes[2]
    rho = dot(sub(x, o), n)
    _store(c, rho, n, x, axpy(-rho, n, x))
    _add_dir(c, True, axes[0], 0.0)
    _add_dir(c, True, axes[1], 0.0)


@jit
def segment_plane(a, e, L, o, axes, c):
    """Segment and plane: the lower end (the midpoint when the segment lies parallel to the plane)."""
    n = axes[2]
    ha = dot(sub(a, o), n)
    hb = ha + L * dot(e, n)
    if abs(hb - ha) <= TIE_M:
        s = 0.5 * L
    else:
        s = 0.0 if ha < hb else L
    point_plane(axpy(s, e, a), o, axes, c)


@jit
def box_plane(ob, axb, hb, o, axes, c):
    """Box and plane: the lowest vertex o_b + Σ s_k h_k a_k, s_k = −sign(a_k·n) (s_k = 0 on a tie: the centroid of
    a lowest edge or face)."""
    n = axes[2]
    x = ob
    for k in range(3):
        p = dot(axb[k], n)
        if abs(p) * hb[k] > TIE_M:
            x = axpy(-hb[k] if p > 0.0 else hb[k], axb[k], x)
    point_plane(x, o, axes, c)


# --- boxes -----------------------------------------------------------------------------------------------------
@jit
def _closest_on_box_local(u, h):
    """The point q of the box |q_k| ≤ h_k nearest to u (given in the box frame) and the bit mask of the coordinates
    left free (|u_k| < h_k)."""
    q0, q1, q2 = clamp(u[0], -h[0], h[0]), clamp(u[1], -h[1], h[1]), clamp(u[2], -h[2], h[2])
    mask = (1 if q0 == u[0] else 0) | (2 if q1 == u[1] else 0) | (4 if q2 == u[2] else 0)
    if mask == 7:  # on the surface to rounding (the callers' points are not inside): the nearest face
        s0, s1, s2 = h[0] - abs(u[0]), h[1] - abs(u[1]), h[2] - abs(u[2])
        if s0 <= s1 and s0 <= s2:
            return (h[0] if u[0] >= 0.0 else -h[0], q1, q2), 6
        if s1 <= s2:
            return (q0, h[1] if u[1] >= 0.0 else -h[1], q2), 5
        return (q0, q1, h[2] if u[2] >= 0.0 else -h[2]), 3
    return (q0, q1, q2), mask


@jit
def point_box(x, o, axes, h, c):
    """Point x (first) and the box (o, axes, half extents h) (second). Outside: the clamped point, the box feature
    being a face (two free coordinates), an edge (one) or a vertex. Inside: ρ = −(distance to the nearest face),
    n its outward normal."""
    u = coordinates(x, o, axes)
    inside = abs(u[0]) <= h[0] and abs(u[1]) <= h[1] and abs(u[2]) <= h[2]
    if inside:
        k = 0
        slack = h[0] - abs(u[0])
        for m in range(1, 3):
            if h[m] - abs(u[m]) < slack:
                k, slack = m, h[m] - abs(u[m])
        n = axes[k] if u[k] >= 0.0 else scale(axes[k], -1.0)
        _store(c, -slack, n, x, axpy(slack, n, x))
        _add_dir(c, True, axes[(k + 1) % 3], 0.0)
        _add_dir(c, True, axes[(k + 2) % 3], 0.0)
        return
    q, mask = _closest_on_box_local(u, h)
    d = sub(u, q)
    rho = norm(d)
    _store(c, rho, combine((0.0, 0.0, 0.0), axes, scale(d, 1.0 / rho)), x, combine(o, axes, q))
    for k in range(3):
        if mask & (1 << k):
            _add_dir(c, True, axes[k], 0.0)


@jit
def _unit(k):
    return (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)


@jit
def _segment_box_separated(a, e, L, o, axes, h, fallback, c):
    """Closest points of a segment and a box that do not meet: its ends against the box, the segment against the
    12 box edges (all in the box frame). ``fallback`` is the normal if the distance is 0 to rounding."""
    al = coordinates(a, o, axes)
    el = (dot(e, axes[0]), dot(e, axes[1]), dot(e, axes[2]))
    best, best_s, best_q, best_mask = INF, 0.0, (0.0, 0.0, 0.0), 0
    for end in range(2):
        s = 0.0 if end == 0 else L
        x = axpy(s, el, al)
        q, mask = _closest_on_box_local(x, h)
        d = sub(x, q)
        d2 = dot(d, d)
        if d2 < best:
            best, best_s, best_q, best_mask = d2, s, q, mask
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3
        ek = _unit(k)
        for corner in range(4):
            st = scale(ek, -h[k])
            st = axpy(h[i] if corner & 1 else -h[i], _unit(i), st)
            st = axpy(h[j] if corner & 2 else -h[j], _unit(j), st)
            s, t = closest_segment_segment(al, el, L, st, ek, 2.0 * h[k])
            x = axpy(s, el, al)
            y = axpy(t, ek, st)
            d = sub(x, y)
            d2 = dot(d, d)
            if d2 < best:
                best, best_s, best_q, best_mask = d2, s, y, ((1 << k) if 0.0 < t < 2.0 * h[k] else 0)
    x = axpy(best_s, e, a)
    y = combine(o, axes, best_q)
    d = sub(x, y)
    rho = norm(d)
    _store(c, rho, _unit_or(d, rho, fallback), x, y)
    if 0.0 < best_s < L:
        _add_dir(c, False, e, 0.0)
    for k in range(3):
        if best_mask & (1 << k):
            _add_dir(c, True, axes[k], 0.0)


_SAT_START = (INF, -1, (0.0, 0.0, 0.0), -INF, (0.0, 0.0, 0.0))


@jit
def _sat_step(state, k, edge_axis, u, lo, hi, centre, radius):
    """One axis of a separating-axis test. The first shape spans [lo, hi] along u (not yet normalized), the box
    [centre − radius, centre + radius]; plus and minus are the shifts of the first along +u and −u that separate
    them. ``state`` = (smallest overlap, its axis k, its direction n (the one that separates), largest gap, its
    direction); a gap > 0 means apart. Face axes win ties against edge axes (``edge_axis``), which duplicate a
    face normal when two edges are perpendicular. Axes shorter than AXIS_EPS (parallel edges) are skipped."""
    length = norm(u)
    if length < AXIS_EPS:
        return state
    best_overlap, best_k, best_n, gap_max, gap_n = state
    u = scale(u, 1.0 / length)
    lo, hi, centre, radius = lo / length, hi / length, centre / length, radius / length
    plus, minus = centre + radius - lo, hi - (centre - radius)
    overlap = min(plus, minus)
    if -overlap > gap_max:
        gap_max, gap_n = -overlap, (u if plus < minus else scale(u, -1.0))
    if overlap < best_overlap - (TIE_M if edge_axis else 0.0):
        best_overlap, best_k, best_n = overlap, k, (u if plus <= minus else scale(u, -1.0))
    return best_overlap, best_k, best_n, gap_max, gap_n


@jit
def _sat_axis(k, e_first, axes):
    """Candidate axis k of a segment (e_first) against a box: the box normals (k < 3), then e × a_{k−3}."""
    if k < 3:
        return axes[k]
    return cross(e_first, axes[k - 3])


@jit
def _box_radius(axes, h, u):
    """Half the width of a box along the unit u: Σ h_k |u·a_k|."""
    return h[0] * abs(dot(u, axes[0])) + h[1] * abs(dot(u, axes[1])) + h[2] * abs(dot(u, axes[2]))


@jit
def _clip_interval(p, dp, w, lo, hi):
    """The sub-interval of α ∈ [lo, hi] with |p + α dp| ≤ w (Liang–Barsky); empty when lo > hi on return."""
    if abs(dp) < 1e-300:
        return (lo, hi) if abs(p) <= w else (1.0, -1.0)
    a0 = (-w - p) / dp
    a1 = (w - p) / dp
    if a0 > a1:
        a0, a1 = a1, a0
    return max(lo, a0), min(hi, a1)


@jit
def _clip_polygon(poly, count, axis, sign, w, out):
    """Sutherland–Hodgman: the part of the 2-D polygon poly[:count] with sign·p[axis] ≤ w, into out; its count."""
    m = 0
    for i in range(count):
        j = (i + 1) % count
        pi, pj = sign * poly[i, axis] - w, sign * poly[j, axis] - w
        if pi <= 0.0:
            out[m, 0], out[m, 1] = poly[i, 0], poly[i, 1]
            m += 1
        if (pi < 0.0 < pj) or (pj < 0.0 < pi):
            t = pi / (pi - pj)
            out[m, 0] = poly[i, 0] + t * (poly[j, 0] - poly[i, 0])
            out[m, 1] = poly[i, 1] + t * (poly[j, 1] - poly[i, 1])
            m += 1
    return m


@jit
def _contact_on_face(f, t1, t2, w1, w2, centre, n_free, d1, l1, d2, l2):
    """The point of the reference face (centre f, unit tangents t1, t2, half widths w1, w2) under the centroid of
    the incident feature clipped to the face: the feature is the point ``centre`` (n_free = 0), the segment
    centre ± l1 d1 (1) or the parallelogram centre ± l1 d1 ± l2 d2 (2)."""
    u0, v0 = dot(sub(centre, f), t1), dot(sub(centre, f), t2)
    if n_free == 1:
        du, dv = dot(d1, t1), dot(d1, t2)
        lo, hi = _clip_interval(u0, du, w1, -l1, l1)
        lo, hi = _clip_interval(v0, dv, w2, lo, hi)
        alpha = 0.5 * (lo + hi) if lo <= hi else 0.0
        u0, v0 = u0 + alpha * du, v0 + alpha * dv
    elif n_free == 2:
        buf = np.empty((2, 8, 2))
        a, b = buf[0], buf[1]
        for corner in range(4):
            sa = l1 if corner == 0 or corner == 3 else -l1
            sb = l2 if corner < 2 else -l2
            a[corner, 0] = u0 + sa * dot(d1, t1) + sb * dot(d2, t1)
            a[corner, 1] = v0 + sa * dot(d1, t2) + sb * dot(d2, t2)
        count = _clip_polygon(a, 4, 0, 1.0, w1, b)
        count = _clip_polygon(b, count, 0, -1.0, w1, a)
        count = _clip_polygon(a, count, 1, 1.0, w2, b)
        count = _clip_polygon(b, count, 1, -1.0, w2, a)
        if count > 0:
            su, sv = 0.0, 0.0
            for i in range(count):
                su += a[i, 0]
                sv += a[i, 1]
            u0, v0 = su / count, sv / count
    return axpy(v0, t2, axpy(u0, t1, f))


@jit
def _support(o, axes, h, u):
    """The support feature of a box in the direction u (its points of largest u·x): its centre, the number of
    axes it extends along (ties within TIE_M) and those axes with their half lengths."""
    x = o
    n_free = 0
    d1, d2 = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    l1, l2 = 0.0, 0.0
    for k in range(3):
        p = dot(axes[k], u)
        if abs(p) * h[k] > TIE_M:
            x = axpy(h[k] if p > 0.0 else -h[k], axes[k], x)
        elif n_free == 0:
            n_free, d1, l1 = 1, axes[k], h[k]
        else:
            n_free, d2, l2 = 2, axes[k], h[k]
    return x, n_free, d1, l1, d2, l2


@jit
def _line_line(a1, e1, a2, e2):
    """The point of the line a1 + s e1 closest to the line a2 + t e2 (unit, not parallel)."""
    r = sub(a1, a2)
    b = dot(e1, e2)
    s = (b * dot(e2, r) - dot(e1, r)) / (1.0 - b * b)
    return axpy(s, e1, a1)


@jit
def _segment_on_face(a, e, L, o, axes, h, k, rho, n, c):
    """Record a segment (first) against the face of the box (second) with outward normal n = ±a_k, at signed
    distance ρ: the witness on the face under the segment's end nearest the face, or, when the segment lies
    parallel to it, under the middle of its part over the face (the centroid of the touching region)."""
    f = axpy(h[k] if dot(n, axes[k]) > 0.0 else -h[k], axes[k], o)
    i, j = (k + 1) % 3, (k + 2) % 3
    slope = L * dot(e, n)
    if abs(slope) <= TIE_M:
        x_e = _contact_on_face(f, axes[i], axes[j], h[i], h[j], axpy(0.5 * L, e, a), 1, e, 0.5 * L, e, 0.0)
    else:
        x_e = _contact_on_face(f, axes[i], axes[j], h[i], h[j], a if slope > 0.0 else axpy(L, e, a), 0, e, 0.0,
                               e, 0.0)
    _store(c, rho, n, axpy(rho, n, x_e), x_e)
    _add_dir(c, True, axes[i], 0.0)
    _add_dir(c, True, axes[j], 0.0)


@jit
def _face_axis(n, axes):
    """k if the unit n is ±a_k to rounding (the contact is with a face of that box), else −1."""
    for k in range(3):
        if abs(dot(n, axes[k])) > 1.0 - 1e-12:
            return k
    return -1


@jit
def segment_box(a, e, L, o, axes, h, c):
    """Segment (first) and box (second): separating axes u ∈ {a_k, e × a_k}; apart → enumeration; overlapping →
    ρ = −min_u overlap(u), exact, with n = ±u the direction that moves the segment out. Witness on a box-normal
    axis: the segment's deepest end (its clipped middle when parallel to the face); on an e × a_k axis: the
    closest points of the segment's line and the box edge along a_k."""
    state = _SAT_START
    for k in range(6):
        u = _sat_axis(k, e, axes)
        pa = dot(u, a)
        pb = pa + L * dot(u, e)
        state = _sat_step(state, k, k >= 3, u, min(pa, pb), max(pa, pb), dot(u, o), _box_radius(axes, h, u))
    best_overlap, best_k, best_n, gap_max, gap_n = state
    if gap_max > 0.0:
        _segment_box_separated(a, e, L, o, axes, h, gap_n, c)
        n = (c[N], c[N + 1], c[N + 2])
        k = _face_axis(n, axes)
        if k >= 0 and abs(L * dot(e, n)) <= TIE_M:  # lying parallel over a face: the middle of the overlap
            _segment_on_face(a, e, L, o, axes, h, k, c[RHO], n, c)
        return
    if best_k < 3:
        _segment_on_face(a, e, L, o, axes, h, best_k, -best_overlap, best_n, c)
        return
    rho, n = -best_overlap, best_n
    k = best_k - 3
    edge = o  # the box edge along a_k that is extreme along +n
    for m in range(3):
        if m != k:
            edge = axpy(h[m] if dot(n, axes[m]) > 0.0 else -h[m], axes[m], edge)
    x_v = _line_line(a, e, edge, axes[k])
    _store(c, rho, n, x_v, axpy(-rho, n, x_v))
    _add_dir(c, False, e, 0.0)
    _add_dir(c, True, axes[k], 0.0)


@jit
def _box_box_axis(k, ax1, ax2):
    """Candidate axis k of two boxes: the first's normals, the second's, then a1_i × a2_j (k = 6 + 3i + j)."""
    if k < 3:
        return ax1[k]
    if k < 6:
        return ax2[k - 3]
    return cross(ax1[(k - 6) // 3], ax2[(k - 6) % 3])


@jit
def _box_on_face(o1, ax1, h1, o2, ax2, h2, first_face, k, rho, n, c):
    """Record two boxes (first, second) touching through a face, at signed distance ρ with n (from the second
    to the first): the face of the first (first_face, outward normal −n = ∓a1_k) or of the second (+n = ±a2_k)
    is the reference; the other box's support feature towards it (a vertex, or an edge or face on a tie) is
    clipped to the face and the witness put under its centroid."""
    i, j = (k + 1) % 3, (k + 2) % 3
    if first_face:
        f = axpy(-h1[k] if dot(n, ax1[k]) > 0.0 else h1[k], ax1[k], o1)
        centre, n_free, d1, l1, d2, l2 = _support(o2, ax2, h2, n)
        x_v = _contact_on_face(f, ax1[i], ax1[j], h1[i], h1[j], centre, n_free, d1, l1, d2, l2)
        _store(c, rho, n, x_v, axpy(-rho, n, x_v))
        _add_dir(c, False, ax1[i], 0.0)
        _add_dir(c, False, ax1[j], 0.0)
    else:
        f = axpy(h2[k] if dot(n, ax2[k]) > 0.0 else -h2[k], ax2[k], o2)
        centre, n_free, d1, l1, d2, l2 = _support(o1, ax1, h1, scale(n, -1.0))
        x_e = _contact_on_face(f, ax2[i], ax2[j], h2[i], h2[j], centre, n_free, d1, l1, d2, l2)
        _store(c, rho, n, axpy(rho, n, x_e), x_e)
        _add_dir(c, True, ax2[i], 0.0)
        _add_dir(c, True, ax2[j], 0.0)


@jit
def box_box(o1, ax1, h1, o2, ax2, h2, c, tmp):
    """Two boxes, first and second: the separating-axis test on 15 axes; apart → each edge of the first against
    the second, each vertex of the second against the first; overlapping → the smallest overlap (exact). Witness:
    on a face axis, the support feature of the other box clipped to the face (its centroid); on an edge-edge axis,
    the closest points of the two support edges."""
    state = _SAT_START
    for k in range(15):
        u = _box_box_axis(k, ax1, ax2)
        p1, r1 = dot(u, o1), _box_radius(ax1, h1, u)
        state = _sat_step(state, k, k >= 6, u, p1 - r1, p1 + r1, dot(u, o2), _box_radius(ax2, h2, u))
    best_overlap, best_k, best_n, gap_max, gap_n = state
    if gap_max > 0.0:
        c[RHO] = INF
        for k in range(3):  # the edges of the first box along a1_k against the second box
            i, j = (k + 1) % 3, (k + 2) % 3
            for corner in range(4):
                start = axpy(-h1[k], ax1[k], o1)
                start = axpy(h1[i] if corner & 1 else -h1[i], ax1[i], start)
                start = axpy(h1[j] if corner & 2 else -h1[j], ax1[j], start)
                _segment_box_separated(start, ax1[k], 2.0 * h1[k], o2, ax2, h2, gap_n, tmp)
                if tmp[RHO] < c[RHO]:
                    _copy(tmp, c)
        for corner in range(8):  # the vertices of the second box against the first
            v = combine(o2, ax2, (h2[0] if corner & 1 else -h2[0], h2[1] if corner & 2 else -h2[1],
                                  h2[2] if corner & 4 else -h2[2]))
            point_box(v, o1, ax1, h1, tmp)
            if tmp[RHO] < c[RHO]:
                _copy(tmp, c)
                swap_roles(c)
        n = (c[N], c[N + 1], c[N + 2])
        k2, k1 = _face_axis(n, ax2), _face_axis(n, ax1)
        if k2 >= 0 and _support(o1, ax1, h1, scale(n, -1.0))[1] > 0:  # an edge or face over the second's face
            _box_on_face(o1, ax1, h1, o2, ax2, h2, False, k2, c[RHO], n, c)
        elif k1 >= 0 and _support(o2, ax2, h2, n)[1] > 0:
            _box_on_face(o1, ax1, h1, o2, ax2, h2, True, k1, c[RHO], n, c)
        return
    rho, n = -best_overlap, best_n
    if best_k < 6:
        _box_on_face(o1, ax1, h1, o2, ax2, h2, best_k < 3, best_k % 3, rho, n, c)
        return
    i, j = (best_k - 6) // 3, (best_k - 6) % 3
    e1, e2 = o1, o2  # the support edges: the first's along a1_i extreme in −n, the second's along a2_j in +n
    for m in range(3):
        if m != i:
            e1 = axpy(-h1[m] if dot(n, ax1[m]) > 0.0 else h1[m], ax1[m], e1)
        if m != j:
            e2 = axpy(h2[m] if dot(n, ax2[m]) > 0.0 else -h2[m], ax2[m], e2)
    x_v = _line_line(e1, ax1[i], e2, ax2[j])
    _store(c, rho, n, x_v, axpy(-rho, n, x_v))
    _add_dir(c, False, ax1[i], 0.0)
    _add_dir(c, True, ax2[j], 0.0)


# --- funnels ---------------------------------------------------------------------------------------------------
@jit
def _cone_closest(x, o, axes, r_seat, r_mouth, depth):
    """The point of the funnel's mid-surface nearest to x. In the half plane through the axis, with axial and
    radial coordinates (ξ, r), the wall is the segment from (0, r_seat) to (depth, r_mouth) and the point is
    (ξ, r) = (a·(x − o), ‖(x − o)⊥‖); the 2-D closest point, rotated back about the axis, is the 3-D one.
    Returns (ψ, n, y, e_r, τ-interior, r_y, generator): the distance, unit normal (from the wall to x), the
    closest point, the radial unit vector (axes[1] on the axis), whether it lies inside the generator (not on
    a rim), its circle's radius and the unit generator direction."""
    d = sub(x, o)
    xi = dot(d, axes[0])
    ry, rz = dot(d, axes[1]), dot(d, axes[2])
    r = math.sqrt(ry * ry + rz * rz)
    e_r = axpy(rz / r, axes[2], scale(axes[1], ry / r)) if r > TINY else axes[1]
    g_xi, g_r = depth, r_mouth - r_seat
    ell = math.sqrt(g_xi * g_xi + g_r * g_r)
    g_xi, g_r = g_xi / ell, g_r / ell
    tau = (xi * g_xi + (r - r_seat) * g_r)
    interior = 0.0 < tau < ell
    tau = clamp(tau, 0.0, ell)
    q_xi, q_r = tau * g_xi, r_seat + tau * g_r
    D_xi, D_r = xi - q_xi, r - q_r
    psi = math.sqrt(D_xi * D_xi + D_r * D_r)
    if psi > TINY:
        n_xi, n_r = D_xi / psi, D_r / psi
    else:  # on the wall: the wall's normal on the outer side
        n_xi, n_r = -g_r, g_xi
    n = axpy(n_r, e_r, scale(axes[0], n_xi))
    y = axpy(q_r, e_r, axpy(q_xi, axes[0], o))
    generator = axpy(g_r, e_r, scale(axes[0], g_xi))
    return psi, n, y, e_r, interior, q_r, generator


@jit
def point_cone(x, o, axes, r_seat, r_mouth, depth, c):
    """Point x (first) and the funnel's mid-surface (second), exact. The wall's directions: its generator (if the
    closest point is inside it) and the hoop tangent a × e_r, whose circle of radius r_y curves the wall:
    nᵀ∂²Δ/∂s² = n·e_r / r_y (Δ = x − y, arc length s along the hoop). On the axis every point of a circle is as
    close: the wall is not differentiable there, e_r = axes[1] is taken."""
    psi, n, y, e_r, interior, q_r, generator = _cone_closest(x, o, axes, r_seat, r_mouth, depth)
    _store(c, psi, n, x, y)
    if interior:
        _add_dir(c, True, generator, 0.0)
    if q_r > 1e-12:
        _add_dir(c, True, cross(axes[0], e_r), dot(n, e_r) / q_r)


@jit
def _cone_slope(s, a, e, o, axes, r_seat, r_mouth, depth):
    """(ψ, dψ/ds = n·e) at the point a + s e."""
    psi, n, _, _, _, _, _ = _cone_closest(axpy(s, e, a), o, axes, r_seat, r_mouth, depth)
    return psi, dot(n, e)


@jit
def _bisect_slope(lo, hi, a, e, o, axes, r_seat, r_mouth, depth):
    """The stationary point in [lo, hi] of ψ(a + s e) where dψ/ds turns from − (at lo) to + (at hi), to
    rounding; returns (s, ψ(s))."""
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _cone_slope(mid, a, e, o, axes, r_seat, r_mouth, depth)[1] < 0.0:
            lo = mid
        else:
            hi = mid
    mid = 0.5 * (lo + hi)
    return mid, _cone_slope(mid, a, e, o, axes, r_seat, r_mouth, depth)[0]


@jit
def segment_cone(a, e, L, o, axes, r_seat, r_mouth, depth, c):
    """Segment (first) and funnel (second): s* = argmin ψ(a + s e) over s ∈ [0, L]. The candidates are the local
    minima that the CONE_SAMPLES samples bracket (dψ/ds = n·e from − to + between two samples, refined by
    bisection to rounding) and the clamped ends (s = 0 rising, s = L falling). If none beats the best sample, a
    minimum hides next to it (ψ falls from it towards a neighbour it is not above): the interval towards that
    neighbour is scanned in 16 steps for the slope's turn, then bisected. See the module docstring for the error
    bound."""
    if L <= 0.0:
        point_cone(a, o, axes, r_seat, r_mouth, depth, c)
        return
    h = L / (CONE_SAMPLES - 1)
    best, s_best = INF, 0.0  # the best candidate
    sample, s_sample, slope_sample = INF, 0.0, 0.0  # the best sample
    prev_slope = 0.0
    for k in range(CONE_SAMPLES):
        s = L if k == CONE_SAMPLES - 1 else k * h
        psi, slope = _cone_slope(s, a, e, o, axes, r_seat, r_mouth, depth)
        if psi < sample:
            sample, s_sample, slope_sample = psi, s, slope
        clamped_end = (k == 0 and slope >= 0.0) or (k == CONE_SAMPLES - 1 and slope < 0.0)
        if clamped_end and psi < best:
            best, s_best = psi, s
        if k > 0 and prev_slope < 0.0 <= slope:
            s_min, value = _bisect_slope(s - h, s, a, e, o, axes, r_seat, r_mouth, depth)
            if value < best:
                best, s_best = value, s_min
        prev_slope = slope
    if best > sample:  # scan from the best sample in the direction in which ψ falls
        step = h / 16.0 if slope_sample < 0.0 else -h / 16.0
        s0 = s_sample
        for _ in range(16):
            s1 = min(max(s0 + step, 0.0), L)
            slope1 = _cone_slope(s1, a, e, o, axes, r_seat, r_mouth, depth)[1]
            if (slope1 >= 0.0) == (step > 0.0):  # the slope turned between s0 and s1
                lo, hi = (s0, s1) if step > 0.0 else (s1, s0)
                s_min, value = _bisect_slope(lo, hi, a, e, o, axes, r_seat, r_mouth, depth)
                if value < best:
                    best, s_best = value, s_min
                break
            if s1 == 0.0 or s1 == L:  # the end, still falling: a clamped minimum
                value = _cone_slope(s1, a, e, o, axes, r_seat, r_mouth, depth)[0]
                if value < best:
                    best, s_best = value, s1
                break
            s0 = s1
    s = s_best if best <= sample else s_sample
    point_cone(axpy(s, e, a), o, axes, r_seat, r_mouth, depth, c)
    if 0.0 < s < L:
        _add_dir(c, False, e, 0.0)


# --- every pair ------------------------------------------------------------------------------------------------
@jit
def core_contact(kind_v, p_v, axes_v, par_v, kind_e, p_e, axes_e, par_e, c, tmp):
    """The contact record of a vehicle shape and an environment shape given their world poses (origin p, axes =
    the columns of R_world_shape as tuples) and parameters (the packed SHAPE_PARAMS); returns (r_v, r_e), the
    radii by which the cores are inflated, so that d = ρ − r_v − r_e. ``tmp`` is a second record (scratch).
    Raises for a pair without an algorithm (a box against a funnel)."""
    r_v, r_e = 0.0, 0.0
    if kind_v == KIND_CAPSULE:
        r_v = par_v[0]
        a_v, L_v = axpy(-par_v[1], axes_v[0], p_v), 2.0 * par_v[1]
    elif kind_v == KIND_SPHERE:
        r_v = par_v[0]
        a_v, L_v = p_v, 0.0
    else:
        a_v, L_v = p_v, 0.0
    if kind_e == KIND_CAPSULE:
        r_e = par_e[0]
        a_e, L_e = axpy(-par_e[1], axes_e[0], p_e), 2.0 * par_e[1]
    else:
        a_e, L_e = p_e, 0.0
        if kind_e == KIND_SPHERE:
            r_e = par_e[0]
        elif kind_e == KIND_CONE:
            r_e = 0.5 * par_e[3]
    h_v = (par_v[0], par_v[1], par_v[2])
    h_e = (par_e[0], par_e[1], par_e[2])
    if kind_v == KIND_SPHERE:
        if kind_e == KIND_SPHERE:
            point_point(p_v, p_e, c)
        elif kind_e == KIND_CAPSULE:
            point_segment(p_v, a_e, axes_e[0], L_e, c)
        elif kind_e == KIND_BOX:
            point_box(p_v, p_e, axes_e, h_e, c)
        elif kind_e == KIND_PLANE:
            point_plane(p_v, p_e, axes_e, c)
        else:
            point_cone(p_v, p_e, axes_e, par_e[0], par_e[1], par_e[2], c)
    elif kind_v == KIND_CAPSULE:
        if kind_e == KIND_SPHERE:
            point_segment(p_e, a_v, axes_v[0], L_v, c)
            swap_roles(c)
        elif kind_e == KIND_CAPSULE:
            segment_segment(a_v, axes_v[0], L_v, a_e, axes_e[0], L_e, c)
        elif kind_e == KIND_BOX:
            segment_box(a_v, axes_v[0], L_v, p_e, axes_e, h_e, c)
        elif kind_e == KIND_PLANE:
            segment_plane(a_v, axes_v[0], L_v, p_e, axes_e, c)
        else:
            segment_cone(a_v, axes_v[0], L_v, p_e, axes_e, par_e[0], par_e[1], par_e[2], c)
    elif kind_v == KIND_BOX:
        if kind_e == KIND_SPHERE:
            point_box(p_e, p_v, axes_v, h_v, c)
            swap_roles(c)
        elif kind_e == KIND_CAPSULE:
            segment_box(a_e, axes_e[0], L_e, p_v, axes_v, h_v, c)
            swap_roles(c)
        elif kind_e == KIND_BOX:
            box_box(p_v, axes_v, h_v, p_e, axes_e, h_e, c, tmp)
        elif kind_e == KIND_PLANE:
            box_plane(p_v, axes_v, h_v, p_e, axes_e, c)
        else:
            raise ValueError("a box on the vehicle against a funnel (Cone) has no distance algorithm")
    else:
        raise ValueError("a vehicle shape must be a sphere, a capsule or a box")
    return r_v, r_e


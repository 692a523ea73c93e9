"""Compliant contact between the vehicle's shapes and static environment bodies, and the plant step with it
(docs/geometry.md §3).

**Contact points.** A pair (vehicle shape, environment body) touches where its signed distance d < 0; the
penetration is δ = −d. Against a plane, every point of a shape's manifold counts on its own, so that a body lying
on a plane rests on several points: a capsule's two end spheres, a box's eight vertices, a sphere's centre (their
smallest distance is the pair's exact distance). Against any other body, the pair's closest features
(:func:`uvms.geometry.narrow.core_contact`) give one point. The force acts at the middle of the two surface
witnesses (w_v + w_e)/2, on the vehicle's material point there.

**Normal force (Hunt and Crossley 1975).** F_n = k δⁿ (1 + d_HC δ̇), clamped at F_n ≥ 0 (contact never pulls),
with k the stiffness [N/mⁿ], n the exponent (1 linear, 3/2 Hertz) and d_HC the dissipation [s/m]. For a point
mass (any mass, any k and n) the restitution e of an impact at speed v₀ solves

    G(−e v₀) = G(v₀),   G(v) = v/d_HC − ln(1 + d_HC v)/d_HC²

(:func:`restitution`), about e ≈ 1 − (2/3) d_HC v₀ for small d_HC v₀: e depends on the speed, as measured for
real impacts, and δ̇ = 0 at first touch, so the force starts from zero.

**Friction.** Regularized Coulomb: F_t = −μ F_n v_t / max(‖v_t‖, v_s), with v_t the tangential velocity of the
vehicle's point and v_s the stiction speed. Below v_s the friction is viscous (a body held by friction creeps at
‖v_t‖ = v_s · (pull / μF_n) < v_s); above it, it is Coulomb's μF_n against the slip.

**Generalized force.** τ_c = Σ_points J_p(x)ᵀ F, with J_p the world-frame linear Jacobian of the vehicle's
material point x (:func:`uvms.geometry.distance.point_normal_jacobian` with the force in place of the normal): the
convention of τ (base wrench in the base frame, then joint torques), so that Fᵀẋ = τ_cᵀζ.

**Integration.** Far from contact the plant step is the one without contact: the same RK4 substeps, the same
bits. A control period starts in *contact mode* when some hull clearance is below the distance its points can
travel in two periods (``near_contact``); then the period is integrated in RK4 substeps of at most the contact
step h_c (1 ms by default), each stage evaluating the contact forces at its own state, so that the contact force
is integrated to RK4's order. At k = 1e5 N/m against a link's 20-60 kg of effective mass, ω h_c ≤ 0.07
(RK4's stability limit is 2.8).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uvms.dynamics.integrator import delta_dot, rk4_combine, rk4_stage, rk4_workspace
from uvms.dynamics.kernels import forward_dynamics_into, kinematics_into
from uvms.errors import ConfigError
from uvms.geometry.distance import (
    OMEGA,
    P_DOT,
    pair_lower_bound,
    pair_workspace,
    point_normal_jacobian,
    shape_axes,
    shape_origin,
    shape_params,
    workspace_views,
    world_motion_into,
)
from uvms.geometry.narrow import RHO, X_E, X_V, core_contact, point_plane
from uvms.geometry.narrow import N as NORMAL
from uvms.geometry.vec3 import add, axpy, cross, dot, norm
from uvms.model import layout as K
from uvms.model.shapes import PlacedShape, pack_shapes
from uvms.records import record
from uvms.spatial import FALSE, TRUE, jit

# a material row: one per environment body
MAT_K, MAT_EXPONENT, MAT_DISSIPATION, MAT_FRICTION, MAT_STICTION = range(5)
MATERIAL_WIDTH = 5
# the contact state of one environment body (a row of `stats`)
CLEARANCE = 0  # smallest signed distance of the vehicle's shapes to the body [m] (+inf: none examined)
FORCE = 1  # 1..3: total contact force of the body on the vehicle (world) [N]
POINTS = 4  # contact points with a positive normal force
PRESSURE = 5  # 5..7: Σ f_n·x over the contact points (world) [N m]; over NORMAL_SUM, the centre of pressure
NORMAL_SUM = 8  # Σ f_n, the normal forces of the contact points [N]
STATS_WIDTH = 9
# what a run accumulates per environment body (a row of `acc`)
ACC_CLEARANCE, ACC_MAX_FORCE, ACC_TIME = 0, 1, 2
ACC_WIDTH = 3
GUARD_M = 0.005  # the contact-mode margin beyond the distance the hull's points can travel in two periods

ContactProgram = record("ContactProgram", "vehicle bodies materials enabled substeps reach_m", """The contact of a
plant as the kernels take it: the vehicle's shape rows and the environment bodies' (:func:`uvms.model.shapes.
pack_shapes`), one material row per body, whether contact forces act (off: the clearances are still measured),
the RK4 substeps of a control period in contact mode, and ``reach_m``, a bound on the distance of any vehicle
shape point from the base origin along the chain (it turns rates into point speeds for :func:`near_contact`).""")


@dataclass(frozen=True)
class Material:
    """The contact of the vehicle's skin with one environment body (docs/geometry.md §3): Hunt–Crossley stiffness
    [N/mⁿ] and dissipation [s/m], exponent n, Coulomb friction μ and stiction speed [m/s]."""

    stiffness_N_m: float = 5e4
    dissipation_s_m: float = 1.0
    friction: float = 0.5
    stiction_speed_m_s: float = 0.01
    exponent: float = 1.0

    def __post_init__(self):
        for name in ("stiffness_N_m", "stiction_speed_m_s", "exponent"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"material.{name}", f"must be a finite number > 0, got {value!r}")
        for name in ("dissipation_s_m", "friction"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"material.{name}", f"must be a finite number ≥ 0, got {value!r}")

    def row(self) -> tuple[float, ...]:
        return (self.stiffness_N_m, self.exponent, self.dissipation_s_m, self.friction, self.stiction_speed_m_s)


def restitution(dissipation_s_m: float, impact_speed_m_s: float) -> float:
    """The coefficient of restitution of a Hunt–Crossley impact, G(−e v₀) = G(v₀) (module docstring), for a point
    mass at the impact speed v₀ (independent of the mass, of k and of the exponent)."""
    d, v0 = float(dissipation_s_m), float(impact_speed_m_s)
    if d == 0.0 or v0 == 0.0:
        return 1.0
    x0 = d * v0
    target = x0 - math.log1p(x0)  # d² G(v₀)
    lo, hi = 0.0, 1.0 / x0  # e ∈ (0, 1/(d v₀)): G(−e v₀) grows from 0 to ∞ over it
    for _ in range(200):
        e = 0.5 * (lo + hi)
        if -e * x0 - math.log1p(-e * x0) < target:
            lo = e
        else:
            hi = e
    return 0.5 * (lo + hi)


@dataclass(frozen=True, eq=False)
class ContactModel:
    """The contact between a vehicle's shapes and static bodies: the shapes packed once, a material per body,
    whether contact forces act (``enabled``; off, the distances are still measured) and the contact step h_c.

    ``reach_m`` bounds the distance of any vehicle shape point from the base origin along the chain (it turns
    rates into point speeds for :func:`near_contact`)."""

    vehicle_shapes: tuple[PlacedShape, ...]
    bodies: tuple[PlacedShape, ...]
    materials: tuple[Material, ...]
    n_bodies: int
    enabled: bool = True
    dt_s: float = 0.001
    reach_m: float = 0.0

    def __post_init__(self):
        if len(self.materials) != len(self.bodies):
            raise ConfigError("contact.materials", f"{len(self.materials)} materials for {len(self.bodies)} bodies",
                              "one per body")
        if not (math.isfinite(self.dt_s) and self.dt_s > 0.0):
            raise ConfigError("contact.dt_s", f"must be a finite number > 0, got {self.dt_s!r}", "e.g. 0.001 s")
        for placed in self.bodies:
            if placed.link is not None:
                raise ConfigError(f"body {placed.name!r}", "environment bodies are fixed in the world", "link=None")
            if placed.shape.kind == K.KIND_CONE and any(s.shape.kind == K.KIND_BOX for s in self.vehicle_shapes):
                raise ConfigError(f"body {placed.name!r}", "a box on the vehicle against a funnel has no distance "
                                  "algorithm", "spheres or capsules on the vehicle")
        object.__setattr__(self, "vehicle_rows", pack_shapes(self.vehicle_shapes, self.n_bodies))
        object.__setattr__(self, "body_rows", pack_shapes(self.bodies))
        mats = np.array([m.row() for m in self.materials], dtype=float).reshape(-1, MATERIAL_WIDTH)
        mats.setflags(write=False)
        object.__setattr__(self, "material_rows", mats)

    @classmethod
    def of(cls, model, bodies: Sequence[PlacedShape], materials: Sequence[Material],
           extra_shapes: Sequence[PlacedShape] = (), **options) -> ContactModel:
        """The contact of ``model``'s own collision shapes (its vehicle file's hull and shapes, and
        ``extra_shapes``) with ``bodies``."""
        shapes = tuple(model.description.shapes) + tuple(extra_shapes)
        reach = sum(link.length_m for link in model.description.links) + max(
            (s.shape.bounding_radius_m() + float(np.linalg.norm(s.position_m)) for s in shapes), default=0.0)
        return cls(shapes, tuple(bodies), tuple(materials), model.n_bodies, reach_m=reach, **options)

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(b.name for b in self.bodies)

    def substeps(self, period_s: float) -> int:
        """RK4 substeps of a control period in contact mode (h ≤ h_c)."""
        return max(1, math.ceil(period_s / self.dt_s - 1e-9))

    def program(self, period_s: float) -> ContactProgram:
        """The record the kernels take, for control periods of ``period_s``."""
        return ContactProgram(self.vehicle_rows, self.body_rows, self.material_rows, bool(self.enabled),
                              int(self.substeps(period_s)), float(self.reach_m))


# --------------------------------------------------------------------------------------------------------------
# kernels
# --------------------------------------------------------------------------------------------------------------
@jit
def contact_workspace(n_bodies, nv):
    """Scratch of :func:`contact_pass`: the distance workspace, then one Jacobian row."""
    return np.zeros(pair_workspace(n_bodies).shape[0] + nv)


@jit
def _point_force(ints, R_w, p_w, motion, b, x, n, depth, material, jrow, tau, stats, j):
    """Add the force of one contact point (vehicle body b at world point x, unit normal n towards the vehicle,
    penetration ``depth`` > 0) to τ and to body j's stats; returns its normal force."""
    r = (x[0] - p_w[b, 0], x[1] - p_w[b, 1], x[2] - p_w[b, 2])
    w = (motion[b, OMEGA], motion[b, OMEGA + 1], motion[b, OMEGA + 2])
    v = add((motion[b, P_DOT], motion[b, P_DOT + 1], motion[b, P_DOT + 2]), cross(w, r))
    vn = dot(n, v)
    fn = material[MAT_K] * depth ** material[MAT_EXPONENT] * (1.0 - material[MAT_DISSIPATION] * vn)
    if not fn > 0.0:
        return 0.0
    vt = (v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2])
    slip = material[MAT_FRICTION] * fn / max(norm(vt), material[MAT_STICTION])
    F = (fn * n[0] - slip * vt[0], fn * n[1] - slip * vt[1], fn * n[2] - slip * vt[2])
    point_normal_jacobian(ints, R_w, p_w, motion, b, x, F, jrow, 0, 0, 0)
    for c in range(tau.shape[0]):
        tau[c] += jrow[0, 0, c]
    for a in range(3):
        stats[j, FORCE + a] += F[a]
        stats[j, PRESSURE + a] += fn * x[a]
    stats[j, POINTS] += 1.0
    stats[j, NORMAL_SUM] += fn
    return fn


@jit
def contact_pass(body, ints, vehicle, bodies, materials, forces, q, zeta, exact, ws, tau, stats):
    """The contact state at (q, ζ): per environment body j, ``stats[j]`` = [clearance, force (3), points, Σ f_n·x
    (3), Σ f_n] (:data:`CLEARANCE` … :data:`NORMAL_SUM`); with
    ``forces``, τ += τ_c (the generalized contact force).

    ``exact``: the clearance of every body is its exact smallest distance to the vehicle's shapes
    (:func:`_clearances`); otherwise only penetrating pairs are examined and a body that none touches reads +inf.
    The forces come from the penetrating pairs, in the order of the vehicle's shapes (:func:`_penetrations`).
    ``ws``: :func:`contact_workspace`."""
    nv = zeta.shape[0]
    R_w, R_rel, p_w, motion, c, tmp, _ = workspace_views(ws, ints[0])
    jrow = ws[ws.shape[0] - nv:].reshape((1, 1, nv))
    for j in range(bodies.shape[0]):
        stats[j, CLEARANCE] = math.inf
        for a in range(1, STATS_WIDTH):
            stats[j, a] = 0.0
    if vehicle.shape[0] == 0 or bodies.shape[0] == 0:
        return
    kinematics_into(body, ints, q, R_w, p_w, R_rel)
    if exact:
        _clearances(vehicle, bodies, R_w, p_w, c, tmp, stats)
    if forces or not exact:
        _penetrations(body, ints, vehicle, bodies, materials, forces, zeta, R_w, p_w, motion, c, tmp, jrow, tau,
                      stats)


@jit
def _clearances(vehicle, bodies, R_w, p_w, c, tmp, stats):
    """Each environment body's exact clearance into ``stats[:, CLEARANCE]``: its pairs examined in the order of
    their lower bounds (:func:`~uvms.geometry.distance.pair_lower_bound`), up to the first whose bound is not
    below the best distance so far (every later pair's is not either), so that usually one pair per body is
    computed exactly."""
    n = vehicle.shape[0]
    bound = np.empty(n)
    for j in range(bodies.shape[0]):
        p_e = shape_origin(bodies, j, R_w, p_w)
        for i in range(n):
            bound[i] = pair_lower_bound(bodies, j, shape_origin(vehicle, i, R_w, p_w), vehicle[i, K.SHAPE_BOUND],
                                        p_e)
        for _ in range(n):
            i = 0
            for r in range(1, n):
                if bound[r] < bound[i]:
                    i = r
            if not bound[i] < stats[j, CLEARANCE]:
                break
            bound[i] = math.inf
            d = _pair_distance(vehicle, i, bodies, j, R_w, p_w, c, tmp)
            stats[j, CLEARANCE] = min(stats[j, CLEARANCE], d)


@jit
def _pair_distance(vehicle, i, bodies, j, R_w, p_w, c, tmp):
    """The signed distance of vehicle shape i and environment body j (against a plane: the smallest over the
    shape's manifold, as :func:`_penetrations` takes it)."""
    p_v = shape_origin(vehicle, i, R_w, p_w)
    axes_v = shape_axes(vehicle, i, R_w)
    par_v = shape_params(vehicle, i)
    kind_v = int(vehicle[i, K.SHAPE_KIND])
    p_e = shape_origin(bodies, j, R_w, p_w)
    axes_e = shape_axes(bodies, j, R_w)
    if int(bodies[j, K.SHAPE_KIND]) == K.KIND_PLANE:
        d = math.inf
        for m in range(_manifold_count(kind_v)):
            point_plane(_manifold_point(kind_v, p_v, axes_v, par_v, m), p_e, axes_e, c)
            d = min(d, c[RHO] - (par_v[0] if kind_v != K.KIND_BOX else 0.0))
        return d
    r_v, r_e = core_contact(kind_v, p_v, axes_v, par_v, int(bodies[j, K.SHAPE_KIND]), p_e, axes_e,
                            shape_params(bodies, j), c, tmp)
    return c[RHO] - r_v - r_e


@jit
def _manifold_count(kind_v):
    """The points of a vehicle shape's manifold against a plane: a capsule's two end spheres' centres, a box's
    eight vertices, a sphere's centre."""
    return 2 if kind_v == K.KIND_CAPSULE else (8 if kind_v == K.KIND_BOX else 1)


@jit
def _manifold_point(kind_v, p_v, axes_v, par_v, m):
    """Point m of a vehicle shape's manifold (:func:`_manifold_count`), world."""
    x = p_v
    if kind_v == K.KIND_CAPSULE:
        x = axpy(par_v[1] if m == 1 else -par_v[1], axes_v[0], p_v)
    elif kind_v == K.KIND_BOX:
        for a in range(3):
            x = axpy(par_v[a] if (m >> a) & 1 else -par_v[a], axes_v[a], x)
    return x


@jit
def _penetrations(body, ints, vehicle, bodies, materials, forces, zeta, R_w, p_w, motion, c, tmp, jrow, tau, stats):
    """The pairs whose lower bound is negative, in the order of the vehicle's shapes: the clearance of each
    (folded into ``stats[:, CLEARANCE]``) and, with ``forces``, the force of each penetrating point into τ and
    ``stats`` (:func:`_point_force`). (The pair's work stays inline here: as a function of its twenty arguments,
    numba's call made the pass four times slower.)"""
    moving = False
    for i in range(vehicle.shape[0]):
        b = int(vehicle[i, K.SHAPE_BODY])
        kind_v = int(vehicle[i, K.SHAPE_KIND])
        p_v = shape_origin(vehicle, i, R_w, p_w)
        par_v = shape_params(vehicle, i)
        axes_v = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        posed = False
        for j in range(bodies.shape[0]):
            p_e = shape_origin(bodies, j, R_w, p_w)
            if not pair_lower_bound(bodies, j, p_v, vehicle[i, K.SHAPE_BOUND], p_e) < 0.0:
                continue
            if not posed:
                axes_v = shape_axes(vehicle, i, R_w)
                posed = True
            axes_e = shape_axes(bodies, j, R_w)
            kind_e = int(bodies[j, K.SHAPE_KIND])
            if kind_e == K.KIND_PLANE:  # the shape's manifold: capsule ends, box vertices, sphere centre
                r_v = par_v[0] if kind_v != K.KIND_BOX else 0.0
                for m in range(_manifold_count(kind_v)):
                    x = _manifold_point(kind_v, p_v, axes_v, par_v, m)
                    point_plane(x, p_e, axes_e, c)
                    d = c[RHO] - r_v
                    stats[j, CLEARANCE] = min(stats[j, CLEARANCE], d)
                    if forces and d < 0.0:
                        if not moving:
                            world_motion_into(body, ints, R_w, p_w, zeta, motion)
                            moving = True
                        n = (c[NORMAL], c[NORMAL + 1], c[NORMAL + 2])
                        point = axpy(-0.5 * (c[RHO] + r_v), n, x)  # midway between the surface witnesses
                        _point_force(ints, R_w, p_w, motion, b, point, n, -d, materials[j], jrow, tau, stats, j)
                continue
            r_v, r_e = core_contact(kind_v, p_v, axes_v, par_v, kind_e, p_e, axes_e, shape_params(bodies, j), c,
                                    tmp)
            d = c[RHO] - r_v - r_e
            stats[j, CLEARANCE] = min(stats[j, CLEARANCE], d)
            if forces and d < 0.0:
                if not moving:
                    world_motion_into(body, ints, R_w, p_w, zeta, motion)
                    moving = True
                n = (c[NORMAL], c[NORMAL + 1], c[NORMAL + 2])
                h = 0.5 * (r_e - r_v)  # (w_v + w_e)/2 = (x_v + x_e)/2 + (r_e − r_v)/2 n
                point = (0.5 * (c[X_V] + c[X_E]) + h * n[0], 0.5 * (c[X_V + 1] + c[X_E + 1]) + h * n[1],
                         0.5 * (c[X_V + 2] + c[X_E + 2]) + h * n[2])
                _point_force(ints, R_w, p_w, motion, b, point, n, -d, materials[j], jrow, tau, stats, j)


@jit
def near_contact(contact, zeta, period, stats):
    """Whether a control period must run in contact mode: contact forces act and some body's clearance (the
    exact ``stats`` at the period's start) is below the distance a vehicle point can travel in two periods,
    ‖v‖ + (‖ω‖ + Σ|θ̇|)·reach per unit time, plus GUARD_M."""
    if not contact.enabled or contact.bodies.shape[0] == 0:
        return False
    turn = math.sqrt(zeta[3] ** 2 + zeta[4] ** 2 + zeta[5] ** 2)
    for j in range(6, zeta.shape[0]):
        turn += abs(zeta[j])
    speed = math.sqrt(zeta[0] ** 2 + zeta[1] ** 2 + zeta[2] ** 2) + turn * contact.reach_m
    guard = 2.0 * period * speed + GUARD_M
    for j in range(contact.bodies.shape[0]):
        if stats[j, CLEARANCE] < guard:
            return True
    return False


ContactRolloutWorkspace = record("ContactRolloutWorkspace", "rk4 contact tau_stage scratch", """The scratch of
:func:`contact_rollout`: an RK4 step's (:func:`~uvms.dynamics.integrator.rk4_workspace`), the contact pass's
(:func:`contact_workspace`), the generalized force of a stage (nv) and the contact state of the stages after
the first (one row per body).""")


@jit
def rk4_contact_into(model, contact, ws, q, zeta, tau, dt, stats):
    """One RK4 step of (q, ζ) under the held τ plus the contact force of each stage's own state; ``stats`` gets
    the contact state at the step's start (:func:`contact_pass`, penetrating pairs only); ``ws``:
    :data:`ContactRolloutWorkspace`."""
    body, ints, vc = model.body, model.ints, model.current
    aba_ws, acc, vel, delta, z_stage, zr = ws.rk4
    tau_stage = ws.tau_stage
    for r in range(zeta.shape[0]):
        delta[r] = 0.0
        z_stage[r] = zeta[r]
    q_stage = q
    for k in range(4):
        for r in range(zeta.shape[0]):
            tau_stage[r] = tau[r]
        contact_pass(body, ints, contact.vehicle, contact.bodies, contact.materials, TRUE, q_stage, z_stage, FALSE,
                     ws.contact, tau_stage, stats if k == 0 else ws.scratch)
        forward_dynamics_into(body, ints, vc, q_stage, z_stage, tau_stage, aba_ws, zr, acc[k])
        delta_dot(delta, z_stage, vel[k])
        if k < 3:
            q_stage = rk4_stage(q, zeta, delta, z_stage, vel, acc, k, dt)
    return rk4_combine(q, zeta, delta, vel, acc, dt)


@jit
def accumulate(acc, stats, h):
    """Fold one contact state into a run's accumulators (one row per body, then one for all of them): the
    smallest clearance, the largest total force of a body, and ``h`` of time in contact for a body that pushes
    (the last row: for any body)."""
    n = stats.shape[0]
    touching = False
    for j in range(n):
        force = math.sqrt(stats[j, FORCE] ** 2 + stats[j, FORCE + 1] ** 2 + stats[j, FORCE + 2] ** 2)
        for row in (j, n):
            acc[row, ACC_CLEARANCE] = min(acc[row, ACC_CLEARANCE], stats[j, CLEARANCE])
            acc[row, ACC_MAX_FORCE] = max(acc[row, ACC_MAX_FORCE], force)
        if stats[j, POINTS] > 0.0:
            acc[j, ACC_TIME] += h
            touching = True
    if touching:
        acc[n, ACC_TIME] += h


@jit
def contact_rollout(model, contact, q, zeta, tau, h, n_steps, acc):
    """``n_steps`` RK4 steps of ``h`` with contact (:func:`rk4_contact_into`) for the model's arrays
    (:data:`~uvms.model.vehicle.ModelArrays`), folding each step's contact state into ``acc``; returns (q, ζ,
    base positions after each step)."""
    nv = zeta.shape[0]
    nb, n_env = model.ints[0], contact.bodies.shape[0]
    ws = ContactRolloutWorkspace(rk4_workspace(nb, nv), contact_workspace(nb, nv), np.empty(nv),
                                 np.empty((n_env, STATS_WIDTH)))
    stats = np.empty((n_env, STATS_WIDTH))
    path = np.empty((n_steps, 3))
    for s in range(n_steps):
        q, zeta = rk4_contact_into(model, contact, ws, q, zeta, tau, h, stats)
        accumulate(acc, stats, h)
        for r in range(3):
            path[s, r] = q[r]
    return q, zeta, path


@jit
def contact_state(body, ints, contact, q, zeta, stats, ws):
    """The exact contact state at (q, ζ) (:func:`contact_pass` with every body's clearance; the forces only when
    contact is enabled) into ``stats``; ``ws`` = (:func:`contact_workspace`, a vector of nv) from
    :func:`contact_state_workspace`."""
    c_ws, tau = ws
    for r in range(tau.shape[0]):
        tau[r] = 0.0
    contact_pass(body, ints, contact.vehicle, contact.bodies, contact.materials, contact.enabled, q, zeta, TRUE,
                 c_ws, tau, stats)


@jit
def contact_state_workspace(n_bodies, nv):
    """The scratch of :func:`contact_state` (allocate it once, outside a loop of periods)."""
    return contact_workspace(n_bodies, nv), np.zeros(nv)

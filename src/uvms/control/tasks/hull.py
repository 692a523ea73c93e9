"""The hull's distance to an environment body as one scalar task (docs/geometry.md §1–2, docs/controller.md §12).

σ is the signed distance of the whole vehicle (its collision shapes, one capsule per link by default) to one static
body, through a **smooth minimum** over the pairs (vehicle shape i, body):

    σ = m − s log Σᵢ exp(−(σᵢ − m)/s),   m = minᵢ σᵢ,   s = ``softness_m`` = 1/κ,

with each σᵢ, Jᵢ and J̇ᵢζ from :func:`uvms.geometry.distance.pair_distances`. It is conservative, never above the
true minimum and at most s log N below it (N pairs; two links that share a joint sphere are within s log 2), and
it is as smooth as the pairs are: where the closest link changes, σ, its Jacobian J = Σ wᵢ Jᵢ (wᵢ the softmax
weights) and J̇ζ stay continuous, so the set-based layer sees no step. Its J̇ζ follows from ẇᵢ = −κ wᵢ(σ̇ᵢ − σ̇):

    J̇ζ = Σ wᵢ J̇ᵢζ − κ Σ wᵢ (σ̇ᵢ − σ̇)²,   σ̇ᵢ = Jᵢζ,  σ̇ = Jζ.

``softness_m = 0`` is the exact minimum: the closest pair's σᵢ, Jᵢ and J̇ᵢζ (J jumps where the closest link
changes; kept for comparison, docs/controller.md §12 measures both).

Only the pairs that can weigh are computed: a pair whose lower bound is beyond the nearest pair's upper bound by
:data:`NEGLIGIBLE` softnesses (weight below e⁻⁴⁰ of the nearest's) is left out, far links and all.

Against a **plane** (the seabed: an altitude task) a capsule's distance is that of its lower end sphere, so its
Jacobian would jump as the link passes through horizontal; the task then probes each capsule's two end spheres
instead (the contact manifold of :mod:`uvms.geometry.contact`), whose smooth minimum is smooth through it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uvms.control.tasks.base import ScalarDistanceTask
from uvms.dynamics.kernels import kinematics_into
from uvms.geometry.distance import (
    PAIR_DISTANCE,
    PAIR_JACOBIAN,
    PAIR_JDOT_ZETA,
    nearest_upper_bound,
    pair_workspace,
    posed_pair_distances,
    workspace_views,
)
from uvms.model import layout as K
from uvms.model.shapes import PlacedShape, Sphere, pack_shapes
from uvms.spatial import jit

HULL_HEADER = 3  # the task's floats in a compiled program: [softness, n vehicle rows, n body rows, rows...]


@jit
def smooth_minimum(pairs, rows, zeta, softness, J, J_dot):
    """(σ, J̇ζ, closest pair index) of the smooth minimum over ``pairs`` (the output of ``pair_distances``, shape
    (nV, nE, width)); J (nv) is filled in place, and with the pairs' J̇ rows ``rows`` (nV, nE, nv; empty: skipped)
    also J̇ = Σ wᵢ J̇ᵢ − κ Σ wᵢ (σ̇ᵢ − σ̇) Jᵢ into ``J_dot``. ``softness`` 0: the exact minimum."""
    nV, nE = pairs.shape[0], pairs.shape[1]
    nv = J.shape[0]
    with_rows = rows.shape[0] > 0
    m = math.inf
    best = 0
    for i in range(nV):
        for j in range(nE):
            d = pairs[i, j, PAIR_DISTANCE]
            if d < m:
                m = d
                best = i * nE + j
    for c in range(nv):
        J[c] = 0.0
        if with_rows:
            J_dot[c] = 0.0
    if not softness > 0.0:
        i, j = best // nE, best % nE
        for c in range(nv):
            J[c] = pairs[i, j, PAIR_JACOBIAN + c]
            if with_rows:
                J_dot[c] = rows[i, j, c]
        return m, pairs[i, j, PAIR_JDOT_ZETA], best
    kappa = 1.0 / softness
    total = 0.0
    rate = 0.0  # Σ wᵢ σ̇ᵢ (unnormalized)
    jdz = 0.0
    for i in range(nV):
        for j in range(nE):
            w = math.exp(-(pairs[i, j, PAIR_DISTANCE] - m) * kappa)
            if w == 0.0:
                continue
            total += w
            sd = 0.0
            for c in range(nv):
                x = pairs[i, j, PAIR_JACOBIAN + c]
                J[c] += w * x
                sd += x * zeta[c]
                if with_rows:
                    J_dot[c] += w * rows[i, j, c]
            rate += w * sd
            jdz += w * pairs[i, j, PAIR_JDOT_ZETA]
    rate /= total
    spread = 0.0  # Σ wᵢ (σ̇ᵢ − σ̇)²
    for i in range(nV):
        for j in range(nE):
            w = math.exp(-(pairs[i, j, PAIR_DISTANCE] - m) * kappa)
            if w == 0.0:
                continue
            sd = 0.0
            for c in range(nv):
                sd += pairs[i, j, PAIR_JACOBIAN + c] * zeta[c]
            spread += w * (sd - rate) ** 2
            if with_rows:
                f = kappa * w * (sd - rate)
                for c in range(nv):
                    J_dot[c] -= f * pairs[i, j, PAIR_JACOBIAN + c]
    for c in range(nv):
        J[c] /= total
        if with_rows:
            J_dot[c] /= total
    return m - softness * math.log(total), jdz / total - kappa * spread / total, best


NEGLIGIBLE = 40.0
"""Pairs farther than this many softnesses s beyond the nearest one are left out of the smooth minimum (their
distance, Jacobian and J̇ζ are not computed): their weight exp(−(σᵢ − m)/s) < e⁻⁴⁰ ≈ 4e-18 of the nearest's is
below the rounding of the sums they would enter. With s = 0 only the pairs that may be the nearest are computed."""


@jit
def hull_distance_kernel(body, ints, vehicle, environment, softness, q, zeta, pairs, ws, J, rows, J_dot):
    """(σ, J̇ζ, closest pair) of the hull task at (q, ζ), J (and, with a non-empty ``rows`` (nV, nE, nv), J̇ along
    ζ into ``J_dot``) filled in place; ``pairs`` (nV, nE, pair width), ``rows`` and ``ws``
    (:func:`~uvms.geometry.distance.pair_workspace`) are scratch."""
    R_w, R_rel, p_w, _, _, _, _ = workspace_views(ws, ints[0])
    kinematics_into(body, ints, q, R_w, p_w, R_rel)
    margin = nearest_upper_bound(vehicle, environment, R_w, p_w) + NEGLIGIBLE * softness
    posed_pair_distances(body, ints, vehicle, environment, zeta, margin, pairs, ws, rows)
    return smooth_minimum(pairs, rows, zeta, softness, J, J_dot)


@jit
def hull_task_floats_kinematics(body, ints, floats, o, q, zeta, J, J_dot, with_rate):
    """The hull task encoded at ``floats[o:]`` (:meth:`HullDistanceTask.compiled`): (σ, J̇ζ, closest pair); J and,
    ``with_rate``, J̇ along ζ filled in place."""
    softness = floats[o]
    n_v, n_e = int(floats[o + 1]), int(floats[o + 2])
    a = o + HULL_HEADER
    b = a + n_v * K.SHAPE_WIDTH
    vehicle = floats[a:b].reshape((n_v, K.SHAPE_WIDTH))
    environment = floats[b:b + n_e * K.SHAPE_WIDTH].reshape((n_e, K.SHAPE_WIDTH))
    nv = zeta.shape[0]
    pairs = np.empty((n_v, n_e, PAIR_JACOBIAN + nv))
    rows = np.empty((n_v, n_e, nv)) if with_rate else np.empty((0, 0, 0))
    return hull_distance_kernel(body, ints, vehicle, environment, softness, q, zeta, pairs,
                                pair_workspace(ints[0]), J, rows, J_dot)


def probe_shapes(vehicle_shapes: Sequence[PlacedShape], body: PlacedShape) -> tuple[PlacedShape, ...]:
    """The vehicle shapes the task measures against ``body``: the shapes themselves, or against a plane every
    capsule as its two end spheres (the lower one is the capsule's distance; module docstring)."""
    if body.shape.kind != K.KIND_PLANE:
        return tuple(vehicle_shapes)
    out = []
    for placed in vehicle_shapes:
        if placed.shape.kind != K.KIND_CAPSULE:
            out.append(placed)
            continue
        axis = placed.rotation[:, 0] * placed.shape.half_length_m
        for end, sign in (("proximal", -1.0), ("distal", 1.0)):
            out.append(PlacedShape(f"{placed.name}:{end}", Sphere(placed.shape.radius_m), placed.link,
                                   placed.rotation, placed.position_m + sign * axis))
    return tuple(out)


@dataclass(eq=False)
class HullDistanceTask(ScalarDistanceTask):
    """σ = the smooth minimum of the signed distances of the vehicle's shapes to one environment body (module
    docstring): a scalar task for the set-based layer, safe set [d_min, ∞) with d_min a clearance of the hull.

    ``vehicle_shapes`` are the shapes on the links (the model's own: ``model.description.shapes``, see
    :meth:`of`), ``body`` the environment body (in the world), ``softness_m`` = 1/κ [m] (0: the exact minimum).
    """

    quantity = ("distance", "m")
    name: str = "obstacle"
    vehicle_shapes: tuple[PlacedShape, ...] = ()
    body: PlacedShape | None = None
    softness_m: float = 0.02
    _vehicle: np.ndarray = field(init=False, repr=False)
    _environment: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        from uvms.errors import ConfigError

        if self.body is None or self.body.link is not None:
            raise ConfigError(f"{self.name}.body", "a hull task needs an environment body (in the world)",
                              "a PlacedShape with link=None")
        if not self.vehicle_shapes:
            raise ConfigError(f"{self.name}.vehicle_shapes", "the vehicle has no collision shapes",
                              "a hull (vehicle file: hull = \"capsules\") or [[shapes]]")
        if not (math.isfinite(self.softness_m) and self.softness_m >= 0.0):
            raise ConfigError(f"{self.name}.softness_m", f"got {self.softness_m!r}", "a length >= 0 m (0: exact)")
        self.vehicle_shapes = tuple(self.vehicle_shapes)
        self.probes = probe_shapes(self.vehicle_shapes, self.body)
        self._vehicle = pack_shapes(self.probes)
        self._environment = pack_shapes([self.body])

    @classmethod
    def of(cls, model, body: PlacedShape, name: str | None = None, softness_m: float = 0.02) -> HullDistanceTask:
        """The task of ``model``'s own collision shapes against ``body`` (named after the body by default)."""
        return cls(name=name or body.name, vehicle_shapes=tuple(model.description.shapes), body=body,
                   softness_m=softness_m)

    def _evaluate(self, model, q, zeta):
        body, _, ints, _ = model.arrays
        q = np.ascontiguousarray(q, dtype=float)
        zeta = np.ascontiguousarray(zeta, dtype=float)
        pairs = np.empty((len(self.probes), 1, PAIR_JACOBIAN + model.nv))
        J = np.empty(model.nv)
        sigma, jdz, best = hull_distance_kernel(body, ints, self._vehicle, self._environment, float(self.softness_m),
                                                q, zeta, pairs, pair_workspace(model.n_bodies), J,
                                                np.empty((0, 0, 0)), J)
        return sigma, J, jdz, int(best)

    def jacobian_rate(self, model, q, zeta) -> np.ndarray:
        """J̇ along ζ (1 × nv): J̇ζ = J̇ · ζ, and what a hierarchy's exact J̄̇ needs (Ȧ)."""
        body, _, ints, _ = model.arrays
        q = np.ascontiguousarray(q, dtype=float)
        zeta = np.ascontiguousarray(zeta, dtype=float)
        n = len(self.probes)
        J, J_dot = np.empty(model.nv), np.empty(model.nv)
        hull_distance_kernel(body, ints, self._vehicle, self._environment, float(self.softness_m), q, zeta,
                             np.empty((n, 1, PAIR_JACOBIAN + model.nv)), pair_workspace(model.n_bodies), J,
                             np.empty((n, 1, model.nv)), J_dot)
        return J_dot.reshape(1, -1)

    def kinematics(self, model, q, zeta):
        sigma, J, jdz, _ = self._evaluate(model, q, zeta)
        return np.array([sigma]), J.reshape(1, -1), np.array([jdz])

    @property
    def center_m(self) -> tuple[float, float, float] | None:
        """The body's centre when it is a sphere (for the paper's base-origin measure), else None."""
        if self.body.shape.kind != K.KIND_SPHERE:
            return None
        return tuple(float(x) for x in self.body.position_m)

    def closest_shape(self, model, q) -> str:
        """The name of the vehicle shape (or end sphere, against a plane) closest to the body at q."""
        return self.probes[self._evaluate(model, q, np.zeros(model.nv))[3]].name

    def compiled(self, model):
        from uvms.control.compiled import HULL

        floats = [float(self.softness_m), float(len(self.probes)), 1.0]
        floats += self._vehicle.ravel().tolist() + self._environment.ravel().tolist()
        return HULL, [], floats

    def __repr__(self) -> str:
        return (f"HullDistanceTask(name={self.name!r}, body={self.body.name!r}, "
                f"vehicle_shapes={[s.name for s in self.vehicle_shapes]}, softness_m={self.softness_m!r})")

"""Python entry points of the distance kernels: checked once, then a thin call per configuration."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError
from uvms.geometry import distance as D
from uvms.geometry import narrow
from uvms.model import layout as K
from uvms.model.shapes import VEHICLE_KINDS, PlacedShape, pack_shapes
from uvms.model.vehicle import VehicleModel
from uvms.spatial import jit

_KIND_NAMES = {K.KIND_SPHERE: "Sphere", K.KIND_CAPSULE: "Capsule", K.KIND_BOX: "Box", K.KIND_PLANE: "Plane",
               K.KIND_CONE: "Cone"}
UNSUPPORTED_PAIRS = ((K.KIND_BOX, K.KIND_CONE),)
"""(vehicle kind, environment kind) pairs without a distance algorithm."""


@dataclass(frozen=True, eq=False)
class ShapeDistance:
    """One pair: signed distance (negative: penetration depth), surface witnesses (world), the unit normal from
    the environment shape towards the vehicle shape (w_v − w_e = d n), the Jacobian row (ḋ = J ζ) and J̇ζ."""

    distance_m: float
    witness_vehicle_m: np.ndarray  # (3,)
    witness_environment_m: np.ndarray  # (3,)
    normal: np.ndarray  # (3,)
    jacobian: np.ndarray  # (nv,) [m per unit of ζ]
    jdot_zeta: float  # [m/s²]
    jdot_row: np.ndarray | None = None  # (nv,) J̇ along ζ, so that J̇ζ = jdot_row · ζ [m/s per unit of ζ]


@dataclass(frozen=True, eq=False)
class PairDistances:
    """Every (vehicle shape, environment shape) pair at one state: arrays indexed [vehicle, environment, ...];
    pairs beyond the margin read distance +inf, NaN witnesses and normal, a zero row and J̇ζ = 0."""

    vehicle_names: tuple[str, ...]
    environment_names: tuple[str, ...]
    distance_m: np.ndarray  # (nV, nE)
    witness_vehicle_m: np.ndarray  # (nV, nE, 3)
    witness_environment_m: np.ndarray  # (nV, nE, 3)
    normal: np.ndarray  # (nV, nE, 3)
    jacobian: np.ndarray  # (nV, nE, nv)
    jdot_zeta: np.ndarray  # (nV, nE) [m/s²]
    n_in_range: int
    jdot_row: np.ndarray | None = None  # (nV, nE, nv): J̇ of each row along ζ

    @classmethod
    def from_output(cls, vehicle_names, environment_names, out: np.ndarray, n_in_range: int,
                    jdot_rows: np.ndarray | None = None) -> PairDistances:
        """Views of the columns of :func:`uvms.geometry.distance.pair_distances`'s output array ``out``."""
        return cls(vehicle_names, environment_names, out[:, :, D.PAIR_DISTANCE],
                   out[:, :, D.PAIR_WITNESS_V:D.PAIR_WITNESS_V + 3], out[:, :, D.PAIR_WITNESS_E:D.PAIR_WITNESS_E + 3],
                   out[:, :, D.PAIR_NORMAL:D.PAIR_NORMAL + 3], out[:, :, D.PAIR_JACOBIAN:],
                   out[:, :, D.PAIR_JDOT_ZETA], n_in_range, jdot_rows)

    def pair(self, vehicle: str, environment: str) -> ShapeDistance:
        """The pair of two named shapes."""
        i = _index(self.vehicle_names, vehicle, "vehicle shape")
        j = _index(self.environment_names, environment, "environment shape")
        return ShapeDistance(float(self.distance_m[i, j]), self.witness_vehicle_m[i, j],
                             self.witness_environment_m[i, j], self.normal[i, j], self.jacobian[i, j],
                             float(self.jdot_zeta[i, j]), None if self.jdot_row is None else self.jdot_row[i, j])


def _index(names, name, what):
    try:
        return names.index(name)
    except ValueError:
        raise ConfigError(what, f"unknown name {name!r}", f"one of {list(names)}") from None


def _check_pairs(vehicle: Sequence[PlacedShape], environment: Sequence[PlacedShape], n_bodies: int) -> None:
    for placed in vehicle:
        if placed.link is None or placed.link >= n_bodies:
            raise ConfigError(f"vehicle shape {placed.name!r}.link",
                              f"must be a body of the vehicle, got {placed.link!r}", f"0 … {n_bodies - 1}")
    for placed in environment:
        if placed.link is not None:
            raise ConfigError(f"environment shape {placed.name!r}.link",
                              f"environment shapes are fixed in the world, got link {placed.link}", "None")
    for placed_v in vehicle:
        for placed_e in environment:
            if (placed_v.shape.kind, placed_e.shape.kind) in UNSUPPORTED_PAIRS:
                raise ConfigError(f"shapes ({placed_v.name!r}, {placed_e.name!r})",
                                  f"no distance algorithm for a vehicle {_KIND_NAMES[placed_v.shape.kind]} "
                                  f"against a {_KIND_NAMES[placed_e.shape.kind]}",
                                  "a sphere or capsule on the vehicle against a funnel")


def _vec(x, n: int, name: str) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {x.shape}")
    return x


class DistanceQuery:
    """All pairs of a vehicle's shapes (on its links) and an environment's shapes (in the world), checked and
    packed once; ``query(q, zeta)`` evaluates them at one state (:func:`uvms.geometry.distance.pair_distances`).

    ``margin_m``: pairs farther apart than this read +inf (bounding spheres skip most of them before any exact
    work); ``math.inf`` evaluates every pair. Each result owns its arrays (views of one copy of the kernel's
    output). Compiled callers pass ``vehicle_rows``, ``environment_rows``, ``margin_m``, ``output`` and
    ``workspace`` to :func:`~uvms.geometry.distance.pair_distances` themselves.
    """

    def __init__(self, model: VehicleModel, vehicle_shapes: Sequence[PlacedShape],
                 environment_shapes: Sequence[PlacedShape], margin_m: float = math.inf):
        margin_m = float(margin_m)
        if math.isnan(margin_m):
            raise ConfigError("margin_m", "must be a number, got NaN", "a distance in m, or inf")
        self.model = model
        self.margin_m = margin_m
        self.vehicle_shapes = tuple(vehicle_shapes)
        self.environment_shapes = tuple(environment_shapes)
        _check_pairs(self.vehicle_shapes, self.environment_shapes, model.n_bodies)
        self.vehicle_rows = pack_shapes(self.vehicle_shapes, model.n_bodies)
        self.environment_rows = pack_shapes(self.environment_shapes)
        self.workspace = D.pair_workspace(model.n_bodies)
        self.output = np.empty((len(self.vehicle_shapes), len(self.environment_shapes), D.pair_width(model.nv)))
        self._names = (tuple(s.name for s in self.vehicle_shapes), tuple(s.name for s in self.environment_shapes))
        self._zero_velocity = np.zeros(model.nv)

    def __call__(self, q, zeta=None) -> PairDistances:
        body, _, ints, _ = self.model.arrays
        q = _vec(q, self.model.nq, "q")
        zeta = self._zero_velocity if zeta is None else _vec(zeta, self.model.nv, "zeta")
        rows = np.empty(self.output.shape[:2] + (self.model.nv,))
        found = D.pair_distances_and_rates(body, ints, self.vehicle_rows, self.environment_rows, q, zeta,
                                           self.margin_m, self.output, self.workspace, rows)
        return PairDistances.from_output(*self._names, self.output.copy(), int(found), rows)

    def __repr__(self) -> str:
        return (f"DistanceQuery({self.model.name!r}, vehicle={[s.name for s in self.vehicle_shapes]}, "
                f"environment={[s.name for s in self.environment_shapes]}, margin_m={self.margin_m})")


def shape_distance(model: VehicleModel, vehicle_shape: PlacedShape, environment_shape: PlacedShape, q,
                   zeta=None) -> ShapeDistance:
    """One pair at one state (a one-by-one :class:`DistanceQuery`; build the query once to call it often)."""
    result = DistanceQuery(model, [vehicle_shape], [environment_shape])(q, zeta)
    return result.pair(vehicle_shape.name, environment_shape.name)


@jit
def _world_contact(rows):
    """(d, w_a, w_b, n, contact record) of two shapes given in the world (rows 0 and 1, the first of a vehicle
    kind)."""
    none = np.empty((1, 3, 3))
    p_a, axes_a = D.shape_origin(rows, 0, none, none[0]), D.shape_axes(rows, 0, none)
    p_b, axes_b = D.shape_origin(rows, 1, none, none[0]), D.shape_axes(rows, 1, none)
    c = np.empty(narrow.CONTACT_WIDTH)
    tmp = np.empty(narrow.CONTACT_WIDTH)
    r_a, r_b = narrow.core_contact(int(rows[0, K.SHAPE_KIND]), p_a, axes_a, D.shape_params(rows, 0),
                                   int(rows[1, K.SHAPE_KIND]), p_b, axes_b, D.shape_params(rows, 1), c, tmp)
    n = c[narrow.N:narrow.N + 3].copy()
    w_a = c[narrow.X_V:narrow.X_V + 3] - r_a * n
    w_b = c[narrow.X_E:narrow.X_E + 3] + r_b * n
    return c[narrow.RHO] - r_a - r_b, w_a, w_b, n, c


def world_distance(first: PlacedShape, second: PlacedShape) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(d, w_first, w_second, n) of two shapes placed in the world, ``first`` a sphere, capsule or box (the role
    of a vehicle shape): the signed distance, the surface witnesses and the unit normal from second to first."""
    for placed in (first, second):
        if placed.link is not None:
            raise ConfigError(f"shape {placed.name!r}.link", "world_distance takes shapes in the world", "None")
    if first.shape.kind not in VEHICLE_KINDS:
        raise ConfigError(f"shape {first.name!r}", f"a {_KIND_NAMES[first.shape.kind]} cannot be the first shape",
                          "Sphere, Capsule or Box first")
    if (first.shape.kind, second.shape.kind) in UNSUPPORTED_PAIRS:
        raise ConfigError(f"shapes ({first.name!r}, {second.name!r})", "no distance algorithm for this pair")
    rows = np.concatenate([pack_shapes([first]), pack_shapes([second])])
    d, w_a, w_b, n, _ = _world_contact(rows)
    return float(d), w_a, w_b, n

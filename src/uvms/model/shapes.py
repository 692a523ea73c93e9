"""Collision shapes as data: the shapes, a shape placed on a link or in the world, the packed rows the geometry
kernels read (:mod:`uvms.geometry`), and the AIAUV's default hull.

Every shape is described in its own frame; a :class:`PlacedShape` puts it in a frame (a vehicle link, or the
world) at the pose ``(rotation, position_m)`` = ``(R_frame_shape, p_frame_shape)``. Conventions:

* :class:`Sphere` — centred on the shape frame's origin.
* :class:`Capsule` — the points within ``radius_m`` of the segment from ``−half_length_m`` to ``+half_length_m``
  along the shape's x axis (a cylinder with hemispherical caps; its total length is ``2 (half_length_m +
  radius_m)``).
* :class:`Box` — ``|x| ≤ hx, |y| ≤ hy, |z| ≤ hz`` with ``half_extents_m = (hx, hy, hz)``.
* :class:`Plane` — the half space ``z ≤ 0`` of the shape frame is solid, its boundary the xy plane, its outward
  normal +z (pointing into the free space). A seabed at depth D in NED is the plane at ``(0, 0, D)`` whose +z
  looks up, i.e. rotated by π about x: :func:`seabed`.
* :class:`Cone` — a receptacle funnel, the lateral surface of a truncated cone about the shape's x axis: the
  seat circle of radius ``seat_radius_m`` at x = 0, the mouth circle of radius ``mouth_radius_m`` at
  x = ``depth_m``, open at both ends. The wall is the set of points within ``wall_thickness_m / 2`` of that
  surface, so a probe inside the funnel is outside the wall (positive distance) until it touches the wall.

A sphere, a capsule and a box may sit on a vehicle link; every kind may sit in the world. Capsules are the hull
of choice: a capsule is a segment inflated by a radius, so its distance to another shape is the distance of the
segment minus the radius, smooth, exact and cheap, without the rim and cap-face cases of a cylinder.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uvms.errors import ConfigError
from uvms.model import layout as K


def _positive(field_name: str, value: float, zero_ok: bool = False) -> float:
    value = float(value)
    ok = math.isfinite(value) and (value >= 0.0 if zero_ok else value > 0.0)
    if not ok:
        raise ConfigError(field_name, f"must be a finite number {'≥' if zero_ok else '>'} 0, got {value!r}",
                          "≥ 0 m" if zero_ok else "> 0 m")
    return value


@dataclass(frozen=True)
class Sphere:
    """A ball of ``radius_m`` about the shape frame's origin."""

    radius_m: float
    kind = K.KIND_SPHERE

    def __post_init__(self):
        object.__setattr__(self, "radius_m", _positive("sphere.radius_m", self.radius_m))

    def params(self) -> tuple[float, ...]:
        return (self.radius_m,)

    def bounding_radius_m(self) -> float:
        return self.radius_m


@dataclass(frozen=True)
class Capsule:
    """The points within ``radius_m`` of the segment x ∈ [−half_length_m, half_length_m] on the shape's x axis."""

    radius_m: float
    half_length_m: float
    kind = K.KIND_CAPSULE

    def __post_init__(self):
        object.__setattr__(self, "radius_m", _positive("capsule.radius_m", self.radius_m))
        object.__setattr__(self, "half_length_m", _positive("capsule.half_length_m", self.half_length_m, True))

    def params(self) -> tuple[float, ...]:
        return (self.radius_m, self.half_length_m)

    def bounding_radius_m(self) -> float:
        return self.radius_m + self.half_length_m


@dataclass(frozen=True)
class Box:
    """``|x| ≤ hx, |y| ≤ hy, |z| ≤ hz`` in the shape frame, ``half_extents_m = (hx, hy, hz)``."""

    half_extents_m: tuple[float, float, float]
    kind = K.KIND_BOX

    def __post_init__(self):
        h = tuple(self.half_extents_m)
        if len(h) != 3:
            raise ConfigError("box.half_extents_m", f"must be 3 numbers, got {len(h)}", "(hx, hy, hz) m")
        object.__setattr__(self, "half_extents_m",
                           tuple(_positive(f"box.half_extents_m[{i}]", x) for i, x in enumerate(h)))

    def params(self) -> tuple[float, ...]:
        return self.half_extents_m

    def bounding_radius_m(self) -> float:
        return math.hypot(*self.half_extents_m)


@dataclass(frozen=True)
class Plane:
    """The half space z ≤ 0 of the shape frame (solid), outward normal +z."""

    kind = K.KIND_PLANE

    def params(self) -> tuple[float, ...]:
        return ()

    def bounding_radius_m(self) -> float:
        return math.inf


@dataclass(frozen=True)
class Cone:
    """A funnel: the lateral surface of a truncated cone about the shape's x axis, from the seat circle (radius
    ``seat_radius_m`` at x = 0) to the mouth circle (``mouth_radius_m`` at x = ``depth_m``), thickened by
    ``wall_thickness_m / 2`` on each side. Open at both ends (add a box for a seat plate)."""

    seat_radius_m: float
    mouth_radius_m: float
    depth_m: float
    wall_thickness_m: float = 0.0
    kind = K.KIND_CONE

    def __post_init__(self):
        object.__setattr__(self, "seat_radius_m", _positive("cone.seat_radius_m", self.seat_radius_m, True))
        object.__setattr__(self, "mouth_radius_m", _positive("cone.mouth_radius_m", self.mouth_radius_m))
        object.__setattr__(self, "depth_m", _positive("cone.depth_m", self.depth_m))
        object.__setattr__(self, "wall_thickness_m",
                           _positive("cone.wall_thickness_m", self.wall_thickness_m, True))

    def params(self) -> tuple[float, ...]:
        return (self.seat_radius_m, self.mouth_radius_m, self.depth_m, self.wall_thickness_m)

    def bounding_radius_m(self) -> float:
        return math.hypot(max(self.seat_radius_m, self.mouth_radius_m), self.depth_m) + 0.5 * self.wall_thickness_m


Shape = Sphere | Capsule | Box | Plane | Cone
VEHICLE_KINDS = (K.KIND_SPHERE, K.KIND_CAPSULE, K.KIND_BOX)
"""Kinds a vehicle link may carry (planes and funnels belong to the environment)."""


@dataclass(frozen=True, eq=False)
class PlacedShape:
    """A named shape in a frame: on vehicle link ``link`` (a body index, 0 = the base) or in the world
    (``link=None``), at the pose ``rotation`` = R_frame_shape, ``position_m`` = p_frame_shape."""

    name: str
    shape: Shape
    link: int | None = None
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    position_m: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        where = f"shape {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError("shape.name", f"must be a non-empty string, got {self.name!r}")
        if not isinstance(self.shape, Sphere | Capsule | Box | Plane | Cone):
            raise ConfigError(f"{where}.shape", f"unknown shape {self.shape!r}", "Sphere, Capsule, Box, Plane, Cone")
        if self.link is not None:
            if isinstance(self.link, bool) or not isinstance(self.link, int | np.integer) or self.link < 0:
                raise ConfigError(f"{where}.link", f"must be a body index ≥ 0 or None, got {self.link!r}")
            if self.shape.kind not in VEHICLE_KINDS:
                raise ConfigError(f"{where}.link", f"a {type(self.shape).__name__} cannot sit on a vehicle link",
                                  "Sphere, Capsule or Box on a link; Plane and Cone in the world (link=None)")
            object.__setattr__(self, "link", int(self.link))
        R = np.array(self.rotation, dtype=float)
        p = np.array(self.position_m, dtype=float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ConfigError(f"{where}.rotation", f"must be a finite 3×3 matrix, got shape {R.shape}")
        error = float(np.max(np.abs(R.T @ R - np.eye(3))))
        if error > 1e-9 or np.linalg.det(R) < 0.0:
            raise ConfigError(f"{where}.rotation", f"is not a rotation (max |RᵀR − I| = {error:.1e})",
                              "an orthonormal 3×3 matrix with determinant +1")
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"{where}.position_m", f"must be 3 finite numbers, got shape {p.shape}")
        for name, a in (("rotation", R), ("position_m", p)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def in_world(self) -> bool:
        return self.link is None


def pack_shapes(shapes: Sequence[PlacedShape], n_bodies: int | None = None) -> np.ndarray:
    """The rows (len(shapes), SHAPE_WIDTH) the geometry kernels read, in the layout of :mod:`uvms.model.layout`
    (read-only). ``n_bodies``, if given, checks that every link index exists."""
    rows = np.zeros((len(shapes), K.SHAPE_WIDTH))
    names = set()
    for i, placed in enumerate(shapes):
        if not isinstance(placed, PlacedShape):
            raise ConfigError(f"shapes[{i}]", f"must be a PlacedShape, got {type(placed).__name__}")
        if placed.name in names:
            raise ConfigError(f"shapes[{i}].name", f"{placed.name!r} is used twice", "unique names")
        names.add(placed.name)
        if n_bodies is not None and placed.link is not None and placed.link >= n_bodies:
            raise ConfigError(f"shape {placed.name!r}.link", f"body {placed.link} does not exist",
                              f"0 … {n_bodies - 1} or None")
        params = placed.shape.params()
        rows[i, K.SHAPE_KIND] = placed.shape.kind
        rows[i, K.SHAPE_BODY] = K.WORLD if placed.link is None else placed.link
        rows[i, K.SHAPE_BOUND] = placed.shape.bounding_radius_m()
        rows[i, K.SHAPE_R:K.SHAPE_R + 9] = placed.rotation.ravel()
        rows[i, K.SHAPE_P:K.SHAPE_P + 3] = placed.position_m
        rows[i, K.SHAPE_PARAMS:K.SHAPE_PARAMS + len(params)] = params
    rows.setflags(write=False)
    return rows


def seabed(depth_m: float, name: str = "seabed") -> PlacedShape:
    """The seabed at depth ``depth_m`` (NED, z down): solid below z = depth_m, its outward normal −z (up)."""
    return PlacedShape(name, Plane(), None, np.diag([1.0, -1.0, -1.0]), (0.0, 0.0, float(depth_m)))


def default_hull(model) -> tuple[PlacedShape, ...]:
    """One capsule per cylinder link (named after it): the link's radius about a segment of its x axis.

    The segment runs from x0 to x1 of the link frame. Where a neighbour joins (a link's origin, at its parent's
    joint; a link's tip, where a child joint sits) the segment ends at the joint itself, so two neighbours share
    the cap sphere about their joint and the union of the capsules stays closed at any joint angle, as a snake
    robot's rounded joints do. At a free end (the base's nose, the last link's tip) the cap centre is inset by the
    radius, so the hull ends exactly at the link's end face and never reaches beyond the vehicle (a connector at
    the tip touches where the real tip does; its rim is rounded off by at most the radius). A link shorter than its
    free insets collapses to a sphere at its middle. The hull covers the cylinder everywhere except the rounded
    rim of the free end faces.

    ``model``: a :class:`~uvms.model.vehicle.VehicleModel` or its description.
    """
    description = model if hasattr(model, "links") else model.description  # a model or its description
    links, joints = description.links, description.joints
    shapes = []
    for i, link in enumerate(links):
        if link.kind != "cylinder":  # a general body's shapes come with its description
            continue
        L, r = link.length_m, link.radius_m
        joined_at_origin = any(j.child == i for j in joints) or any(
            j.parent == i and np.allclose(j.offset_m, 0.0, atol=1e-9) for j in joints)
        joined_at_tip = any(j.parent == i and np.allclose(j.offset_m, (L, 0.0, 0.0), atol=1e-9) for j in joints)
        x0 = 0.0 if joined_at_origin else r
        x1 = L if joined_at_tip else L - r
        if x1 < x0:
            x0 = x1 = 0.5 * L
        shapes.append(PlacedShape(link.name, Capsule(r, 0.5 * (x1 - x0)), i, np.eye(3),
                                  (0.5 * (x0 + x1), 0.0, 0.0)))
    return tuple(shapes)

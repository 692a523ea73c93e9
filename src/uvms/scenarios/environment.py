"""The environment of a scenario: static bodies with materials, and the contact settings (docs/geometry.md §3).

Every scenario file may list bodies::

    [[bodies]]
    name = "seabed"
    shape = "plane"            # sphere, capsule, box, plane or cone (a funnel)
    position_m = [0.0, 0.0, 2.5]
    normal = [0.0, 0.0, -1.0]  # a plane's outward normal, into the water (NED: up is −z)
    material = { stiffness_N_m = 1e5, friction = 0.6 }

A body's pose is ``position_m`` and ``rpy_deg`` (the shape's own frame, :mod:`uvms.model.shapes`); a plane takes its
``normal`` instead of ``rpy_deg``. ``[contact]`` switches the contact forces on or off (the distances and the
collision count stay), sets the contact substep and the material of every body that names none. A scenario kind
adds its own bodies (the docking scenario: its obstacle and its station).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import model_validator

from uvms.configfile import InvalidValue, NonNegative, Position, Positive, Section, Vec3, numbers
from uvms.geometry.contact import ContactModel, Material
from uvms.model.shapes import Box, Capsule, Cone, PlacedShape, Plane, Sphere
from uvms.spatial import quat_to_rotation, rpy_to_quat

SHAPE_KEYS = {
    "sphere": ("radius_m",),
    "capsule": ("radius_m", "half_length_m"),
    "box": ("half_extents_m",),
    "plane": (),
    "cone": ("seat_radius_m", "mouth_radius_m", "depth_m"),
}
"""The dimensions each shape needs (a cone's ``wall_thickness_m`` is optional)."""
_DIMENSIONS = ("radius_m", "half_length_m", "half_extents_m", "seat_radius_m", "mouth_radius_m", "depth_m",
               "wall_thickness_m")


class MaterialSection(Section):
    """The contact of the vehicle's skin with a body (Hunt–Crossley, regularized Coulomb; uvms.geometry.contact)."""

    stiffness_N_m: Positive = 5e4  # k [N/m^n]; hard plastic or metal on the skin: 1e4-1e5
    dissipation_s_m: NonNegative = 1.0  # Hunt–Crossley d [s/m]: restitution ≈ 1 − (2/3) d v₀
    friction: NonNegative = 0.5  # Coulomb μ
    stiction_speed_m_s: Positive = 0.01  # v_s of the regularized friction
    exponent: Positive = 1.0  # n: 1 linear, 1.5 Hertz

    def material(self) -> Material:
        return Material(self.stiffness_N_m, self.dissipation_s_m, self.friction, self.stiction_speed_m_s,
                        self.exponent)


class ContactSection(Section):
    enabled: bool = True  # contact forces act on the plant (off: distances and collisions are still measured)
    dt_s: Positive = 0.001  # RK4 substep of a control period near contact
    material: MaterialSection = MaterialSection()  # of every body that names none


class BodySection(Section):
    """A static body of the environment."""

    name: str
    shape: Literal["sphere", "capsule", "box", "plane", "cone"]
    position_m: Position = (0.0, 0.0, 0.0)  # the shape frame's origin, inertial NED
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)  # the shape frame's attitude (a capsule and a cone lie along its x axis)
    normal: Vec3 | None = None  # plane only: its outward normal (default up, [0, 0, -1])
    radius_m: Positive | None = None
    half_length_m: NonNegative | None = None
    half_extents_m: numbers(3, Positive) | None = None
    seat_radius_m: NonNegative | None = None
    mouth_radius_m: Positive | None = None
    depth_m: Positive | None = None
    wall_thickness_m: NonNegative | None = None
    material: MaterialSection | None = None  # default: contact.material

    @model_validator(mode="after")
    def _dimensions(self):
        needed = SHAPE_KEYS[self.shape]
        allowed = needed + (("wall_thickness_m",) if self.shape == "cone" else ())
        for key in _DIMENSIONS:
            given = getattr(self, key) is not None
            if key in needed and not given:
                raise InvalidValue(f"a {self.shape} needs {key}", f"{', '.join(needed)}", field=key)
            if given and key not in allowed:
                raise InvalidValue(f"a {self.shape} has no {key}", f"{', '.join(allowed) or 'no dimensions'}",
                                   field=key)
        if self.normal is not None:
            if self.shape != "plane":
                raise InvalidValue(f"a {self.shape} has no normal", "rpy_deg (normal is for planes)", field="normal")
            if not np.linalg.norm(self.normal) > 1e-9:
                raise InvalidValue("the zero vector has no direction", "a non-zero vector", field="normal")
        return self

    def placed(self) -> PlacedShape:
        """The body as a shape placed in the world."""
        if self.shape == "plane":
            n = np.array(self.normal if self.normal is not None else (0.0, 0.0, -1.0), dtype=float)
            return PlacedShape(self.name, Plane(), None, frame_with_z(n), self.position_m)
        shape = {
            "sphere": lambda: Sphere(self.radius_m),
            "capsule": lambda: Capsule(self.radius_m, self.half_length_m),
            "box": lambda: Box(tuple(self.half_extents_m)),
            "cone": lambda: Cone(self.seat_radius_m, self.mouth_radius_m, self.depth_m, self.wall_thickness_m or 0.0),
        }[self.shape]()
        return PlacedShape(self.name, shape, None, quat_to_rotation(rpy_to_quat(*np.radians(self.rpy_deg))), self.position_m)


def frame_with_z(n) -> np.ndarray:
    """A rotation whose third column is the unit vector along ``n`` (a plane's frame)."""
    z = np.asarray(n, dtype=float) / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def check_body_names(bodies: Sequence[BodySection], reserved: Sequence[str] = ()) -> None:
    """Every body has its own name, and none takes a name the scenario gives its own bodies."""
    seen = set(reserved)
    for i, body in enumerate(bodies):
        if not body.name:
            raise InvalidValue("a body needs a name", "a non-empty string", field=f"bodies[{i}].name")
        if body.name in seen:
            what = "is the name of a body of the scenario" if body.name in reserved else "is used twice"
            raise InvalidValue(f"{body.name!r} {what}", f"a name other than {sorted(seen)}", field=f"bodies[{i}].name")
        seen.add(body.name)


def contact_model(plant, contact: ContactSection, bodies: Sequence[BodySection],
                  own: Sequence[tuple[PlacedShape, MaterialSection | None]] = (),
                  vehicle_shapes: Sequence[PlacedShape] = ()) -> ContactModel:
    """The plant's contact with the scenario's own bodies (``own``: shape and material, None for the default)
    and the bodies of its file; ``vehicle_shapes`` are the scenario's additions to the vehicle's own (a probe)."""
    placed = [shape for shape, _ in own] + [b.placed() for b in bodies]
    materials = [(m or contact.material).material() for _, m in own] + \
        [(b.material or contact.material).material() for b in bodies]
    return ContactModel.of(plant, placed, materials, enabled=contact.enabled, dt_s=contact.dt_s,
                           extra_shapes=vehicle_shapes)


def body_scene(contact: ContactModel) -> list[dict]:
    """The bodies as ``scene.json`` lists them (for the figures and the replay page)."""
    out = []
    for placed in contact.bodies:
        shape = placed.shape
        entry = {"name": placed.name, "shape": type(shape).__name__.lower(),
                 "position_m": [float(x) for x in placed.position_m],
                 "rotation": np.asarray(placed.rotation).tolist()}
        for key in _DIMENSIONS:
            value = getattr(shape, key, None)
            if value is not None:
                entry[key] = [float(x) for x in value] if isinstance(value, tuple) else float(value)
        out.append(entry)
    return out


def min_clearance(values) -> float:
    """The smallest of some clearances (+inf for none)."""
    return min((float(v) for v in values), default=math.inf)

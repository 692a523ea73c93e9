"""TOML export: a resolved vehicle as a vehicle file that loads back to the same vehicle.

``to_toml(model_or_description)`` writes every quantity explicitly (nothing is left to the strip-theory
defaults): a cylinder's length, radius, mass, centres, inertia, displaced volume, added mass, linear damping and
its drag coefficients; a general body's matrices; joints with their offsets and rotations; thrusters with both
limits; the camera, the named frames and every collision shape (``hull = "none"``: the hull capsules are listed
as shapes). Numbers are written with Python's shortest round-trip ``repr``, so the file reads back bit for bit,
except for the drag coefficients, which are divided back out of the gains (to round-off).
"""

from __future__ import annotations

import json
import math

import numpy as np

from uvms.model.description import Link, VehicleDescription
from uvms.model.shapes import Box, Capsule, Sphere


def _value(value) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    array = np.asarray(value, dtype=float)
    if array.ndim == 2:
        return "[" + ", ".join(_value(row) for row in array) + "]"
    return "[" + ", ".join(repr(float(x)) for x in array) + "]"


def _table(lines: list[str], header: str, items: dict) -> None:
    lines += ["", header] + [f"{key} = {_value(value)}" for key, value in items.items() if value is not None]


def _link_items(link: Link, rho: float) -> tuple[dict, dict | None]:
    common = {"mass_kg": link.mass_kg, "cog_m": link.cog_m, "cob_m": link.cob_m,
              "inertia_cog_kg_m2": link.inertia_cog_kg_m2, "displaced_volume_m3": link.displaced_volume_m3,
              "added_mass": link.added_mass, "linear_damping": link.linear_damping}
    if link.kind == "body":
        return {"name": link.name, "kind": "body", **common, "quadratic_damping": link.quadratic_damping}, None
    L, r = link.length_m, link.radius_m
    coefficients = {  # the inverse of uvms.model.hydro.quadratic_drag_gains
        "cross_flow_drag_coefficient": link.cross_flow_drag_gain / (rho * r),
        "surge_drag_coefficient": link.surge_drag_gain / (0.5 * rho * math.pi * r * r),
        "roll_drag_coefficient": link.roll_drag_gain / (0.5 * rho * math.pi * L * r**4),
    }
    return {"name": link.name, "kind": "cylinder", "length_m": L, "radius_m": r, **common}, coefficients


def to_toml(source) -> str:
    """The vehicle file of a :class:`~uvms.model.vehicle.VehicleModel` or its description."""
    d: VehicleDescription = source if isinstance(source, VehicleDescription) else source.description
    names = [link.name for link in d.links]
    lines = [f"# {d.name}: written by uvms (uvms.model.toml_export) from {d.source or 'a description'}",
             f"name = {_value(d.name)}", f"description = {_value(d.description)}",
             f"fluid_density_kg_m3 = {_value(d.fluid_density_kg_m3)}", f"gravity_m_s2 = {_value(d.gravity_m_s2)}",
             f"drag_strips = {_value(d.drag_strips)}", 'hull = "none"  # every shape is listed below']
    for link in d.links:
        items, coefficients = _link_items(link, d.fluid_density_kg_m3)
        _table(lines, "[[links]]", items)
        if coefficients is not None:
            _table(lines, "[links.hydrodynamics]", coefficients)
    for joint in d.joints:
        _table(lines, "[[joints]]", {
            "name": joint.name, "parent": names[joint.parent], "child": names[joint.child], "axis": joint.axis,
            "offset_m": joint.offset_m, "rotation": joint.rotation, "torque_limit_Nm": joint.torque_limit_Nm,
            "angle_limits_deg": [math.degrees(a) for a in joint.angle_limits_rad]})
    for t in d.thrusters:
        _table(lines, "[[thrusters]]", {
            "name": t.name, "link": names[t.link], "position_m": t.position_m, "direction": t.direction,
            "max_thrust_N": t.max_thrust_N, "max_reverse_thrust_N": t.max_reverse_thrust_N,
            "time_constant_s": t.time_constant_s})
    if d.camera is not None:
        c = d.camera
        _table(lines, "[camera]", {
            "link": names[c.link], "position_m": c.position_m, "rotation": c.rotation, "width_px": c.width_px,
            "height_px": c.height_px, "fx_px": c.fx_px, "fy_px": c.fy_px, "cx_px": c.cx_px, "cy_px": c.cy_px})
    for frame in d.frames:
        _table(lines, "[[frames]]", {"name": frame.name, "link": names[frame.link], "position_m": frame.position_m,
                                     "rotation": frame.rotation})
    for placed in d.shapes:
        shape = placed.shape
        if isinstance(shape, Sphere):
            params = {"kind": "sphere", "radius_m": shape.radius_m}
        elif isinstance(shape, Capsule):
            params = {"kind": "capsule", "radius_m": shape.radius_m, "half_length_m": shape.half_length_m}
        elif isinstance(shape, Box):
            params = {"kind": "box", "half_extents_m": shape.half_extents_m}
        else:  # pragma: no cover - the loader puts only these on a vehicle
            raise TypeError(f"shape {placed.name!r}: {type(shape).__name__} cannot sit on a vehicle")
        _table(lines, "[[shapes]]", {"name": placed.name, "link": names[placed.link], **params,
                                     "position_m": placed.position_m, "rotation": placed.rotation})
    return "\n".join(lines) + "\n"

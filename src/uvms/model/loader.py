"""Load a vehicle TOML file into a validated :class:`VehicleDescription`.

Checks (each a ConfigError naming the field path): unknown keys, numbers that are not finite, non-positive masses
and lengths (schema); joints whose parents and children do not form a tree rooted at one base link; zero or
non-unit axes and thruster directions; inertias that no rigid body has (not positive definite, or a principal
moment larger than the sum of the other two); added mass that is not symmetric positive semi-definite; linear
damping that adds energy; a centre of gravity or buoyancy off its link, a joint, thruster or camera farther than
one link length from its link; a principal point outside the image; references to links that do not exist.
"""

from __future__ import annotations

import math
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from uvms.configfile import read_toml, validate
from uvms.errors import ConfigError
from uvms.model import hydro
from uvms.model.checks import (
    check_added_mass,
    check_dissipative,
    check_finite,
    check_mount,
    check_on_body,
    check_on_link,
    check_rigid_inertia,
    check_spd,
    check_unit,
)
from uvms.model.description import CameraMount, Joint, Link, NamedFrame, Thruster, VehicleDescription
from uvms.model.schema import HydroCoefficients, LinkSpec, ShapeSpec, VehicleSpec
from uvms.model.shapes import Box, Capsule, PlacedShape, Sphere, default_hull


def builtin_vehicles() -> list[str]:
    """Names of the vehicles that ship with uvms."""
    data = resources.files("uvms.model") / "data"
    return sorted(p.name.removesuffix(".toml") for p in data.iterdir() if p.name.endswith(".toml"))


def resolve_vehicle_path(name_or_path: str | Path) -> Path:
    """A built-in vehicle name (``"aiauv"``) or a path to a TOML, URDF or xacro file."""
    text = str(name_or_path)
    if text in builtin_vehicles():
        return Path(str(resources.files("uvms.model") / "data" / f"{text}.toml"))
    path = Path(text)
    if path.suffix in (".toml", ".urdf", ".xacro") or path.exists():
        return path
    raise ConfigError("vehicle", f"unknown vehicle {text!r}", f"a TOML, URDF or xacro file, or one of "
                      f"{builtin_vehicles()}")


def load_spec(name_or_path: str | Path) -> tuple[VehicleSpec, Path]:
    """The validated spec of a vehicle and the file it came from: a vehicle TOML file, a URDF or xacro file, or a
    TOML file naming a URDF (``urdf = ...``) with overrides (:mod:`uvms.model.urdf`)."""
    from uvms.model import urdf

    path = resolve_vehicle_path(name_or_path)
    if urdf.is_urdf(path):
        return urdf.urdf_spec(path), path
    data = read_toml(path)
    if "urdf" in data:
        return urdf.urdf_spec(*urdf.read_override_file(path, data)), path
    return validate(VehicleSpec, data), path


def load_description(name_or_path: str | Path) -> VehicleDescription:
    """Parse, validate and resolve a vehicle file."""
    spec, path = load_spec(name_or_path)
    return describe(spec, source=str(path))


def _coefficients(vehicle: HydroCoefficients, link: HydroCoefficients) -> dict[str, float]:
    defaults = VehicleSpec.model_fields["hydrodynamics"].default
    out = {}
    for key in HydroCoefficients.model_fields:
        for source in (link, vehicle, defaults):
            value = getattr(source, key)
            if value is not None:
                out[key] = value
                break
    return out


def _tree_order(spec: VehicleSpec) -> tuple[int, list[int]]:
    """Index of the base link and the joints in topological order; ConfigError if they do not form a tree."""
    names = [link.name for link in spec.links]
    index = {}
    for i, name in enumerate(names):
        if name in index:
            raise ConfigError(f"links[{i}].name", f"duplicate link name {name!r} (as links[{index[name]}].name)",
                              "unique names")
        index[name] = i
    children: dict[str, int] = {}
    for j, joint in enumerate(spec.joints):
        for role in ("parent", "child"):
            if getattr(joint, role) not in index:
                raise ConfigError(f"joints[{j}].{role}", f"unknown link {getattr(joint, role)!r}", f"one of {names}")
        if joint.child in children:
            raise ConfigError(
                f"joints[{j}].child", f"link {joint.child!r} already has a parent (joints[{children[joint.child]}])",
                "each link is the child of at most one joint (a tree)",
            )
        if joint.child == joint.parent:
            raise ConfigError(f"joints[{j}].child", "a joint cannot connect a link to itself", "a different link")
        children[joint.child] = j
    roots = [n for n in names if n not in children]
    if len(roots) != 1:
        raise ConfigError(
            "joints", f"the joints leave {len(roots)} links without a parent ({roots})",
            "exactly one base link without a parent; every other link the child of one joint (a tree)",
        )
    placed = {roots[0]}
    order: list[int] = []
    remaining = list(range(len(spec.joints)))
    while remaining:
        ready = [j for j in remaining if spec.joints[j].parent in placed]
        if not ready:
            j = remaining[0]
            raise ConfigError(
                f"joints[{j}].parent", f"joint {spec.joints[j].name!r} is part of a cycle or disconnected",
                "joints whose parents form a tree rooted at the base link",
            )
        for j in ready:
            order.append(j)
            placed.add(spec.joints[j].child)
            remaining.remove(j)
    return index[roots[0]], order


_CYLINDER_ONLY = ("length_m", "radius_m", "hydrodynamics")
_BODY_ONLY = ("quadratic_damping",)
_BODY_REQUIRED = ("mass_kg", "inertia_cog_kg_m2", "displaced_volume_m3")


def _check_kind_keys(ls: LinkSpec, where: str) -> None:
    """The keys of a link's kind are given, and no key of the other kind."""
    if ls.kind == "cylinder":
        required, foreign = ("length_m", "radius_m"), _BODY_ONLY
    else:
        required, foreign = _BODY_REQUIRED, _CYLINDER_ONLY
    for key in required:
        if getattr(ls, key) is None:
            raise ConfigError(f"{where}.{key}", f"a {ls.kind} link needs {key}",
                              f"{ls.kind}: {', '.join(required)} (and the optional keys of its kind)")
    for key in foreign:
        if getattr(ls, key) is not None:
            other = "body" if ls.kind == "cylinder" else "cylinder"
            raise ConfigError(f"{where}.{key}", f"{key} is a key of a {other} link, not of a {ls.kind}",
                              f'kind = "{other}" for {key}, or drop it')


def _cylinder_link(ls: LinkSpec, spec: VehicleSpec, where: str) -> Link:
    """A cylinder: every omitted quantity from its geometry by strip theory."""
    rho = spec.fluid_density_kg_m3
    L, r = ls.length_m, ls.radius_m
    volume = ls.displaced_volume_m3 if ls.displaced_volume_m3 is not None else hydro.displaced_volume_m3(L, r)
    mass = ls.mass_kg if ls.mass_kg is not None else rho * volume
    cog = np.array(ls.cog_m if ls.cog_m is not None else (L / 2, 0.0, 0.0), dtype=float)
    cob = np.array(ls.cob_m if ls.cob_m is not None else (L / 2, 0.0, 0.0), dtype=float)
    check_on_link(cog, ls, f"{where}.cog_m", "the centre of gravity")
    check_on_link(cob, ls, f"{where}.cob_m", "the centre of buoyancy")
    if ls.inertia_cog_kg_m2 is not None:
        inertia_cog = np.array(ls.inertia_cog_kg_m2, dtype=float)
        check_rigid_inertia(inertia_cog, f"{where}.inertia_cog_kg_m2")
    else:
        inertia_cog = hydro.solid_cylinder_inertia_cog(mass, L, r)
    c = _coefficients(spec.hydrodynamics, ls.hydrodynamics or HydroCoefficients())
    if ls.added_mass is not None:
        added = np.array(ls.added_mass, dtype=float)
        check_added_mass(added, f"{where}.added_mass")
    else:
        added = hydro.strip_added_mass(L, r, rho, c["lateral_added_mass_coefficient"], c["axial_added_mass_ratio"])
    rigid = hydro.rigid_body_inertia(mass, cog, inertia_cog)
    check_spd(rigid + added, where, "the 6x6 generalized inertia M_RB + M_A (from mass_kg, cog_m, "
              "inertia_cog_kg_m2, added_mass and the hydrodynamics)", relative=True)
    if ls.linear_damping is not None:
        damping = np.array(ls.linear_damping, dtype=float)
        check_dissipative(damping, f"{where}.linear_damping")
    else:
        damping = hydro.strip_linear_damping(L, r, rho, c["linear_damping_coefficient"])
    check_finite(damping, f"{where}.linear_damping", "the linear damping")
    k_cross, k_surge, k_roll = hydro.quadratic_drag_gains(
        L, r, rho, c["cross_flow_drag_coefficient"], c["surge_drag_coefficient"], c["roll_drag_coefficient"])
    return Link(
        name=ls.name, length_m=L, radius_m=r, mass_kg=mass, displaced_volume_m3=volume, cog_m=cog, cob_m=cob,
        inertia_cog_kg_m2=inertia_cog, rigid_inertia=rigid, added_mass=added, linear_damping=damping,
        cross_flow_drag_gain=k_cross, quadratic_damping=np.array([k_surge, 0.0, 0.0, k_roll, 0.0, 0.0]),
    )


def _body_link(ls: LinkSpec, reach_m: float, extent_m: float, where: str) -> Link:
    """A general rigid body (Fossen 2021, ch. 6-7): every quantity given, in its own frame."""
    cog = np.array(ls.cog_m if ls.cog_m is not None else (0.0, 0.0, 0.0), dtype=float)
    cob = np.array(ls.cob_m if ls.cob_m is not None else cog, dtype=float)
    check_on_body(cog, extent_m, f"{where}.cog_m", "the centre of gravity")
    check_on_body(cob, extent_m, f"{where}.cob_m", "the centre of buoyancy")
    inertia_cog = np.array(ls.inertia_cog_kg_m2, dtype=float)
    check_rigid_inertia(inertia_cog, f"{where}.inertia_cog_kg_m2")
    added = np.array(ls.added_mass, dtype=float) if ls.added_mass is not None else np.zeros((6, 6))
    check_added_mass(added, f"{where}.added_mass")
    rigid = hydro.rigid_body_inertia(ls.mass_kg, cog, inertia_cog)
    check_spd(rigid + added, where, "the 6x6 generalized inertia M_RB + M_A (from mass_kg, cog_m, "
              "inertia_cog_kg_m2 and added_mass)", relative=True)
    damping = np.array(ls.linear_damping, dtype=float) if ls.linear_damping is not None else np.zeros((6, 6))
    check_dissipative(damping, f"{where}.linear_damping")
    quadratic = np.array(ls.quadratic_damping if ls.quadratic_damping is not None else np.zeros(6), dtype=float)
    return Link(
        name=ls.name, length_m=reach_m, radius_m=0.0, mass_kg=ls.mass_kg, displaced_volume_m3=ls.displaced_volume_m3,
        cog_m=cog, cob_m=cob, inertia_cog_kg_m2=inertia_cog, rigid_inertia=rigid, added_mass=added,
        linear_damping=damping, cross_flow_drag_gain=0.0, quadratic_damping=quadratic, kind="body",
    )


def _rotation(matrix, field: str) -> np.ndarray:
    R = np.array(matrix, dtype=float) if matrix is not None else np.eye(3)
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ConfigError(field, "not a proper rotation matrix", "an orthonormal matrix with det +1")
    return R


def _body_extents(spec: VehicleSpec) -> dict[str, float]:
    """Per general-body link, the radius about its origin of the sphere that holds its collision shapes (0 when
    it has none): the scale against which points on the body are checked."""
    extents = {ls.name: 0.0 for ls in spec.links if ls.kind == "body"}
    for k, ss in enumerate(spec.shapes):
        if ss.link in extents:
            bound = _shape(ss, f"shapes[{k}]").bounding_radius_m()
            extents[ss.link] = max(extents[ss.link], float(np.linalg.norm(ss.position_m)) + bound)
    return extents


def describe(spec: VehicleSpec, source: str = "") -> VehicleDescription:
    """Resolve a validated spec: compute every omitted quantity of a cylinder from its geometry (strip theory)."""
    rho = spec.fluid_density_kg_m3
    base, joint_order = _tree_order(spec)
    link_index = {ls.name: i for i, ls in enumerate(spec.links)}
    body_of_link = [base] + [link_index[spec.joints[j].child] for j in joint_order]
    position = {li: body for body, li in enumerate(body_of_link)}
    extents = _body_extents(spec)

    def offset_of(j: int) -> tuple:
        js = spec.joints[j]
        parent = spec.links[link_index[js.parent]]
        if js.offset_m is not None:
            return js.offset_m
        if parent.kind == "body":
            raise ConfigError(f"joints[{j}].offset_m", f"joint {js.name!r} has a general body as its parent "
                              f"({parent.name!r}), which has no length to default to", "the joint's position in "
                              "the parent frame")
        return (parent.length_m, 0.0, 0.0)

    def check_point(point, ls: LinkSpec, field: str, what: str) -> np.ndarray:
        point = np.array(point, dtype=float)
        if ls.kind == "cylinder":
            return check_mount(point, ls, field, what)
        check_on_body(point, extents[ls.name], field, what)
        return point

    links = []
    for li in body_of_link:
        ls = spec.links[li]
        where = f"links[{li}]"
        _check_kind_keys(ls, where)
        if ls.kind == "cylinder":
            links.append(_cylinder_link(ls, spec, where))
        else:
            reach = max((float(np.linalg.norm(offset_of(j))) for j, js in enumerate(spec.joints)
                         if js.parent == ls.name), default=0.0)
            links.append(_body_link(ls, reach, extents[ls.name], where))

    joints = []
    for j in joint_order:
        js = spec.joints[j]
        parent_li = link_index[js.parent]
        axis = check_unit(js.axis, f"joints[{j}].axis")
        offset = check_point(offset_of(j), spec.links[parent_li], f"joints[{j}].offset_m", "the joint")
        lo, hi = js.angle_limits_deg
        if not lo < hi:
            raise ConfigError(f"joints[{j}].angle_limits_deg", f"[{lo}, {hi}] is empty", "[lower, upper] with lower < upper")
        joints.append(Joint(
            name=js.name, parent=position[parent_li], child=position[link_index[js.child]], axis=axis,
            offset_m=offset, torque_limit_Nm=js.torque_limit_Nm, angle_limits_rad=(math.radians(lo), math.radians(hi)),
            rotation=_rotation(js.rotation, f"joints[{j}].rotation"),
        ))

    def body(name: str, field: str) -> int:
        if name not in link_index:
            raise ConfigError(field, f"unknown link {name!r}", f"one of {list(link_index)}")
        return position[link_index[name]]

    def mount(name: str, point, where: str, what: str) -> tuple[int, np.ndarray]:
        """(body index, position) of something mounted on link ``name``."""
        index = body(name, f"{where}.link")
        return index, check_point(point, spec.links[link_index[name]], f"{where}.position_m", what)

    thrusters = []
    for k, ts in enumerate(spec.thrusters):
        link, position_m = mount(ts.link, ts.position_m, f"thrusters[{k}]", "the thruster")
        thrusters.append(Thruster(
            name=ts.name, link=link, position_m=position_m,
            direction=check_unit(ts.direction, f"thrusters[{k}].direction"), max_thrust_N=ts.max_thrust_N,
            time_constant_s=ts.time_constant_s, max_reverse_thrust_N=ts.max_reverse_thrust_N,
        ))
    camera = None
    if spec.camera is not None:
        cs = spec.camera
        R = _rotation(cs.rotation, "camera.rotation")
        for key, value, size in (("cx_px", cs.cx_px, cs.width_px), ("cy_px", cs.cy_px, cs.height_px)):
            if not 0.0 <= value <= size:
                raise ConfigError(f"camera.{key}", f"the principal point {value:g} px lies outside the image",
                                  f"0 <= {key} <= {size} (the image's {'width' if key == 'cx_px' else 'height'})")
        link, position_m = mount(cs.link, cs.position_m, "camera", "the camera")
        camera = CameraMount(
            link=link, position_m=position_m, rotation=R,
            width_px=cs.width_px, height_px=cs.height_px, fx_px=cs.fx_px, fy_px=cs.fy_px, cx_px=cs.cx_px,
            cy_px=cs.cy_px,
        )
    frames = []
    taken = {"base", "camera", *link_index}
    for k, fs in enumerate(spec.frames):
        if fs.name in taken:
            raise ConfigError(f"frames[{k}].name", f"{fs.name!r} is already a frame (a link, 'base', 'camera' or "
                              "an earlier frame)", "a new name")
        taken.add(fs.name)
        link, position_m = mount(fs.link, fs.position_m, f"frames[{k}]", "the frame")
        frames.append(NamedFrame(fs.name, link, position_m, _rotation(fs.rotation, f"frames[{k}].rotation")))
    description = VehicleDescription(
        name=spec.name, description=spec.description, fluid_density_kg_m3=rho, gravity_m_s2=spec.gravity_m_s2,
        drag_strips=spec.drag_strips, links=tuple(links), joints=tuple(joints), thrusters=tuple(thrusters),
        camera=camera, source=source, frames=tuple(frames), hull=spec.hull,
    )
    hull = {shape.name: shape for shape in default_hull(description)} if spec.hull == "capsules" else {}
    extra = []
    for k, ss in enumerate(spec.shapes):
        where = f"shapes[{k}]"
        link, position_m = mount(ss.link, ss.position_m, where, "the shape")
        R = _rotation(ss.rotation, f"{where}.rotation")
        placed = PlacedShape(ss.name, _shape(ss, where), link, R, position_m)
        if ss.name in hull:
            if hull[ss.name].link != link:
                raise ConfigError(f"{where}.link", f"shape {ss.name!r} replaces the hull of link {ss.name!r} but "
                                  f"sits on {ss.link!r}", f"link {ss.name!r}, or another name for an extra shape")
            hull[ss.name] = placed
        elif any(e.name == ss.name for e in extra):
            raise ConfigError(f"{where}.name", f"{ss.name!r} is used twice", "unique shape names")
        else:
            extra.append(placed)
    return replace(description, shapes=tuple(hull.values()) + tuple(extra))


def _shape(ss: ShapeSpec, where: str):
    """The shape of a ``[[shapes]]`` entry: its kind's parameters given, the others not."""
    needs = {"sphere": ("radius_m",), "capsule": ("radius_m", "half_length_m"), "box": ("half_extents_m",)}[ss.kind]
    for key in ("radius_m", "half_length_m", "half_extents_m"):
        given = getattr(ss, key) is not None
        if given != (key in needs):
            problem = f"a {ss.kind} needs {key}" if not given else f"{key} is not a parameter of a {ss.kind}"
            raise ConfigError(f"{where}.{key}", problem, f"{ss.kind}: {', '.join(needs)}")
    if ss.kind == "sphere":
        return Sphere(ss.radius_m)
    if ss.kind == "capsule":
        return Capsule(ss.radius_m, ss.half_length_m)
    return Box(tuple(ss.half_extents_m))

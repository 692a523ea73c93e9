"""URDF and xacro import: a URDF robot with its hydrodynamic plugin blocks as a uvms vehicle.

``uvms.load_vehicle("file.urdf")`` (or ``.xacro``, expanded by xacrodoc without ROS, or a TOML file with
``urdf = "file.urdf"`` and overrides, :mod:`uvms.model.urdf_overrides`). The file is parsed with the standard
library's ``xml.etree`` (parsers such as yourdfpy drop the ``<gazebo>`` blocks the hydrodynamics live in).

What becomes what:

* the root link is the base; a ``revolute`` joint moves its child link (one uvms joint and body each);
* a ``fixed`` joint merges its child into the parent (:mod:`uvms.model.lumping`: inertia, volume, added mass and
  damping transformed to the parent frame), and the child stays a named frame (a tool or camera frame);
* a ``continuous`` joint that a thruster plugin names is a thruster, not a degree of freedom: its origin is the
  thruster's position and its axis the direction of positive thrust; its child (the propeller) is merged;
* the hydrodynamic blocks of UUV Simulator or gz-sim give each link's buoyancy, added mass and damping
  (:mod:`uvms.model.urdf_dialects`); a link with ``<uvms:strip_drag>`` is a cylinder with strip theory, every
  other link a general rigid body;
* collision shapes: ``box`` → box, ``sphere`` → sphere, ``cylinder`` → a capsule of the same length and radius
  (a box when it is shorter than its diameter), ``mesh`` → its bounding box (STL or OBJ), with a warning;
* every frame and matrix is turned from URDF's FLU to uvms's FRD (:mod:`uvms.model.urdf_frames`).

Refused, each with a ConfigError naming the element: a closed chain (a link that is the child of two joints, or a
cycle), a ``continuous`` joint that is not a thruster, a ``prismatic``, ``floating`` or ``planar`` joint, a moving
link without an ``<inertial>``, added mass that is not symmetric (within 1e-3 relative it is symmetrized, with a
warning), and what uvms cannot represent (quadratic cross terms, speed-dependent linear damping).
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from uvms.configfile import read_toml, validate
from uvms.errors import ConfigError
from uvms.model import urdf_frames as frd
from uvms.model.lumping import Lump, combined, moved
from uvms.model.urdf_dialects import (
    Dialects,
    LinkHydro,
    fluid_added_mass,
    numbers_of,
    read_dialects,
    uvms_tag,
)
from uvms.model.urdf_overrides import UrdfOverrides

URDF_SUFFIXES = (".urdf", ".xacro")


# --- text ---------------------------------------------------------------------------------------------------------
def urdf_text(path: Path) -> str:
    """The URDF of a ``.urdf`` file, or of a ``.xacro`` file expanded by xacrodoc (no ROS needed)."""
    if path.suffix == ".xacro" or path.name.endswith(".urdf.xacro"):
        try:
            from xacrodoc import XacroDoc
        except ImportError:  # pragma: no cover - xacrodoc is a dependency
            raise ConfigError("vehicle", f"{path} is a xacro file and xacrodoc is not installed",
                              "pip install 'uvms[urdf]' (xacrodoc), or a URDF file") from None
        try:
            return XacroDoc.from_file(str(path)).to_urdf_string()
        except Exception as exc:  # noqa: BLE001 (xacro raises many kinds; it says what went wrong)
            raise ConfigError("vehicle", f"xacro could not expand {path}: {exc}", "a valid xacro file") from None
    try:
        return path.read_text()
    except OSError as exc:
        raise ConfigError("vehicle", f"cannot read {path}: {exc.strerror}", "a readable URDF file") from None


# --- the parsed file, in URDF frames (FLU) ------------------------------------------------------------------------
@dataclass
class UrdfShape:
    name: str
    kind: str  # sphere, capsule, box
    params: dict
    rotation: np.ndarray  # R_link'_shape (URDF link frame)
    position_m: np.ndarray


@dataclass
class UrdfLink:
    name: str
    lump: Lump  # FLU, link frame
    has_inertial: bool
    shapes: list[UrdfShape] = field(default_factory=list)
    strip: dict | None = None


@dataclass
class UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str
    rotation: np.ndarray  # R_parent'_joint'
    position_m: np.ndarray
    axis: np.ndarray  # in the joint (child) frame
    lower: float | None
    upper: float | None
    effort: float | None


def _origin(element: ET.Element | None, where: str) -> tuple[np.ndarray, np.ndarray]:
    if element is None:
        return np.eye(3), np.zeros(3)
    xyz = numbers_of(element.get("xyz", "0 0 0"), f"{where}/origin@xyz", (3,))
    rpy = numbers_of(element.get("rpy", "0 0 0"), f"{where}/origin@rpy", (3,))
    return frd.rpy_to_rotation(rpy), xyz


def _inertial(link: ET.Element, where: str) -> tuple[Lump, bool]:
    inertial = link.find("inertial")
    if inertial is None:
        return Lump(), False
    R, com = _origin(inertial.find("origin"), f"{where}/inertial")
    mass_el = inertial.find("mass")
    mass = float(numbers_of(mass_el.get("value") if mass_el is not None else None, f"{where}/inertial/mass", (1,))[0])
    if mass <= 0.0:
        raise ConfigError(f"{where}/inertial/mass", f"{mass:g} kg", "a positive mass")
    el = inertial.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    values = {k: float(numbers_of(el.get(k, "0") if el is not None else "0", f"{where}/inertial/inertia@{k}",
                                  (1,))[0]) for k in keys}
    I = np.array([[values["ixx"], values["ixy"], values["ixz"]], [values["ixy"], values["iyy"], values["iyz"]],
                  [values["ixz"], values["iyz"], values["izz"]]])
    added = fluid_added_mass(inertial, f"{where}/inertial")
    lump = Lump(mass_kg=mass, com_m=com, inertia_com_kg_m2=R @ I @ R.T)
    if added is not None:
        lump = replace(lump, added_mass=added)
    return lump, True


def _package_path(uri: str, base: Path) -> Path | None:
    """A mesh's file: ``package://pkg/rest`` is looked up in the folders above the URDF, ``file://`` stripped."""
    if uri.startswith("file://"):
        return Path(uri[7:])
    if uri.startswith("package://"):
        package, _, rest = uri[10:].partition("/")
        for folder in (base, *base.parents):
            if (folder / package).is_dir():
                return folder / package / rest
            if folder.name == package:
                return folder / rest
        return None
    return base / uri


def mesh_bounds(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners of the vertices of an STL (binary or ASCII) or OBJ mesh."""
    suffix = path.suffix.lower()
    if suffix == ".obj":
        vertices = [line.split()[1:4] for line in path.read_text(errors="replace").splitlines()
                    if line.startswith("v ")]
        points = np.array(vertices, dtype=float)
    elif suffix == ".stl":
        data = path.read_bytes()
        if data[:5].lower() == b"solid" and b"facet" in data[:1024]:
            points = np.array([line.split()[1:4] for line in data.decode(errors="replace").splitlines()
                               if line.strip().startswith("vertex")], dtype=float)
        else:
            count = int(np.frombuffer(data[80:84], dtype="<u4")[0])
            records = np.frombuffer(data[84:84 + 50 * count], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                                              ("a", "<u2")]))
            points = records["v"].reshape(-1, 3).astype(float)
    else:
        raise ValueError(f"{suffix} meshes are not read (STL and OBJ are)")
    if points.size == 0:
        raise ValueError("the mesh has no vertices")
    return points.min(axis=0), points.max(axis=0)


def _shapes(link: ET.Element, where: str, base: Path) -> list[UrdfShape]:
    out = []
    collisions = link.findall("collision")
    for k, collision in enumerate(collisions):
        name = collision.get("name") or (link.get("name") if len(collisions) == 1 else f"{link.get('name')}_{k}")
        at = f"{where}/collision[{k}]"
        R, p = _origin(collision.find("origin"), at)
        geometry = collision.find("geometry")
        shape = geometry[0] if geometry is not None and len(geometry) else None
        if shape is None:
            continue
        if shape.tag == "sphere":
            out.append(UrdfShape(name, "sphere", {"radius_m": float(shape.get("radius"))}, R, p))
        elif shape.tag == "box":
            size = numbers_of(shape.get("size"), f"{at}/box@size", (3,))
            out.append(UrdfShape(name, "box", {"half_extents_m": 0.5 * size}, R, p))
        elif shape.tag == "cylinder":
            r, length = float(shape.get("radius")), float(shape.get("length"))
            if length >= 2.0 * r:  # a capsule along the cylinder's z axis (the capsule's x)
                R_axis = R @ frd.rpy_to_rotation((0.0, -math.pi / 2, 0.0))  # capsule x = cylinder z
                out.append(UrdfShape(name, "capsule", {"radius_m": r, "half_length_m": 0.5 * length - r}, R_axis, p))
            else:
                out.append(UrdfShape(name, "box", {"half_extents_m": np.array([r, r, 0.5 * length])}, R, p))
        elif shape.tag == "mesh":
            path = _package_path(shape.get("filename", ""), base)
            scale = numbers_of(shape.get("scale", "1 1 1"), f"{at}/mesh@scale", (3,))
            try:
                if path is None:
                    raise FileNotFoundError(shape.get("filename"))
                lo, hi = mesh_bounds(path)
            except (OSError, ValueError) as exc:
                warnings.warn(f"{at}: mesh {shape.get('filename')!r} skipped ({exc}); give the link a box, sphere "
                              "or cylinder", stacklevel=3)
                continue
            lo, hi = np.minimum(lo * scale, hi * scale), np.maximum(lo * scale, hi * scale)
            warnings.warn(f"{at}: mesh {shape.get('filename')!r} replaced by its bounding box "
                          f"{np.array2string(hi - lo, precision=3)} m", stacklevel=3)
            out.append(UrdfShape(name, "box", {"half_extents_m": 0.5 * (hi - lo)}, R, p + R @ (0.5 * (lo + hi))))
    return out


def _shape_volume(shape: UrdfShape) -> float:
    if shape.kind == "sphere":
        return 4.0 / 3.0 * math.pi * shape.params["radius_m"] ** 3
    if shape.kind == "box":
        return 8.0 * float(np.prod(shape.params["half_extents_m"]))
    r, h = shape.params["radius_m"], shape.params["half_length_m"]  # from a cylinder of length 2 (h + r)
    return math.pi * r * r * 2.0 * (h + r)


def _joint(element: ET.Element, where: str) -> UrdfJoint:
    R, p = _origin(element.find("origin"), where)
    axis_el = element.find("axis")
    axis = numbers_of(axis_el.get("xyz") if axis_el is not None else "1 0 0", f"{where}/axis@xyz", (3,))
    limit = element.find("limit")

    def attribute(key):
        return None if limit is None or limit.get(key) is None else float(limit.get(key))

    parent, child = element.find("parent"), element.find("child")
    if parent is None or child is None:
        raise ConfigError(where, "has no parent or child", "<parent link=...> and <child link=...>")
    return UrdfJoint(element.get("name", ""), element.get("type", ""), parent.get("link", ""), child.get("link", ""),
                     R, p, axis, attribute("lower"), attribute("upper"), attribute("effort"))


# --- from the file to a vehicle spec ------------------------------------------------------------------------------
@dataclass
class _Placement:
    """Where a URDF link ends up: on body ``body`` (a URDF link name that moves) at (R, p) in FLU."""

    body: str
    rotation: np.ndarray
    position_m: np.ndarray


def _tree(links: dict[str, UrdfLink], joints: list[UrdfJoint]) -> tuple[str, dict[str, list[UrdfJoint]]]:
    """The root link and each link's child joints; ConfigError for a closed chain."""
    parent_joint: dict[str, UrdfJoint] = {}
    children: dict[str, list[UrdfJoint]] = {name: [] for name in links}
    for joint in joints:
        where = f"joint {joint.name!r}"
        for role in ("parent", "child"):
            if getattr(joint, role) not in links:
                raise ConfigError(f"{where}/{role}", f"unknown link {getattr(joint, role)!r}", "a link of the file")
        if joint.child in parent_joint:
            raise ConfigError(where, f"closed chain: link {joint.child!r} is already the child of joint "
                              f"{parent_joint[joint.child].name!r}", "a tree: each link the child of one joint "
                              "(uvms does not simulate closed kinematic chains)")
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        cycle = sorted(set(links) - set(roots)) if not roots else roots
        raise ConfigError("robot", f"closed chain: {len(roots)} root links ({cycle})" if not roots else
                          f"{len(roots)} root links {roots}", "one tree with a single root link")
    reached, stack = {roots[0]}, [roots[0]]
    while stack:
        for joint in children[stack.pop()]:
            reached.add(joint.child)
            stack.append(joint.child)
    if len(reached) != len(links):
        raise ConfigError("robot", f"closed chain: links {sorted(set(links) - reached)} form a cycle",
                          "one tree with a single root link")
    return roots[0], children


def _thruster_joints(dialects: Dialects, joints: list[UrdfJoint]) -> dict[str, object]:
    by_name = {j.name: j for j in joints}
    by_child = {j.child: j for j in joints}
    out = {}
    for block in dialects.thrusters:
        joint = by_name.get(block.joint) if block.joint else by_child.get(block.link)
        if joint is None:
            raise ConfigError(block.element, f"names joint {block.joint!r} / link {block.link!r}, which the file "
                              "does not have", f"one of the joints {sorted(by_name)}")
        if joint.kind not in ("continuous", "revolute", "fixed"):
            raise ConfigError(f"joint {joint.name!r}", f"a thruster's joint of type {joint.kind!r}",
                              "a continuous joint (a thruster's propeller)")
        out[joint.name] = block
    return out


def _compose(outer: _Placement, R, p) -> _Placement:
    return _Placement(outer.body, outer.rotation @ R, outer.rotation @ p + outer.position_m)


def _number_list(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def parse_urdf(text: str, source: str, base: Path, overrides: UrdfOverrides | None = None
               ) -> tuple[dict, dict[str, _Placement]]:
    """A vehicle spec (a dict for :class:`~uvms.model.schema.VehicleSpec`) of a URDF, its links changed by the
    overrides' ``[links.NAME]``, and where every URDF link ended up (for overrides that name a merged link)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ConfigError("vehicle", f"{source} is not valid XML: {exc}", "a URDF file") from None
    if root.tag != "robot":
        raise ConfigError("vehicle", f"the root element of {source} is <{root.tag}>", "<robot>")
    links: dict[str, UrdfLink] = {}
    for element in root.findall("link"):
        name = element.get("name", "")
        if name in links:
            raise ConfigError(f"link {name!r}", "defined twice", "unique link names")
        lump, has_inertial = _inertial(element, f"link {name!r}")
        links[name] = UrdfLink(name, lump, has_inertial, _shapes(element, f"link {name!r}", base))
    joints = [_joint(element, f"joint {element.get('name', '')!r}") for element in root.findall("joint")]
    root_link, children = _tree(links, joints)
    dialects = read_dialects(root, {n: lk.lump.com_m for n, lk in links.items()},
                             {n: lk.lump.mass_kg for n, lk in links.items()})
    _apply_hydrodynamics(links, dialects)
    if overrides is not None:
        _override_links(links, overrides)
    thrusters = _thruster_joints(dialects, joints)

    # walk the tree: bodies (the root and revolute children), merged links with their placement
    placement = {root_link: _Placement(root_link, np.eye(3), np.zeros(3))}
    bodies, revolute, thruster_joints, merged = [root_link], [], [], []
    stack = [root_link]
    while stack:
        name = stack.pop(0)
        for joint in children[name]:
            where = f"joint {joint.name!r}"
            outer = _compose(placement[name], joint.rotation, joint.position_m)
            if joint.name in thrusters:
                thruster_joints.append((joint, outer))
                placement[joint.child] = outer
                merged.append((joint.child, False))
            elif joint.kind == "fixed":
                placement[joint.child] = outer
                merged.append((joint.child, True))
            elif joint.kind == "revolute":
                placement[joint.child] = _Placement(joint.child, np.eye(3), np.zeros(3))
                bodies.append(joint.child)
                revolute.append((joint, outer))
            elif joint.kind == "continuous":
                raise ConfigError(where, "a continuous joint that no thruster plugin names",
                                  "a revolute joint with limits (continuous joints are thrusters' propellers)")
            else:
                raise ConfigError(where, f"type {joint.kind!r}", "revolute, fixed, or continuous for a thruster "
                                  "(uvms models revolute joints only; a prismatic joint, e.g. a jaw, can be "
                                  "fixed and kept as a tool frame)")
            stack.append(joint.child)

    lumps = {name: links[name].lump for name in bodies}
    shapes = {name: [] for name in bodies}
    strips = {name: links[name].strip for name in bodies}
    projected: dict[str, list[str]] = {name: [] for name in bodies}
    for name, at in placement.items():
        if name not in bodies:
            if links[name].strip is not None:
                raise ConfigError(f"link {name!r}", "a strip-theory cylinder on a fixed joint",
                                  "uvms:strip_drag on a link that moves (or the drag as per-DOF damping)")
            lump = moved(links[name].lump, at.rotation, at.position_m)
            if not lump.quadratic_exact:
                projected[at.body].append(name)
            lumps[at.body] = combined(lumps[at.body], lump)
        shapes[at.body] += [replace(s, rotation=at.rotation @ s.rotation, position_m=at.rotation @ s.position_m
                                    + at.position_m) for s in links[name].shapes]
    for name in bodies:
        if lumps[name].mass_kg <= 0.0:
            raise ConfigError(f"link {name!r}", "has no <inertial> (nor do the links fixed to it)",
                              "an <inertial> with a mass and inertia on every link that moves")
        if projected[name]:
            warnings.warn(f"link {name!r}: the quadratic damping of the links fixed to it ("
                          f"{', '.join(projected[name])}) was projected on its axes; the coupling through their "
                          "offsets is dropped", stacklevel=2)

    vehicle = root.find(uvms_tag("vehicle"))
    spec: dict = {"name": root.get("name", "robot"), "hull": "none"}
    if dialects.fluid_density_kg_m3 is not None:
        spec["fluid_density_kg_m3"] = dialects.fluid_density_kg_m3
    strip_counts = {s["strips"] for s in strips.values() if s is not None and "strips" in s}
    if strip_counts:
        spec["drag_strips"] = strip_counts.pop()
    if vehicle is not None:
        for key, cast in (("description", str), ("gravity_m_s2", float), ("drag_strips", int), ("hull", str),
                          ("fluid_density_kg_m3", float)):
            if vehicle.get(key) is not None:
                spec[key] = cast(vehicle.get(key))
    spec["links"] = [_link_spec(name, lumps[name], strips[name]) for name in bodies]
    spec["joints"] = [_joint_spec(joint, outer) for joint, outer in revolute]
    spec["thrusters"] = [_thruster_spec(joint, outer, thrusters[joint.name]) for joint, outer in thruster_joints]
    _camera(root, spec)
    spec["frames"] = [_frame_spec(name, placement[name]) for name, named in merged if named]
    spec["shapes"] = [_shape_spec(s, body) for body in bodies for s in shapes[body]]
    return spec, placement


def _apply_hydrodynamics(links: dict[str, UrdfLink], dialects: Dialects) -> None:
    """Each link's lump gets its block's hydrodynamics (gz-sim: buoyancy from the collision shapes where no block
    gives it)."""
    for name, link in links.items():
        hydro = dialects.links.get(name)
        if hydro is None and dialects.name == "gz":
            hydro = LinkHydro(element=f"link {name!r}", buoyancy_from_collisions=True)
        if hydro is None:
            continue
        lump = link.lump
        if hydro.added_mass is not None and lump.added_mass.any():
            raise ConfigError(hydro.element, f"link {name!r} has added mass in its <inertial>/<fluid_added_mass> "
                              "and in its hydrodynamics block", "one of the two (gz-sim would count both)")
        changes = {}
        if hydro.buoyancy_from_collisions:
            volumes = [_shape_volume(s) for s in link.shapes]
            if sum(volumes) > 0.0:
                changes["volume_m3"] = float(sum(volumes))
                changes["cob_m"] = sum(v * s.position_m for v, s in zip(volumes, link.shapes)) / sum(volumes)
        if hydro.volume_m3 is not None:
            changes["volume_m3"] = hydro.volume_m3
        if hydro.cob_m is not None:
            changes["cob_m"] = hydro.cob_m
        for key in ("added_mass", "linear_damping", "quadratic_damping"):
            if getattr(hydro, key) is not None:
                changes[key] = getattr(hydro, key)
        link.lump = replace(lump, **changes)
        link.strip = hydro.strip


_LUMP_FIELDS = {  # override key: (lump field, FRD -> FLU)
    "mass_kg": ("mass_kg", float), "cog_m": ("com_m", frd.point), "inertia_cog_kg_m2": ("inertia_com_kg_m2", frd.inertia),
    "displaced_volume_m3": ("volume_m3", float), "cob_m": ("cob_m", frd.point), "added_mass": ("added_mass", frd.matrix6),
    "linear_damping": ("linear_damping", frd.matrix6), "quadratic_damping": ("quadratic_damping", np.asarray),
}


def _override_links(links: dict[str, UrdfLink], overrides: UrdfOverrides) -> None:
    """``[links.NAME]``: the link's own values replaced (given in uvms's FRD frame of the link)."""
    for name, changes in overrides.links.items():
        if name not in links:
            raise ConfigError(f"links.{name}", f"the URDF has no link {name!r}", f"one of {sorted(links)}")
        values = changes.model_dump(exclude_none=True)
        if "quadratic_damping" in values and links[name].strip is not None:
            raise ConfigError(f"links.{name}.quadratic_damping", "the link is a strip-theory cylinder",
                              "per-DOF quadratic damping on a general body")
        lump = links[name].lump
        updates = {_LUMP_FIELDS[k][0]: _LUMP_FIELDS[k][1](np.asarray(v, dtype=float) if not isinstance(v, float) else v)
                   for k, v in values.items()}
        links[name].lump = replace(lump, **updates)
        if "mass_kg" in values:
            links[name].has_inertial = True


def _link_spec(name: str, lump: Lump, strip: dict | None) -> dict:
    """A link of the spec, in FRD (the cylinder keeps its length and radius, a body its matrices)."""
    out = {"name": name, "mass_kg": lump.mass_kg, "cog_m": _number_list(frd.point(lump.com_m)),
           "inertia_cog_kg_m2": _number_list(frd.inertia(lump.inertia_com_kg_m2)),
           "displaced_volume_m3": lump.volume_m3, "cob_m": _number_list(frd.point(lump.cob_m)),
           "added_mass": _number_list(frd.matrix6(lump.added_mass)),
           "linear_damping": _number_list(frd.matrix6(lump.linear_damping))}
    if strip is None:
        return {**out, "kind": "body", "quadratic_damping": _number_list(lump.quadratic_damping)}
    return {**out, "kind": "cylinder", "length_m": strip["length_m"], "radius_m": strip["radius_m"],
            "hydrodynamics": {k: strip[k] for k in ("cross_flow_drag_coefficient", "surge_drag_coefficient",
                                                    "roll_drag_coefficient")}}


def _joint_spec(joint: UrdfJoint, outer: _Placement) -> dict:
    where = f"joint {joint.name!r}"
    out = {"name": joint.name, "parent": outer.body, "child": joint.child,
           "axis": _number_list(frd.point(joint.axis / np.linalg.norm(joint.axis))),
           "offset_m": _number_list(frd.point(outer.position_m)), "rotation": _number_list(frd.rotation(outer.rotation))}
    if joint.effort is not None and joint.effort > 0.0:
        out["torque_limit_Nm"] = joint.effort
    else:
        out["torque_limit_Nm"] = None  # to be given by the override file
    if joint.lower is not None and joint.upper is not None and joint.lower < joint.upper:
        out["angle_limits_deg"] = [math.degrees(joint.lower), math.degrees(joint.upper)]
    else:
        out["angle_limits_deg"] = None
    out["_where"] = where
    return out


def _thruster_spec(joint: UrdfJoint, outer: _Placement, block) -> dict:
    direction = outer.rotation @ (joint.axis / np.linalg.norm(joint.axis))
    return {"name": joint.name, "link": outer.body, "position_m": _number_list(frd.point(outer.position_m)),
            "direction": _number_list(frd.point(direction)), "max_thrust_N": block.max_thrust_N,
            "max_reverse_thrust_N": block.max_reverse_thrust_N, "time_constant_s": block.time_constant_s,
            "_where": block.element}


def _frame_spec(name: str, at: _Placement) -> dict:
    return {"name": name, "link": at.body, "position_m": _number_list(frd.point(at.position_m)),
            "rotation": _number_list(frd.rotation(at.rotation))}


def _shape_spec(shape: UrdfShape, body: str) -> dict:
    out = {"name": shape.name, "link": body, "kind": shape.kind, "position_m": _number_list(frd.point(shape.position_m)),
           "rotation": _number_list(frd.F @ shape.rotation)}
    return out | {k: (_number_list(v) if isinstance(v, np.ndarray) else v) for k, v in shape.params.items()}


def _camera(root: ET.Element, spec: dict) -> None:
    """``<uvms:camera>``'s table into the spec (its link resolved later, with the overrides)."""
    element = root.find(uvms_tag("camera"))
    if element is None:
        return
    camera = {"link": element.get("link", "")}
    for key in ("position_m", "rotation"):
        if element.get(key) is not None:
            values = numbers_of(element.get(key), f"uvms:camera@{key}", (3, 9))
            camera[key] = values.reshape(3, 3).tolist() if key == "rotation" else values.tolist()
    for key in ("width_px", "height_px"):
        if element.get(key) is not None:
            camera[key] = int(element.get(key))
    for key in ("fx_px", "fy_px", "cx_px", "cy_px"):
        if element.get(key) is not None:
            camera[key] = float(element.get(key))
    spec["camera"] = camera


# --- overrides and resolution -------------------------------------------------------------------------------------
def _resolve_mount(entry: dict, placement: dict[str, _Placement], where: str) -> dict:
    """A camera, frame or shape on a URDF link (perhaps a merged one): on its body, the pose composed (FRD)."""
    name = entry.get("link")
    if name not in placement:
        raise ConfigError(f"{where}.link", f"unknown link {name!r}", f"one of {sorted(placement)}")
    at = placement[name]
    R_body_link, p_body_link = frd.rotation(at.rotation), frd.point(at.position_m)
    R = np.asarray(entry["rotation"], dtype=float) if entry.get("rotation") is not None else None
    p = np.asarray(entry.get("position_m", (0.0, 0.0, 0.0)), dtype=float)
    out = dict(entry, link=at.body, position_m=_number_list(R_body_link @ p + p_body_link))
    if R is not None or at.body != name:
        out["rotation"] = _number_list(R_body_link @ (R if R is not None else
                                                      _default_rotation(where)))
    return out


def _default_rotation(where: str) -> np.ndarray:
    from uvms.model.schema import CameraSpec

    if where == "camera":
        return np.array(CameraSpec.model_fields["rotation"].default, dtype=float)
    return np.eye(3)


def apply_overrides(spec: dict, placement: dict[str, _Placement], overrides: UrdfOverrides | None) -> dict:
    """The spec with the override file's values, every mount resolved, and nothing missing."""
    o = overrides or UrdfOverrides(urdf="")
    for key in ("name", "description", "fluid_density_kg_m3", "gravity_m_s2", "drag_strips", "hull"):
        if getattr(o, key) is not None:
            spec[key] = getattr(o, key)
    names = {"thrusters": [t["name"] for t in spec["thrusters"]], "joints": [j["name"] for j in spec["joints"]]}
    for section, known in names.items():
        for name in getattr(o, section):
            if name not in known:
                raise ConfigError(f"{section}.{name}", f"the URDF has no {section[:-1]} {name!r}", f"one of {known}")
    for thruster in spec["thrusters"]:
        for source in (o.thruster_defaults, o.thrusters.get(thruster["name"])):
            for key, value in (source.model_dump(exclude_none=True) if source else {}).items():
                thruster[key] = value
        where = thruster.pop("_where")
        if thruster["max_thrust_N"] is None:
            raise ConfigError(f"thrusters.{thruster['name']}.max_thrust_N", f"{where} gives no thrust limit",
                              "the limit in the file beside the URDF: [thruster_defaults] or "
                              f"[thrusters.{thruster['name']}] max_thrust_N (and max_reverse_thrust_N)")
        for key in ("max_reverse_thrust_N", "time_constant_s"):
            if thruster[key] is None:
                del thruster[key]
    for joint in spec["joints"]:
        for key, value in (o.joints[joint["name"]].model_dump(exclude_none=True) if joint["name"] in o.joints
                           else {}).items():
            joint[key] = value
        where = joint.pop("_where")
        for key, what in (("torque_limit_Nm", "an effort limit"), ("angle_limits_deg", "angle limits")):
            if joint[key] is None:
                raise ConfigError(f"joints.{joint['name']}.{key}", f"{where} has no {what} (<limit>)",
                                  f"[joints.{joint['name']}] {key} in the file beside the URDF")
    if o.camera is not None:
        spec["camera"] = o.camera.model_dump()
    if spec.get("camera") is not None:
        # a fixed link that carries the camera is the camera frame, not another named frame
        spec["frames"] = [f for f in spec["frames"] if f["name"] != spec["camera"]["link"]]
        spec["camera"] = _resolve_mount(spec["camera"], placement, "camera")
    spec["frames"] = spec["frames"] + [_resolve_mount(f.model_dump(), placement, f"frames[{k}]")
                                       for k, f in enumerate(o.frames)]
    spec["shapes"] = spec["shapes"] + [
        {k: v for k, v in _resolve_mount(s.model_dump(), placement, f"shapes[{k}]").items() if v is not None}
        for k, s in enumerate(o.shapes)]
    return spec


# --- entry points -------------------------------------------------------------------------------------------------
def is_urdf(path: Path) -> bool:
    return path.suffix in URDF_SUFFIXES


def urdf_spec(path: Path, overrides: UrdfOverrides | None = None):
    """The validated :class:`~uvms.model.schema.VehicleSpec` of a URDF or xacro file and its overrides."""
    from uvms.model.schema import VehicleSpec

    spec, placement = parse_urdf(urdf_text(path), str(path), path.parent, overrides)
    return validate(VehicleSpec, apply_overrides(spec, placement, overrides), prefix="")


def read_override_file(path: Path, data: dict | None = None) -> tuple[Path, UrdfOverrides]:
    """(the URDF's path, the overrides) of a TOML file with ``urdf = ...``."""
    overrides = validate(UrdfOverrides, data if data is not None else read_toml(path))
    urdf = (path.parent / overrides.urdf).resolve()
    if not urdf.exists():
        raise ConfigError("urdf", f"{overrides.urdf!r}: no such file (relative to {path.parent})",
                          "the path of a URDF or xacro file, relative to this TOML file")
    if not is_urdf(urdf):
        raise ConfigError("urdf", f"{overrides.urdf!r} is not a .urdf or .xacro file", "a URDF or xacro file")
    return urdf, overrides

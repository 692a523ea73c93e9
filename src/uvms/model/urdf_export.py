"""URDF export: a uvms vehicle as a URDF with the hydrodynamic blocks of UUV Simulator or gz-sim.

``to_urdf(model_or_description, hydro="uuv" | "gz")``. :mod:`uvms.model.urdf` reads the result back to the same
vehicle (M, C, D, g and the quadratic drag to round-off): what neither dialect can say goes into uvms extension
elements that other tools ignore (:mod:`uvms.model.urdf_dialects`). Frames are turned from FRD to FLU
(:mod:`uvms.model.urdf_frames`).

Names (stable, e.g. for a ROS ``/robot_description``):

* a link of uvms is a URDF link of the same name (the base is the root), a joint a ``revolute`` joint of the same
  name, from the parent link to the child;
* thruster ``T`` is a ``continuous`` joint ``T`` (origin at the thruster, axis along positive thrust) to a
  massless link ``T_propeller``, with a thruster plugin naming the joint;
* a named frame ``F`` is a ``fixed`` joint ``F_joint`` to a massless link ``F``;
* the camera is a ``fixed`` joint ``camera_joint`` to a massless link ``camera_optical`` whose axes are the
  camera's (z along the optical axis, x right, y down: ROS's optical-frame convention), with its intrinsics in
  ``<uvms:camera>``;
* collision shapes are ``<collision>`` (and ``<visual>``) elements named after the shape; a capsule is written
  as a cylinder of its full length (read back as the same capsule).

Joint speed limits, which uvms does not have, are written as ``velocity="0"``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from uvms.errors import ConfigError
from uvms.model import urdf_frames as frd
from uvms.model.description import Link, VehicleDescription
from uvms.model.shapes import Box, Capsule, Sphere
from uvms.model.urdf_dialects import FORCES, STATES, UVMS_NS

HYDRO_DIALECTS = ("uuv", "gz")
CAMERA_LINK, CAMERA_JOINT = "camera_optical", "camera_joint"
_CYLINDER_TO_CAPSULE = frd.rpy_to_rotation((0.0, math.pi / 2, 0.0))  # R_capsule_cylinder: cylinder z = capsule x


def _num(value) -> str:
    """The shortest text that reads back as the same float (numpy scalars included)."""
    return repr(float(value))


def _text(values) -> str:
    return " ".join(_num(v) for v in np.ravel(values))


def _sub(parent: ET.Element, tag: str, text: str | None = None, **attributes) -> ET.Element:
    element = ET.SubElement(parent, tag, {k: str(v) for k, v in attributes.items()})
    if text is not None:
        element.text = text
    return element


def _uvms(tag: str) -> str:
    return f"{{{UVMS_NS}}}{tag}"


def _origin(parent: ET.Element, R, p) -> None:
    _sub(parent, "origin", xyz=_text(p), rpy=_text(frd.rotation_to_rpy(R)))


def closest_per_dof_drag(link: Link) -> np.ndarray:
    """The per-DOF quadratic damping closest to a cylinder's strip drag, about its origin: sway and heave
    k_cross L, pitch and yaw k_cross L⁴/4 (the strip integral for a pure translation or rotation), surge and roll
    its own gains."""
    if link.kind != "cylinder":
        return link.quadratic_damping
    k, L = link.cross_flow_drag_gain, link.length_m
    d = link.quadratic_damping.copy()
    d[1] = d[2] = k * L
    d[4] = d[5] = k * L**4 / 4.0
    return d


def _strip_element(parent: ET.Element, link: Link, d: VehicleDescription) -> None:
    rho, L, r = d.fluid_density_kg_m3, link.length_m, link.radius_m
    _sub(parent, _uvms("strip_drag"), length_m=_num(L), radius_m=_num(r), strips=d.drag_strips,
         cross_flow_drag_coefficient=_num(link.cross_flow_drag_gain / (rho * r)),
         surge_drag_coefficient=_num(link.surge_drag_gain / (0.5 * rho * math.pi * r * r)),
         roll_drag_coefficient=_num(link.roll_drag_gain / (0.5 * rho * math.pi * L * r**4)))


def _link(robot: ET.Element, link: Link, shapes) -> None:
    element = _sub(robot, "link", name=link.name)
    inertial = _sub(element, "inertial")
    _sub(inertial, "origin", xyz=_text(frd.point(link.cog_m)), rpy="0.0 0.0 0.0")
    _sub(inertial, "mass", value=_num(link.mass_kg))
    I = frd.inertia(link.inertia_cog_kg_m2)
    _sub(inertial, "inertia", ixx=_num(I[0, 0]), ixy=_num(I[0, 1]), ixz=_num(I[0, 2]), iyy=_num(I[1, 1]),
         iyz=_num(I[1, 2]), izz=_num(I[2, 2]))
    for placed in shapes:
        for tag in ("visual", "collision"):
            part = _sub(element, tag, name=placed.name)
            R = frd.F @ placed.rotation
            shape = placed.shape
            if isinstance(shape, Capsule):
                R = R @ _CYLINDER_TO_CAPSULE
            _origin(part, R, frd.point(placed.position_m))
            geometry = _sub(part, "geometry")
            if isinstance(shape, Sphere):
                _sub(geometry, "sphere", radius=_num(shape.radius_m))
            elif isinstance(shape, Box):
                _sub(geometry, "box", size=_text(2.0 * np.asarray(shape.half_extents_m)))
            else:
                _sub(geometry, "cylinder", radius=_num(shape.radius_m),
                     length=_num(2.0 * (shape.half_length_m + shape.radius_m)))


def _massless(robot: ET.Element, name: str) -> None:
    _sub(robot, "link", name=name)


def _joint_element(robot: ET.Element, name: str, parent: str, child: str, R, p, kind: str = "fixed",
                   axis=None) -> None:
    joint = _sub(robot, "joint", name=name, type=kind)
    _sub(joint, "parent", link=parent)
    _sub(joint, "child", link=child)
    _origin(joint, R, p)
    if axis is not None:
        _sub(joint, "axis", xyz=_text(axis))


def _uuv_block(gazebo: ET.Element, d: VehicleDescription) -> None:
    plugin = _sub(gazebo, "plugin", name="uuv_plugin", filename="libuuv_underwater_object_ros_plugin.so")
    _sub(plugin, "fluid_density", _num(d.fluid_density_kg_m3))
    _sub(plugin, "flow_velocity_topic", "hydrodynamics/current_velocity")
    for link in d.links:
        block = _sub(plugin, "link", name=link.name)
        _sub(block, "neutrally_buoyant", "0")
        _sub(block, "volume", _num(link.displaced_volume_m3))
        _sub(block, "center_of_buoyancy", _text(frd.point(link.cob_m - link.cog_m)))  # relative to the CoG, FLU
        model = _sub(block, "hydrodynamic_model")
        _sub(model, "type", "fossen")
        _sub(model, "added_mass", _text(link.added_mass))  # UUV Simulator's matrices are FRD
        _sub(model, "linear_damping", _text(-link.linear_damping))
        _sub(model, "quadratic_damping", _text(-closest_per_dof_drag(link)))
        if link.kind == "cylinder":
            _strip_element(model, link, d)


def _gz_block(robot: ET.Element, d: VehicleDescription) -> None:
    for link in d.links:
        plugin = _sub(_sub(robot, "gazebo"), "plugin", name="gz::sim::systems::Hydrodynamics",
                      filename="gz-sim-hydrodynamics-system")
        _sub(plugin, "link_name", link.name)
        _sub(plugin, "water_density", _num(d.fluid_density_kg_m3))
        A, D = frd.matrix6(link.added_mass), frd.matrix6(link.linear_damping)  # FLU for gz-sim
        for i, f in enumerate(FORCES):
            for j, s in enumerate(STATES):
                if A[i, j] or i == j:
                    _sub(plugin, f"{f}Dot{s}", _num(-A[i, j]))
        for i, f in enumerate(FORCES):
            for j, s in enumerate(STATES):
                if D[i, j] or i == j:
                    _sub(plugin, f"{f}{s}", _num(-D[i, j]))
        for i, (f, s) in enumerate(zip(FORCES, STATES)):
            _sub(plugin, f"{f}{s}abs{s}", _num(-float(closest_per_dof_drag(link)[i])))
        _sub(plugin, _uvms("buoyancy"), volume_m3=_num(link.displaced_volume_m3),
             cob_m=_text(frd.point(link.cob_m)))
        if link.kind == "cylinder":
            _strip_element(plugin, link, d)


def _thruster_block(robot: ET.Element, thruster, d: VehicleDescription, hydro: str) -> None:
    gazebo = _sub(robot, "gazebo")
    if hydro == "uuv":
        plugin = _sub(gazebo, "plugin", name=f"{thruster.name}_thruster", filename="libuuv_thruster_ros_plugin.so")
        _sub(plugin, "linkName", f"{thruster.name}_propeller")
        _sub(plugin, "jointName", thruster.name)
        _sub(plugin, "thrustMin", _num(-thruster.reverse_limit_N))
        _sub(plugin, "thrustMax", _num(thruster.max_thrust_N))
        dynamics = _sub(plugin, "dynamics")
        if thruster.time_constant_s > 0.0:
            _sub(dynamics, "type", "FirstOrder")
            _sub(dynamics, "timeConstant", _num(thruster.time_constant_s))
        else:
            _sub(dynamics, "type", "ZeroOrder")
        conversion = _sub(plugin, "conversion")
        _sub(conversion, "type", "Basic")
        _sub(conversion, "rotorConstant", "1.0")
    else:
        plugin = _sub(gazebo, "plugin", name="gz::sim::systems::Thruster", filename="gz-sim-thruster-system")
        _sub(plugin, "joint_name", thruster.name)
        _sub(plugin, "fluid_density", _num(d.fluid_density_kg_m3))
        _sub(plugin, "max_thrust_cmd", _num(thruster.max_thrust_N))
        _sub(plugin, "min_thrust_cmd", _num(-thruster.reverse_limit_N))
        _sub(plugin, _uvms("thruster"), time_constant_s=_num(thruster.time_constant_s))


def _check_unique(names: list[str], what: str) -> None:
    seen = set()
    for name in names:
        if name in seen:
            raise ConfigError("to_urdf", f"two URDF {what} would be named {name!r}",
                              "vehicle, thruster and frame names that give unique URDF names (see urdf_export)")
        seen.add(name)


def to_urdf(source, hydro: str = "uuv") -> str:
    """The URDF of a :class:`~uvms.model.vehicle.VehicleModel` or a
    :class:`~uvms.model.description.VehicleDescription`, its hydrodynamics in the ``hydro`` dialect
    (``"uuv"``: UUV Simulator, ``"gz"``: gz-sim)."""
    if hydro not in HYDRO_DIALECTS:
        raise ConfigError("hydro", f"got {hydro!r}", "'uuv' or 'gz'")
    d: VehicleDescription = source.description if hasattr(source, "description") and not isinstance(
        source, VehicleDescription) else source
    names = [link.name for link in d.links]
    _check_unique(names + [f"{t.name}_propeller" for t in d.thrusters] + [f.name for f in d.frames]
                  + ([CAMERA_LINK] if d.camera is not None else []), "links")
    _check_unique([j.name for j in d.joints] + [t.name for t in d.thrusters] + [f"{f.name}_joint" for f in d.frames]
                  + ([CAMERA_JOINT] if d.camera is not None else []), "joints")
    ET.register_namespace("uvms", UVMS_NS)
    robot = ET.Element("robot", {"name": d.name})
    _sub(robot, _uvms("vehicle"), description=d.description, fluid_density_kg_m3=_num(d.fluid_density_kg_m3),
         gravity_m_s2=_num(d.gravity_m_s2), drag_strips=d.drag_strips, hull="none")
    for b, link in enumerate(d.links):
        _link(robot, link, [s for s in d.shapes if s.link == b])
    for joint in d.joints:
        element = _sub(robot, "joint", name=joint.name, type="revolute")
        _sub(element, "parent", link=names[joint.parent])
        _sub(element, "child", link=names[joint.child])
        _origin(element, frd.rotation(joint.rotation), frd.point(joint.offset_m))
        _sub(element, "axis", xyz=_text(frd.point(joint.axis)))
        lo, hi = joint.angle_limits_rad
        _sub(element, "limit", effort=_num(joint.torque_limit_Nm), lower=_num(lo), upper=_num(hi), velocity="0")
    for thruster in d.thrusters:
        _massless(robot, f"{thruster.name}_propeller")
        _joint_element(robot, thruster.name, names[thruster.link], f"{thruster.name}_propeller", np.eye(3),
               frd.point(thruster.position_m), kind="continuous", axis=frd.point(thruster.direction))
    for frame in d.frames:
        _massless(robot, frame.name)
        _joint_element(robot, f"{frame.name}_joint", names[frame.link], frame.name, frd.rotation(frame.rotation),
               frd.point(frame.position_m))
    if d.camera is not None:
        c = d.camera
        _massless(robot, CAMERA_LINK)
        _joint_element(robot, CAMERA_JOINT, names[c.link], CAMERA_LINK, frd.F @ c.rotation, frd.point(c.position_m))
        _sub(robot, _uvms("camera"), link=CAMERA_LINK, position_m="0.0 0.0 0.0", rotation=_text(frd.F),
             width_px=c.width_px, height_px=c.height_px, fx_px=_num(c.fx_px), fy_px=_num(c.fy_px),
             cx_px=_num(c.cx_px), cy_px=_num(c.cy_px))
    if hydro == "uuv":
        _uuv_block(_sub(robot, "gazebo"), d)
    else:
        _gz_block(robot, d)
    for thruster in d.thrusters:
        _thruster_block(robot, thruster, d, hydro)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"

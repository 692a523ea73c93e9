"""The robot's frames as tf: the URDF's tree, with the joints that move from uvms's forward kinematics.

This is what ROS's robot_state_publisher does for a URDF: every joint is a transform from its parent link to its
child link, the fixed ones once (``/tf_static``), the moving ones at every sample (``/tf``). Here the URDF is the
one of :func:`uvms.model.urdf_export.to_urdf`, whose link frames are FLU (REP 103), and:

* the base is placed in the world by ``world`` → ``base_link`` (REP 105's name for the frame rigidly attached to
  the base), and ``base_link`` → the URDF's root link (the base, e.g. ``link1``) is the identity, on
  ``/tf_static``; a vehicle whose root link is named ``base_link`` has no such edge;
* a revolute joint's transform comes from the poses of its two links that uvms's forward kinematics give
  (:func:`uvms.dynamics.link_poses`), turned from FRD to FLU (:mod:`uvms.export.frames`), so the tree composes to
  uvms's poses whatever the URDF's round-off;
* the other joints (fixed: the camera's optical frame and named frames; continuous: the thrusters' propellers,
  which uvms does not spin, at angle 0) are static: their ``<origin>`` as the URDF writes it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from uvms.dynamics import link_poses
from uvms.export.frames import R_ENU_NED, body_pose_enu_flu, relative_pose_flu
from uvms.model.urdf_frames import rpy_to_rotation
from uvms.model.vehicle import VehicleModel

WORLD_FRAME = "world"
"""The fixed frame of the bag: ENU (x east, y north, z up; REP 103), its origin uvms's world origin."""
WORLD_NED_FRAME = "world_ned"
"""uvms's own world frame (NED, same origin), a static child of ``world`` for whoever wants NED coordinates."""
BASE_FRAME = "base_link"
"""REP 105's frame of the vehicle's base: FLU, at the base's origin (the root link's frame of the URDF)."""


@dataclass(frozen=True)
class UrdfJoint:
    """A joint of a URDF: its ``kind`` (``revolute``, ``continuous``, ``fixed``, ...), its links and its origin
    (R_parent_child, p_parent_child at angle 0, in the URDF's FLU link frames)."""

    name: str
    kind: str
    parent: str
    child: str
    R: np.ndarray
    p: np.ndarray


@dataclass(frozen=True)
class Transforms:
    """Transforms ``parent`` → ``child`` of one tf edge at ``n`` samples: ``R`` (n, 3, 3), ``p`` (n, 3)."""

    parent: str
    child: str
    R: np.ndarray
    p: np.ndarray


def urdf_joints(urdf_xml: str) -> list[UrdfJoint]:
    """The joints of a URDF, in file order."""
    robot = ET.fromstring(urdf_xml)
    joints = []
    for element in robot.findall("joint"):
        origin = element.find("origin")
        xyz = (origin.get("xyz") if origin is not None else None) or "0 0 0"
        rpy = (origin.get("rpy") if origin is not None else None) or "0 0 0"
        joints.append(UrdfJoint(element.get("name"), element.get("type"), element.find("parent").get("link"),
                                element.find("child").get("link"), rpy_to_rotation([float(a) for a in rpy.split()]),
                                np.array([float(a) for a in xyz.split()])))
    return joints


def root_link(urdf_xml: str) -> str:
    """The URDF's root link: the one that is no joint's child."""
    robot = ET.fromstring(urdf_xml)
    children = {j.find("child").get("link") for j in robot.findall("joint")}
    roots = [link.get("name") for link in robot.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ValueError(f"the URDF has {len(roots)} root links: {roots}")
    return roots[0]


def moving_joint_names(urdf_xml: str) -> list[str]:
    """The joints that ``/joint_states`` names (every joint that is not fixed), in file order."""
    return [j.name for j in urdf_joints(urdf_xml) if j.kind not in ("fixed", "floating", "planar")]


class RobotTree:
    """The tf tree of a vehicle and its URDF: :meth:`static_transforms` once, :meth:`moving_transforms` for the
    configurations of a log."""

    def __init__(self, model: VehicleModel, urdf_xml: str):
        self.model = model
        self.root = root_link(urdf_xml)
        links = [link.name for link in model.description.links]
        if self.root != links[0]:
            raise ValueError(f"the URDF's root link {self.root!r} is not the vehicle's base {links[0]!r}")
        joints = urdf_joints(urdf_xml)
        self.revolute = [(j, links.index(j.parent), links.index(j.child)) for j in joints if j.kind == "revolute"]
        self.fixed = [j for j in joints if j.kind != "revolute"]

    def static_transforms(self) -> list[Transforms]:
        """One sample each: ``world`` → ``world_ned``, ``base_link`` → the root (unless the root is
        ``base_link``), and every joint that does not move."""
        edges = [Transforms(WORLD_FRAME, WORLD_NED_FRAME, R_ENU_NED[None], np.zeros((1, 3)))]
        if self.root != BASE_FRAME:
            edges.append(Transforms(BASE_FRAME, self.root, np.eye(3)[None], np.zeros((1, 3))))
        edges += [Transforms(j.parent, j.child, j.R[None], j.p[None]) for j in self.fixed]
        return edges

    def moving_transforms(self, T_world_link: np.ndarray) -> list[Transforms]:
        """For the link poses of n samples (n, n_bodies, 4, 4) (NED/FRD, :func:`link_poses_of`): ``world`` →
        ``base_link``, then every revolute joint."""
        R_w, p_w = T_world_link[..., :3, :3], T_world_link[..., :3, 3]
        edges = [Transforms(WORLD_FRAME, BASE_FRAME, *body_pose_enu_flu(R_w[:, 0], p_w[:, 0]))]
        for joint, a, b in self.revolute:
            edges.append(Transforms(joint.parent, joint.child,
                                    *relative_pose_flu(R_w[:, a], p_w[:, a], R_w[:, b], p_w[:, b])))
        return edges


def link_poses_of(model: VehicleModel, q: np.ndarray) -> np.ndarray:
    """T_world_link (n, n_bodies, 4, 4) of configurations q (n, nq): uvms's forward kinematics
    (:func:`uvms.dynamics.link_poses`), the base being body 0."""
    q = np.asarray(q, dtype=float).reshape(-1, model.nq)
    if len(q) == 0:
        return np.zeros((0, model.n_bodies, 4, 4))
    return np.stack([link_poses(model, row) for row in q])


def camera_poses(model: VehicleModel, T_world_link: np.ndarray) -> np.ndarray | None:
    """T_world_camera (n, 4, 4) from the link poses: the camera's link composed with its mount (None without a
    camera)."""
    mount = model.description.camera
    if mount is None:
        return None
    T_link_camera = np.eye(4)
    T_link_camera[:3, :3] = mount.rotation
    T_link_camera[:3, 3] = mount.position_m
    return T_world_link[:, mount.link] @ T_link_camera

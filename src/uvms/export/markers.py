"""The environment of a run (``scene.json``) as one ``visualization_msgs/MarkerArray``, in the ENU world.

The bodies are those of ``scene["bodies"]`` (:mod:`uvms.viz.replay` describes the format): a sphere, a box, a
capsule (a cylinder with two spheres), a plane (a seabed: a thin square slab below its xy plane, centred under the
run), a cone (a receptacle funnel about its x axis: a triangle mesh of its inner surface). Then the station's
markers (``markers_world_m``), the docked (or held) camera position (``docked_camera_position_m``) and the
obstacle's safe-zone sphere d_min (``scene["obstacle"]``), when the scene has them. Poses go from NED to ENU
(:mod:`uvms.export.frames`); a shape keeps its own axes. Every marker is in ``ns`` "bodies", "station" or
"targets", ``id`` counting from 0, and never expires.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.export import ros as R
from uvms.export.frames import frame_pose_enu, quaternions_xyzw
from uvms.model.urdf_frames import rpy_to_rotation

COLORS = {
    "obstacle": (0.85, 0.33, 0.10, 0.8), "station": (0.55, 0.55, 0.60, 0.9), "seabed": (0.76, 0.70, 0.50, 0.6),
    "other": (0.30, 0.55, 0.75, 0.7), "marker": (1.0, 1.0, 1.0, 1.0), "target": (0.20, 0.80, 0.20, 0.9),
    "safe_zone": (0.85, 0.33, 0.10, 0.15),
}
SEABED_THICKNESS_M = 0.02
CONE_SEGMENTS = 48
_CYLINDER_TO_X = rpy_to_rotation((0.0, math.pi / 2, 0.0))  # a Marker's cylinder is along z, a capsule along x


def environment_markers(T, scene: dict, stamp_ns: int, frame_id: str, around_ned=None) -> object:
    """The MarkerArray of the scene's environment at ``stamp_ns``; ``around_ned`` (k, 3) the points (the base's
    path) a plane is centred under and sized to."""
    markers: list = []

    def add(ns, kind, p_ned, R_ned=None, scale=(1.0, 1.0, 1.0), rgba=COLORS["other"], points=()):
        R_ned = np.eye(3) if R_ned is None else np.asarray(R_ned, dtype=float)
        R_enu, p_enu = frame_pose_enu(R_ned, np.asarray(p_ned, dtype=float))
        markers.append(T.Marker(
            header=R.header(T, stamp_ns, frame_id), ns=ns, id=sum(m.ns == ns for m in markers), type=kind,
            action=T.Marker.ADD, pose=R.pose(T, p_enu, quaternions_xyzw(R_enu)), scale=R.vector3(T, scale),
            color=R.color(T, rgba), lifetime=T.Duration(sec=0, nanosec=0), frame_locked=False,
            points=[R.point(T, x) for x in points], colors=[], texture_resource="",
            texture=T.CompressedImage(header=R.header(T, 0, ""), format="", data=np.zeros(0, np.uint8)),
            uv_coordinates=[], text="", mesh_resource="",
            mesh_file=T.MeshFile(filename="", data=np.zeros(0, np.uint8)), mesh_use_embedded_materials=False))

    for body in scene.get("bodies") or ():
        shape, name = body.get("shape"), str(body.get("name", ""))
        p = np.asarray(body.get("position_m", (0.0, 0.0, 0.0)), dtype=float)
        Rs = np.asarray(body.get("rotation", np.eye(3)), dtype=float)
        rgba = COLORS.get(name, COLORS["other"])
        if shape == "sphere":
            add("bodies", T.Marker.SPHERE, p, Rs, [2.0 * body["radius_m"]] * 3, rgba)
        elif shape == "box":
            add("bodies", T.Marker.CUBE, p, Rs, 2.0 * np.asarray(body["half_extents_m"], dtype=float), rgba)
        elif shape == "capsule":
            r, h = float(body["radius_m"]), float(body["half_length_m"])
            add("bodies", T.Marker.CYLINDER, p, Rs @ _CYLINDER_TO_X, (2 * r, 2 * r, 2 * h), rgba)
            for end in (-h, h):
                add("bodies", T.Marker.SPHERE, p + Rs[:, 0] * end, Rs, [2 * r] * 3, rgba)
        elif shape == "plane":
            centre, side = _plane_patch(p, Rs, around_ned)
            add("bodies", T.Marker.CUBE, p + Rs @ (centre - [0.0, 0.0, SEABED_THICKNESS_M / 2]), Rs,
                (side, side, SEABED_THICKNESS_M), rgba)
        elif shape == "cone":
            add("bodies", T.Marker.TRIANGLE_LIST, p, Rs, (1.0, 1.0, 1.0), rgba,
                points=_funnel_triangles(float(body["seat_radius_m"]), float(body["mouth_radius_m"]),
                                         float(body["depth_m"])))
    if scene.get("markers_world_m"):
        add("station", T.Marker.SPHERE_LIST, (0.0, 0.0, 0.0), scale=(0.04, 0.04, 0.04), rgba=COLORS["marker"],
            points=np.reshape(scene["markers_world_m"], (-1, 3)))  # in the marker's frame: NED axes
    if scene.get("docked_camera_position_m") is not None:
        add("targets", T.Marker.SPHERE, scene["docked_camera_position_m"], scale=(0.06, 0.06, 0.06),
            rgba=COLORS["target"])
    obstacle = scene.get("obstacle") or {}
    if obstacle.get("d_min_m") and obstacle.get("center_m") is not None:
        add("targets", T.Marker.SPHERE, obstacle["center_m"], scale=[2.0 * obstacle["d_min_m"]] * 3,
            rgba=COLORS["safe_zone"])
    return T.MarkerArray(markers=markers)


def _plane_patch(p, Rs, around_ned) -> tuple[np.ndarray, float]:
    """The centre (in the plane's frame, on its surface) and side of the square drawn of an infinite plane: under
    the points ``around_ned``, 4 m beyond them, at least 10 m."""
    if around_ned is None or len(around_ned) == 0:
        return np.zeros(3), 10.0
    local = (np.asarray(around_ned, dtype=float) - p) @ Rs  # the points in the plane's frame
    lo, hi = local[:, :2].min(axis=0), local[:, :2].max(axis=0)
    return np.array([*(lo + hi) / 2, 0.0]), float(max(10.0, (hi - lo).max() + 8.0))


def _funnel_triangles(seat_r: float, mouth_r: float, depth: float) -> np.ndarray:
    """The inner surface of a funnel about x, the seat circle at x = 0 and the mouth at x = depth: two triangles
    per segment, (6 × CONE_SEGMENTS, 3) points in the funnel's frame."""
    a = np.linspace(0.0, 2 * np.pi, CONE_SEGMENTS + 1)
    ring = lambda x, r: np.column_stack([np.full_like(a, x), r * np.cos(a), r * np.sin(a)])
    seat, mouth = ring(0.0, seat_r), ring(depth, mouth_r)
    tris = [[seat[i], mouth[i], mouth[i + 1], seat[i], mouth[i + 1], seat[i + 1]] for i in range(CONE_SEGMENTS)]
    return np.asarray(tris).reshape(-1, 3)

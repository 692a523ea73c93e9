"""Camera poses that look at a docking station: for tests, benchmarks and studies of the rendered camera."""

from __future__ import annotations

import numpy as np

from uvms.spatial import rotation_about_axis, transform
from uvms.vision.camera import PinholeCamera
from uvms.vision.markers import DockingStation


def facing_pose(
    station: DockingStation,
    distance_m: float,
    tilt_deg: float = 0.0,
    axis_camera=(0.0, 1.0, 0.0),
    offset_camera_m=(0.0, 0.0),
) -> np.ndarray:
    """T_world_camera ``distance_m`` in front of the face on its normal, looking at it (the docked
    orientation), turned by ``tilt_deg`` about ``axis_camera`` and moved sideways by ``offset_camera_m``
    (camera x, y)."""
    T = station.docked_camera_pose(distance_m)
    axis = np.asarray(axis_camera, float)
    R = T[:3, :3] @ rotation_about_axis(axis / np.linalg.norm(axis), np.radians(tilt_deg))
    return transform(R, T[:3, 3] + T[:3, :3] @ np.array([*offset_camera_m, 0.0]))


def random_view(
    station: DockingStation,
    camera: PinholeCamera,
    rng: np.random.Generator,
    distance_m: tuple,
    max_tilt_deg: float = 25.0,
    margin_px: float = 40.0,
) -> np.ndarray:
    """A random T_world_camera at a distance drawn from ``distance_m`` (low, high), tilted about a random axis
    by up to ``max_tilt_deg`` and offset sideways, with every marker centre at least ``margin_px`` inside the
    image."""
    while True:
        d = rng.uniform(*distance_m)
        axis = rng.normal(size=3)
        T = facing_pose(station, d, rng.uniform(0.0, max_tilt_deg), axis, rng.uniform(-0.1, 0.1, 2) * d)
        if camera.visible(T, station.markers_world(), margin_px=margin_px):
            return T

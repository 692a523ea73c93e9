"""Docking station: connector pose, marker lights, docked camera pose and desired image features.

Station frame (origin at the connector centre, docs/vehicle-model.md §4):
    * x is the face normal, pointing **out of the face**, towards an approaching vehicle;
    * y and z span the face; for a vertical face (:meth:`DockingStation.facing`) z points down (NED z) and
      y = z × x completes the right-handed frame, so the station frame is the NED frame turned by the yaw of
      the outward normal.

Default markers: four lights on a square of side 0.30 m centred on the connector, in the face plane (x = 0),
numbered as they appear in the docked image (upright camera, see below), clockwise from the top left:

    marker 1 (0, +h, −h)  top left        marker 2 (0, −h, −h)  top right
    marker 4 (0, +h, +h)  bottom left     marker 3 (0, −h, +h)  bottom right        (h = side/2)

Docked camera pose: the camera centre sits ``standoff_m`` in front of the connector on the face normal,
``o = position_m + standoff · x_station``, looking at the face. Its axes, in station coordinates, are
    camera z = −x_station (optical axis into the face), camera x = −y_station, camera y = +z_station,
which is right-handed and keeps the image upright (image down = station z = down for a vertical face): it is
the frame of a forward-looking camera on a vehicle that faces the dock with zero roll and pitch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uvms.errors import ConfigError
from uvms.spatial import rotation_about_axis, transform
from uvms.vision.camera import Observation, PinholeCamera

DEFAULT_MARKER_SIDE_M = 0.30
"""Side of the default marker square (docs/vehicle-model.md §4)."""

DEFAULT_STANDOFF_M = 0.5
"""Camera distance Z* from the station face when docked (docs/vehicle-model.md §4)."""

R_STATION_CAMERA_DOCKED = np.array(
    [
        [0.0, 0.0, -1.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    ]
)
"""Rotation of the docked camera in the station frame: columns are camera x, y, z = −y_s, +z_s, −x_s."""
R_STATION_CAMERA_DOCKED.setflags(write=False)


def square_marker_offsets(side_m: float = DEFAULT_MARKER_SIDE_M) -> np.ndarray:
    """Marker positions (4, 3) in the station frame: a square of side ``side_m`` in the face plane x = 0.

    Numbered as seen in the docked image, clockwise from the top left (module docstring).
    """
    if not (np.isfinite(side_m) and side_m > 0.0):
        raise ConfigError("dock.marker_side_m", f"must be a positive length, got {side_m!r}", "> 0 m")
    h = 0.5 * side_m
    return np.array(
        [
            [0.0, +h, -h],
            [0.0, -h, -h],
            [0.0, -h, +h],
            [0.0, +h, +h],
        ]
    )


def _check_standoff(standoff_m: float) -> None:
    if not (np.isfinite(standoff_m) and standoff_m > 0.0):
        raise ConfigError("dock.standoff_m", f"must be a positive distance, got {standoff_m!r}", "> 0 m")


@dataclass(frozen=True, eq=False)
class DockingStation:
    """A docking station face with marker lights (frames in the module docstring).

    ``position_m`` (3,) connector centre in the inertial NED frame; ``rotation`` (3×3) R_world_station;
    ``marker_offsets_m`` (N, 3), N ≥ 4, marker positions in the station frame (default: the 0.30 m square).
    The arrays are stored as read-only copies.
    """

    position_m: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    marker_offsets_m: np.ndarray = field(default_factory=square_marker_offsets)

    def __post_init__(self) -> None:
        p = np.array(self.position_m, dtype=float)
        R = np.array(self.rotation, dtype=float)
        M = np.array(self.marker_offsets_m, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(
                "dock.position_m", f"must be 3 finite numbers, got shape {p.shape}", "[x, y, z] m"
            )
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ConfigError("dock.rotation", f"must be a finite 3×3 matrix, got shape {R.shape}")
        orthogonality = float(np.max(np.abs(R.T @ R - np.eye(3))))
        if orthogonality > 1e-9 or np.linalg.det(R) < 0.0:
            raise ConfigError(
                "dock.rotation",
                f"is not a rotation matrix (max |RᵀR − I| = {orthogonality:.1e}, "
                f"det = {np.linalg.det(R):.3f})",
                "a 3×3 orthonormal matrix with determinant +1",
            )
        if M.ndim != 2 or M.shape[1] != 3 or M.shape[0] < 4 or not np.all(np.isfinite(M)):
            raise ConfigError(
                "dock.marker_offsets_m",
                f"must be N ≥ 4 finite points (N, 3), got shape {M.shape}",
                "(N, 3), N ≥ 4",
            )
        for name, a in (("position_m", p), ("rotation", R), ("marker_offsets_m", M)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @classmethod
    def facing(
        cls, position_m: np.ndarray, yaw_rad: float, side_m: float = DEFAULT_MARKER_SIDE_M
    ) -> DockingStation:
        """A vertical face whose outward normal has heading ``yaw_rad`` (NED, rotation about +z).

        R_world_station = R_z(yaw): x_station = (cos ψ, sin ψ, 0), z_station = (0, 0, 1) (down). A vehicle
        docks with heading ψ + π. Markers: the square of side ``side_m``.
        """
        R = rotation_about_axis(np.array([0.0, 0.0, 1.0]), float(yaw_rad))
        return cls(
            position_m=np.asarray(position_m, dtype=float),
            rotation=R,
            marker_offsets_m=square_marker_offsets(side_m),
        )

    @property
    def n_markers(self) -> int:
        """Number of markers N (the feature vector has 2N entries)."""
        return int(self.marker_offsets_m.shape[0])

    @property
    def face_normal_world(self) -> np.ndarray:
        """Outward unit normal of the face (x_station) in the inertial frame."""
        return self.rotation[:, 0].copy()

    def markers_world(self) -> np.ndarray:
        """Marker positions (N, 3) in the inertial NED frame: position_m + R_world_station · offset."""
        return self.position_m + self.marker_offsets_m @ self.rotation.T

    def docked_camera_pose(self, standoff_m: float = DEFAULT_STANDOFF_M) -> np.ndarray:
        """T_world_camera (4×4) of the docked camera: ``standoff_m`` in front of the connector, looking at it.

        Orientation R_world_camera = R_world_station · R_STATION_CAMERA_DOCKED (module docstring).
        """
        _check_standoff(standoff_m)
        R_world_camera = self.rotation @ R_STATION_CAMERA_DOCKED
        o_world_camera = self.position_m + standoff_m * self.rotation[:, 0]
        return transform(R_world_camera, o_world_camera)

    def desired_observation(
        self, camera: PinholeCamera, standoff_m: float = DEFAULT_STANDOFF_M
    ) -> Observation:
        """The observation of the markers from the docked pose; raises VisibilityError if they do not fit."""
        return camera.observe(self.docked_camera_pose(standoff_m), self.markers_world())

    def desired_features(self, camera: PinholeCamera, standoff_m: float = DEFAULT_STANDOFF_M) -> np.ndarray:
        """Desired feature vector p* = [x1, y1, x2, y2, ...] (2N,) seen from the docked pose (Eq. (20))."""
        return np.array(self.desired_observation(camera, standoff_m).features)

    def desired_depths_m(self, standoff_m: float = DEFAULT_STANDOFF_M) -> np.ndarray:
        """Desired depths Z*_i (N,) of the markers in the docked camera frame: standoff − x_offset_i."""
        _check_standoff(standoff_m)
        return standoff_m - self.marker_offsets_m[:, 0]

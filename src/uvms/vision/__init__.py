"""Vision: pinhole camera, docking-station markers, interaction matrix and the IBVS law (CONTROLLER.md §8).

Frames: the camera frame has z along the optical axis, x right, y down (``uvms.conventions``); the station
frame has x out of the dock face, towards the vehicle (``uvms.vision.markers``). Twists are (linear,
angular), the camera twist ν_c is expressed in the camera frame.
"""

from __future__ import annotations

from uvms.vision.camera import Observation, PinholeCamera
from uvms.vision.ibvs import IBVS, FilteredDerivative
from uvms.vision.interaction import (
    DEPTH_MODES,
    depth_for_interaction,
    interaction_matrix,
    interaction_matrix_for_mode,
    point_interaction_matrix,
)
from uvms.vision.markers import (
    DEFAULT_MARKER_SIDE_M,
    DEFAULT_STANDOFF_M,
    R_STATION_CAMERA_DOCKED,
    DockingStation,
    square_marker_offsets,
)

__all__ = [
    "DEFAULT_MARKER_SIDE_M",
    "DEFAULT_STANDOFF_M",
    "DEPTH_MODES",
    "IBVS",
    "R_STATION_CAMERA_DOCKED",
    "DockingStation",
    "FilteredDerivative",
    "Observation",
    "PinholeCamera",
    "depth_for_interaction",
    "interaction_matrix",
    "interaction_matrix_for_mode",
    "point_interaction_matrix",
    "square_marker_offsets",
]

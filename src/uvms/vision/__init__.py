"""Vision: pinhole camera, docking-station markers, interaction matrix and the IBVS law (docs/controller.md §8);
the rendered camera (docs/camera.md): the station's marker board, its image through water, and fiducial
detection.

Frames: the camera frame has z along the optical axis, x right, y down (``uvms.conventions``); the station
frame has x out of the dock face, towards the vehicle (``uvms.vision.markers``). Twists are (linear,
angular), the camera twist ν_c is expressed in the camera frame.

The rendered camera needs OpenCV (``pip install "uvms[vision]"``); it is imported on first use, so ``import
uvms.vision`` works without it.
"""

from __future__ import annotations

from uvms.vision.board import DEFAULT_MARKER_DICTIONARY, DEFAULT_MARKER_SIZE_M, MarkerBoard
from uvms.vision.camera import Observation, PinholeCamera
from uvms.vision.detect import Detection, MarkerDetector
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
from uvms.vision.optics import WATER_PRESETS, Daylight, Lamp, Water, water_preset
from uvms.vision.rendered import RenderedCamera
from uvms.vision.sensor import Sensor

__all__ = [
    "DEFAULT_MARKER_DICTIONARY",
    "DEFAULT_MARKER_SIDE_M",
    "DEFAULT_MARKER_SIZE_M",
    "DEFAULT_STANDOFF_M",
    "DEPTH_MODES",
    "IBVS",
    "R_STATION_CAMERA_DOCKED",
    "WATER_PRESETS",
    "Daylight",
    "Detection",
    "DockingStation",
    "FilteredDerivative",
    "Lamp",
    "MarkerBoard",
    "MarkerDetector",
    "Observation",
    "PinholeCamera",
    "RenderedCamera",
    "Sensor",
    "Water",
    "depth_for_interaction",
    "interaction_matrix",
    "interaction_matrix_for_mode",
    "point_interaction_matrix",
    "square_marker_offsets",
    "water_preset",
]

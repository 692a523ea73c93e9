"""Fiducial detection: the board's markers in an 8-bit image, as image features matched by id.

``cv2.aruco.ArucoDetector`` finds square candidates by adaptive thresholding, decodes their bits against the
dictionary (Garrido-Jurado et al. 2014; AprilTag 36h11: Olson 2011) and refines the four corners. The feature
of a marker is its centre: the intersection of the diagonals through the refined corners, which is the exact
image of the square's centre under any perspective (a projective map keeps lines and their intersections),
unlike the corners' mean. A corner bias that is the same at all four corners (corners pulled towards the
centre, or away) moves both ends of each diagonal along it and leaves their intersection nearly in place.

Coordinates: pixel positions are continuous, the camera's convention (``uvms.vision.render``): OpenCV's
corners plus ½ px (except the AprilTag refinement's, which are continuous already). Features are normalized, x
= (u − c_x)/f_x, y = (v − c_y)/f_y, the convention of the ideal camera (``PinholeCamera.observe``), stacked
[x₁, y₁, x₂, y₂, …] in the station's marker order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError
from uvms.vision._cv import require_cv2
from uvms.vision.board import MarkerBoard, marker_dictionary
from uvms.vision.camera import PinholeCamera

REFINEMENTS = ("contour", "subpix", "apriltag", "none")
"""Corner refinement methods (``cv2.aruco.CORNER_REFINE_*``), the default first; docs/camera.md compares
them."""

_CORNER_OFFSET_PX = {"contour": 0.5, "subpix": 0.5, "none": 0.5, "apriltag": 0.0}
"""Continuous pixels minus OpenCV's corners, by refinement: the contour-based methods report integer-centred
pixel coordinates, the AprilTag quad fit already the continuous convention (measured: +0.45 px in u and v
otherwise)."""


@dataclass(frozen=True, eq=False)
class Detection:
    """The markers found in one image.

    ``features`` (2N,) normalized centres, NaN for a marker not found; ``found`` (N,) bool; ``centers_px`` (N,
    2) and ``corners_px`` (N, 4, 2) (top left, top right, bottom right, bottom left of each marker as printed)
    in continuous pixels, NaN where not found; ``rejected_ids``: decoded ids that are not on the board, or
    that were decoded more than once (then that marker counts as not found).
    """

    features: np.ndarray
    found: np.ndarray
    centers_px: np.ndarray
    corners_px: np.ndarray
    rejected_ids: tuple[int, ...] = ()

    @property
    def n_found(self) -> int:
        return int(np.count_nonzero(self.found))

    @property
    def all_found(self) -> bool:
        return bool(np.all(self.found))


def diagonal_intersections(corners: np.ndarray) -> np.ndarray:
    """The intersection (..., 2) of the diagonals 0–2 and 1–3 of quadrilaterals (..., 4, 2)."""
    c = np.asarray(corners, float)
    h = np.concatenate([c, np.ones(c.shape[:-1] + (1,))], axis=-1)
    p = np.cross(np.cross(h[..., 0, :], h[..., 2, :]), np.cross(h[..., 1, :], h[..., 3, :]))
    return p[..., :2] / p[..., 2:3]


class MarkerDetector:
    """Detects ``board``'s markers in images of ``camera``, with corner refinement ``refinement``
    (:data:`REFINEMENTS`); ``parameters`` overrides fields of ``cv2.aruco.DetectorParameters`` by name."""

    def __init__(
        self,
        board: MarkerBoard,
        camera: PinholeCamera,
        refinement: str = "contour",
        parameters: dict | None = None,
    ):
        if refinement not in REFINEMENTS:
            raise ConfigError(
                "camera.corner_refinement", f"unknown refinement {refinement!r}", ", ".join(REFINEMENTS)
            )
        self.board = board
        self.camera = camera
        self.refinement = refinement
        self.parameters = dict(parameters or {})
        self._row_of_id = {int(marker_id): row for row, marker_id in enumerate(board.marker_ids)}
        self._detector = None
        self._make_detector()  # fail early on a bad parameter name

    def __getstate__(self) -> dict:  # the OpenCV detector does not pickle; it is rebuilt on first use
        state = self.__dict__.copy()
        state["_detector"] = None
        return state

    def _make_detector(self):
        cv2 = require_cv2()
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = getattr(cv2.aruco, f"CORNER_REFINE_{self.refinement.upper()}")
        for name, value in self.parameters.items():
            if not hasattr(params, name):
                raise ConfigError(
                    f"camera.detector.{name}",
                    "is not a field of cv2.aruco.DetectorParameters",
                    "e.g. adaptiveThreshConstant, cornerRefinementWinSize, minMarkerPerimeterRate",
                )
            setattr(params, name, value)
        self._detector = cv2.aruco.ArucoDetector(marker_dictionary(self.board.dictionary), params)
        return self._detector

    def detect(self, image: np.ndarray) -> Detection:
        """The board's markers in ``image`` (H×W uint8 grey, or H×W×3 uint8 RGB, converted with BT.601
        luma)."""
        cv2 = require_cv2()
        img = np.asarray(image)
        if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
            raise ValueError(f"image must be H×W or H×W×3 uint8, got {img.dtype} of shape {img.shape}")
        if img.shape[:2] != (self.camera.height_px, self.camera.width_px):
            raise ValueError(
                f"image is {img.shape[1]}×{img.shape[0]} px, the camera's is "
                f"{self.camera.width_px}×{self.camera.height_px} px"
            )
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
        detector = self._detector or self._make_detector()
        corner_list, ids, _ = detector.detectMarkers(grey)
        n = self.board.n_markers
        corners = np.full((n, 4, 2), np.nan)
        seen = np.zeros(n, int)
        rejected = []
        offset = _CORNER_OFFSET_PX[self.refinement]
        for quad, marker_id in zip(corner_list, [] if ids is None else ids.ravel().tolist()):
            row = self._row_of_id.get(int(marker_id))
            if row is None:
                rejected.append(int(marker_id))
                continue
            seen[row] += 1
            corners[row] = quad.reshape(4, 2) + offset
        for row in np.flatnonzero(seen > 1):
            corners[row] = np.nan
            rejected.append(int(self.board.marker_ids[row]))
        found = seen == 1
        centers = np.full((n, 2), np.nan)
        if found.any():
            centers[found] = diagonal_intersections(corners[found])
        features = self.camera.to_normalized(centers).reshape(-1)
        return Detection(features, found, centers, corners, tuple(rejected))

"""The docking station's marker board: square fiducial markers whose centres are the station's feature points.

Board frame ``b``: its origin is the connector centre moved onto the plane of the markers, and its axes are
those of the docked camera (``R_STATION_CAMERA_DOCKED``):

    x_b = −y_station (image right, docked),  y_b = +z_station (image down),  z_b = −x_station (into the face).

So a camera in front of the face sees the board upright and not mirrored, and marker i, at station offset (x₀,
y_i, z_i), has its centre at board coordinates (−y_i, z_i). Every marker is upright (its top row towards −y_b)
and square, of side ``marker_size_m`` measured over its black border (the OpenCV "marker length"); the board
is the white rectangle around the markers, ``margin_m`` wider than them on every side.

Texture: one channel of "ink", 255 on white and 0 on black, at ``texels_per_m``; texel (i, j) (column i, row
j) is centred at board point (x_min + (i + ½)/texels_per_m, y_min + (j + ½)/texels_per_m), and mip level L
(the texture ``cv2.pyrDown``-ed L times) has texel (i, j) centred where level-0 texel (2ᴸi, 2ᴸj) is (pyrDown
centres output pixel i on input pixel 2i), which :meth:`MarkerBoard.texel_to_board` encodes.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError
from uvms.spatial import transform
from uvms.vision._cv import require_cv2
from uvms.vision.markers import R_STATION_CAMERA_DOCKED, DockingStation

DEFAULT_MARKER_DICTIONARY = "apriltag_36h11"
"""AprilTag 36h11 (Olson 2011): 587 ids, minimum Hamming distance 11, the usual choice for robust
detection."""

DEFAULT_MARKER_SIZE_M = 0.15
"""Side of each marker's black square. With the default 0.30 m square of centres, a 0.5 m standoff and the 500
px focal length of the 640×480 camera, it is the largest size whose docked image keeps every marker inside the
frame (its outer edge 15 px from the top and bottom edges)."""

MAX_MIP_LEVEL = 6
"""Mip levels 0 … 6 (down to 1/64 of the texture's resolution); the texture's size is a multiple of 2⁶
texels."""

_COPLANAR_TOLERANCE_M = 1e-9


def dictionary_names() -> tuple[str, ...]:
    """The marker dictionaries that OpenCV provides, by the names :func:`marker_dictionary` takes."""
    cv2 = require_cv2()
    return tuple(
        sorted({name[len("DICT_") :].lower() for name in dir(cv2.aruco) if name.startswith("DICT_")})
    )


@functools.cache
def marker_dictionary(name: str):
    """The OpenCV dictionary ``name``: e.g. ``"apriltag_36h11"``, ``"aruco_original"``, ``"4x4_50"`` (case and
    a ``DICT_`` prefix are ignored). ConfigError on ``dock.marker_dictionary`` for an unknown name."""
    cv2 = require_cv2()
    wanted = str(name).upper()
    wanted = wanted if wanted.startswith("DICT_") else "DICT_" + wanted
    for attribute in dir(cv2.aruco):
        if attribute.upper() == wanted and attribute.startswith("DICT_"):
            return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, attribute))
    raise ConfigError(
        "dock.marker_dictionary", f"unknown marker dictionary {name!r}", ", ".join(dictionary_names())
    )


def dictionary_size(name: str) -> int:
    """The number of marker ids in the dictionary ``name``."""
    return int(marker_dictionary(name).bytesList.shape[0])


def dictionary_cells(name: str) -> int:
    """Cells across a marker of the dictionary ``name``: its bits plus the one-cell black border on each
    side."""
    return int(marker_dictionary(name).markerSize) + 2


@dataclass(frozen=True, eq=False)
class MarkerBoard:
    """A planar board of square markers at the station's feature points (frames and texture: module
    docstring).

    Build it with :meth:`for_station`. ``T_world_board`` (4×4); ``centers_board_m`` (N, 2) the marker centres
    (x_b, y_b), which are the station's ``markers_world()``; ``marker_ids`` (N,) the dictionary id of each
    marker; ``extent_board_m`` (x_min, y_min, x_max, y_max) of the white board; ``mip_levels`` the ink
    textures (uint8), level 0 first. The arrays are read-only.
    """

    T_world_board: np.ndarray
    centers_board_m: np.ndarray
    marker_ids: np.ndarray
    marker_size_m: float
    dictionary: str
    extent_board_m: tuple[float, float, float, float]
    texels_per_m: float
    mip_levels: tuple[np.ndarray, ...]
    reflectance_white: float
    reflectance_black: float

    @classmethod
    def for_station(
        cls,
        station: DockingStation,
        *,
        dictionary: str = DEFAULT_MARKER_DICTIONARY,
        marker_size_m: float = DEFAULT_MARKER_SIZE_M,
        marker_ids: tuple[int, ...] | None = None,
        margin_m: float | None = None,
        texels_per_cell: int = 16,
        reflectance_white: float = 0.85,
        reflectance_black: float = 0.05,
    ) -> MarkerBoard:
        """The board of ``station``: marker i (``marker_ids[i]``, default i) centred on its feature i.

        ``dictionary`` and ``marker_size_m`` are the config keys ``dock.marker_dictionary`` and
        ``dock.marker_size_m``; ``margin_m`` (default: two cells, a quarter of a 36h11 marker) is the white
        border around the outermost markers; ``texels_per_cell`` sets the texture's resolution; the
        reflectances are those of matte white and black print (diffuse, Lambertian).

        The markers must lie in one plane parallel to the face (equal station x), and neighbours must keep at
        least one white cell between them.
        """
        cv2 = require_cv2()
        cells = dictionary_cells(dictionary)
        size = _positive("dock.marker_size_m", marker_size_m, "m")
        tpc = int(texels_per_cell)
        if tpc != texels_per_cell or tpc < 2:
            raise ConfigError(
                "camera.texels_per_cell", f"must be an integer ≥ 2, got {texels_per_cell!r}", "≥ 2"
            )
        if not 0.0 <= reflectance_black < reflectance_white <= 1.0:
            raise ConfigError(
                "dock.marker_reflectance",
                f"black {reflectance_black!r} and white "
                f"{reflectance_white!r} must satisfy 0 ≤ black < white ≤ 1",
                "0 ≤ black < white ≤ 1",
            )
        offsets = station.marker_offsets_m
        n = offsets.shape[0]
        x0 = float(offsets[0, 0])
        if np.max(np.abs(offsets[:, 0] - x0)) > _COPLANAR_TOLERANCE_M:
            raise ConfigError(
                "dock.marker_offsets_m",
                f"the rendered camera draws the markers on one flat board, but their x offsets (out of the "
                f"face) differ: {np.round(offsets[:, 0], 4).tolist()} m",
                "markers in one plane parallel to the face (equal x)",
            )
        ids = np.arange(n) if marker_ids is None else np.asarray(marker_ids)
        capacity = dictionary_size(dictionary)
        if (
            ids.shape != (n,)
            or not np.issubdtype(ids.dtype, np.integer)
            or len(set(ids.tolist())) != n
            or ids.min() < 0
            or ids.max() >= capacity
        ):
            raise ConfigError(
                "dock.marker_ids",
                f"must be {n} distinct ids of {dictionary}, got {np.asarray(marker_ids).tolist()}",
                f"distinct integers in 0 … {capacity - 1}",
            )
        centers = np.column_stack([-offsets[:, 1], offsets[:, 2]])
        _check_spacing(centers, size, cells)
        cell = size / cells
        margin = 2.0 * cell if margin_m is None else _positive("dock.board_margin_m", margin_m, "m")
        if margin < cell - 1e-12:
            raise ConfigError(
                "dock.board_margin_m",
                f"{margin:g} m is less than one cell of the markers "
                f"({cell:g} m): a detector needs a white border around each marker",
                f"≥ {cell:g} m",
            )

        texels_per_m = tpc / cell
        granule = 2**MAX_MIP_LEVEL
        lo = centers.min(axis=0) - 0.5 * size - margin
        hi = centers.max(axis=0) + 0.5 * size + margin
        shape_texels = np.ceil((hi - lo) * texels_per_m / granule).astype(int) * granule
        lo = 0.5 * (lo + hi) - 0.5 * shape_texels / texels_per_m  # centred, widened to whole mip granules
        hi = lo + shape_texels / texels_per_m

        ink = np.full((shape_texels[1], shape_texels[0]), 255, np.uint8)
        side_texels = cells * tpc
        pad = tpc  # one white cell around each marker image, so that a sub-texel shift blends into white
        for centre, marker_id in zip(centers, ids):
            image = cv2.aruco.generateImageMarker(
                marker_dictionary(dictionary), int(marker_id), side_texels, borderBits=1
            )
            image = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
            # texture column of the padded image's first texel centre: its left edge lies pad texels left of
            # the marker's, whose centre lies half a marker left of the marker centre
            left = (centre[0] - 0.5 * size - lo[0]) * texels_per_m - pad
            top = (centre[1] - 0.5 * size - lo[1]) * texels_per_m - pad
            i0, j0 = int(np.floor(left)), int(np.floor(top))
            shift = np.array([[1.0, 0.0, left - i0], [0.0, 1.0, top - j0]])
            k = image.shape[0] + 1
            patch = cv2.warpAffine(
                image, shift, (k, k), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=255
            )
            window = ink[j0 : j0 + k, i0 : i0 + k]
            np.minimum(window, patch[: window.shape[0], : window.shape[1]], out=window)
        levels = [ink]
        for _ in range(MAX_MIP_LEVEL):
            levels.append(cv2.pyrDown(levels[-1]))
        for level in levels:
            level.setflags(write=False)

        R_world_board = station.rotation @ R_STATION_CAMERA_DOCKED
        T_world_board = transform(R_world_board, station.position_m + x0 * station.rotation[:, 0])
        T_world_board.setflags(write=False)
        centers.setflags(write=False)
        ids = ids.astype(int)
        ids.setflags(write=False)
        return cls(
            T_world_board,
            centers,
            ids,
            size,
            dictionary,
            (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
            float(texels_per_m),
            tuple(levels),
            float(reflectance_white),
            float(reflectance_black),
        )

    @property
    def n_markers(self) -> int:
        return int(self.centers_board_m.shape[0])

    def texel_to_board(self, level: int = 0) -> np.ndarray:
        """3×3 map of homogeneous texel coordinates (i, j, 1) of mip ``level`` to board coordinates (x_b, y_b,
        1)."""
        step = 2.0**level / self.texels_per_m
        half = 0.5 / self.texels_per_m
        x_min, y_min = self.extent_board_m[:2]
        return np.array([[step, 0.0, x_min + half], [0.0, step, y_min + half], [0.0, 0.0, 1.0]])

    def outline_board_m(self) -> np.ndarray:
        """The board's corners (4, 2) in the board frame: top left, top right, bottom right, bottom left."""
        x0, y0, x1, y1 = self.extent_board_m
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])

    def corners_board_m(self) -> np.ndarray:
        """Each marker's corners (N, 4, 2) in the board frame, in OpenCV's order: top left, top right, bottom
        right, bottom left (as seen upright)."""
        h = 0.5 * self.marker_size_m
        square = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
        return self.centers_board_m[:, None, :] + square[None, :, :]

    def board_to_world(self, points_board_m: np.ndarray) -> np.ndarray:
        """World points (..., 3) of board-plane points (..., 2) (z_b = 0)."""
        P = np.asarray(points_board_m, dtype=float)
        R, p = self.T_world_board[:3, :3], self.T_world_board[:3, 3]
        return p + P[..., 0:1] * R[:, 0] + P[..., 1:2] * R[:, 1]

    def centers_world(self) -> np.ndarray:
        """The marker centres (N, 3) in the world frame: the station's ``markers_world()``."""
        return self.board_to_world(self.centers_board_m)

    def corners_world(self) -> np.ndarray:
        """The marker corners (N, 4, 3) in the world frame, in OpenCV's order."""
        return self.board_to_world(self.corners_board_m())


def _positive(field: str, value: float, unit: str) -> float:
    if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0.0):
        raise ConfigError(field, f"must be a positive length, got {value!r}", f"> 0 {unit}")
    return float(value)


def _check_spacing(centers: np.ndarray, size: float, cells: int) -> None:
    """Neighbouring markers keep at least one white cell between their black squares."""
    need = size * (1.0 + 1.0 / cells)
    for i in range(len(centers)):
        for j in range(i + 1, len(centers)):
            gap = np.max(np.abs(centers[i] - centers[j]))
            if gap < need - 1e-12:
                raise ConfigError(
                    "dock.marker_size_m",
                    f"markers {i + 1} and {j + 1} are {gap:.3f} m apart (centre to centre, along the face), "
                    f"too close for markers of {size:g} m: they would touch or overlap",
                    f"≤ {gap / (1.0 + 1.0 / cells):.3f} m for this station",
                )

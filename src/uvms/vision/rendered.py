"""The rendered camera: an image of the station's marker board through water at a camera pose, and the markers
detected in it. It has no state between frames and no dependence on the simulation engine: a loop calls
:meth:`RenderedCamera.frame` and :meth:`RenderedCamera.detect` once per camera frame.

One frame (docs/camera.md):
1. the board's view at the pose (``uvms.vision.render``): homography, outline, mip level;
2. the image model's terms on a coarse grid of pixels (``uvms.vision.optics``), bilinearly upsampled: ranges,
   lamp light and backscatter vary slowly over the image;
3. the board's supersampled raster (reflectance × coverage), composed with those terms over its window, with
   the forward-scatter blur; the rest of the image is open water;
4. the sensor (``uvms.vision.sensor``): exposure, noise, 8 bits.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uvms.vision._cv import require_cv2
from uvms.vision.board import DEFAULT_MARKER_DICTIONARY, DEFAULT_MARKER_SIZE_M, MarkerBoard
from uvms.vision.camera import PinholeCamera
from uvms.vision.detect import Detection, MarkerDetector
from uvms.vision.markers import DockingStation
from uvms.vision.optics import Daylight, ImageFormation, Lamp, Water, water_preset
from uvms.vision.render import (
    BoardView,
    check_supersample,
    pixel_grid,
    plane_hits,
    rasterize_board,
    ray_directions,
    view_board,
)
from uvms.vision.sensor import Sensor

GRID_STEP_PX = 16
"""Default spacing of the coarse grid on which the image model's smooth terms are evaluated (docs/camera.md
gives its error against finer grids)."""

_MIN_BLUR_PX = 0.25
"""A forward-scatter blur narrower than this (σ, px) is skipped: it would change no 8-bit value."""


class RenderedCamera:
    """A camera that renders the marker ``board`` through ``water`` and detects its markers.

    ``camera`` the intrinsics; ``lamps`` fixed to the camera; ``daylight`` the ambient light; ``sensor``
    colour, noise, exposure; ``supersample`` s (s × s samples per pixel); ``refinement`` the detector's corner
    refinement; ``detector_parameters`` overrides of ``cv2.aruco.DetectorParameters``; ``grid_step_px`` the
    spacing of the grid of the image model's smooth terms.
    """

    def __init__(
        self,
        camera: PinholeCamera,
        board: MarkerBoard,
        water: Water | None = None,
        lamps: Sequence[Lamp] = (),
        daylight: Daylight | None = None,
        sensor: Sensor | None = None,
        *,
        supersample: int = 2,
        refinement: str = "contour",
        detector_parameters: dict | None = None,
        grid_step_px: int = GRID_STEP_PX,
    ):
        require_cv2()
        self.camera = camera
        self.board = board
        self.water = water_preset("clear_ocean") if water is None else water
        self.lamps = tuple(lamps)
        self.daylight = Daylight() if daylight is None else daylight
        self.sensor = Sensor() if sensor is None else sensor
        self.supersample = check_supersample(supersample)
        self.detector = MarkerDetector(board, camera, refinement, detector_parameters)
        u, v = pixel_grid(camera, grid_step_px)
        self._grid_rays = ray_directions(camera, u, v)
        self.formation = ImageFormation(
            self._grid_rays,
            self.water,
            self.daylight,
            self.lamps,
            self.sensor.channel_weights,
            float(np.sqrt(camera.fx_px * camera.fy_px)),
        )
        self._background = self._upsample(self.formation.background())

    @classmethod
    def for_station(
        cls,
        station: DockingStation,
        camera: PinholeCamera | None = None,
        *,
        marker_dictionary: str = DEFAULT_MARKER_DICTIONARY,
        marker_size_m: float = DEFAULT_MARKER_SIZE_M,
        water: Water | str = "clear_ocean",
        **options,
    ) -> RenderedCamera:
        """The rendered camera of ``station``'s default board (``dock.marker_dictionary``,
        ``dock.marker_size_m``) in ``water`` (a :class:`Water` or a preset name); ``options`` as in the
        constructor."""
        board = MarkerBoard.for_station(station, dictionary=marker_dictionary, marker_size_m=marker_size_m)
        return cls(
            camera or PinholeCamera(),
            board,
            water_preset(water) if isinstance(water, str) else water,
            **options,
        )

    @property
    def n_channels(self) -> int:
        return 1 if self.sensor.color == "mono" else 3

    # -- per frame -------------------------------------------------------------------------------------------

    def frame(self, T_world_camera: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """The 8-bit image at the camera pose ``T_world_camera`` (4×4): H×W (mono) or H×W×3 (RGB) uint8.
        ``rng`` draws the sensor noise (None only for a noise-free sensor)."""
        return self.sensor.capture(self.radiance(T_world_camera), rng)

    def detect(self, image: np.ndarray) -> Detection:
        """The markers detected in ``image`` (:class:`~uvms.vision.detect.Detection`: ``features`` (2N,) NaN
        for a missed marker, ``found`` (N,), corners and centres in pixels)."""
        return self.detector.detect(image)

    def observe(self, T_world_camera: np.ndarray, rng: np.random.Generator | None) -> Detection:
        """``detect(frame(T_world_camera, rng))``."""
        return self.detect(self.frame(T_world_camera, rng))

    def ideal_features(self, T_world_camera: np.ndarray) -> np.ndarray:
        """The exact pinhole projection (2N,) of the marker centres, what the ideal camera measures (NaN for a
        centre that is not in front of the camera)."""
        T = np.asarray(T_world_camera, float)
        P = (self.board.centers_world() - T[:3, 3]) @ T[:3, :3]
        xy = self.camera.project(P)
        xy[P[:, 2] <= 0.0] = np.nan
        return xy.reshape(-1)

    def radiance(self, T_world_camera: np.ndarray) -> np.ndarray:
        """The linear radiance image (float32, H×W or H×W×3) at the camera pose, before the sensor."""
        cv2 = require_cv2()
        view = view_board(self.board, self.camera, T_world_camera, supersample=self.supersample)
        image = self._background.copy()  # planar: (C, H, W)
        if view.in_front:
            self._draw_board(image, view)
        return image[0] if len(image) == 1 else cv2.merge(list(image))

    # -- internals -------------------------------------------------------------------------------------------

    def _draw_board(self, image: np.ndarray, view: BoardView) -> None:
        """Adds the board's terms to the open-water ``image`` (C, H, W) over the board's window, in place:
        ρα·direct + α·board + (ρα ⊛ g)·forward (``uvms.vision.optics.FormationMaps``)."""
        cv2 = require_cv2()
        ranges, points = plane_hits(view, self._grid_rays)
        maps = self.formation.maps(ranges, points, view.normal_camera, view.center_camera_m())
        blur = [float(s) if s >= _MIN_BLUR_PX else 0.0 for s in maps.blur_px]
        raster = rasterize_board(self.board, self.camera, view, pad_px=int(np.ceil(3.0 * max(blur))))
        if raster is None:
            return
        rows, cols = raster.rows, raster.cols
        C = len(image)
        window = self._upsample(np.concatenate([maps.direct, maps.forward, maps.board], axis=-1), rows, cols)
        rho, alpha = raster.reflectance, raster.coverage
        for k in range(C):
            plane = image[k, rows, cols]  # a view: the products accumulate into the image
            cv2.accumulateProduct(rho, window[k], plane)
            cv2.accumulateProduct(alpha, window[2 * C + k], plane)
            scattered = cv2.GaussianBlur(rho, (0, 0), blur[k]) if blur[k] > 0.0 else rho
            cv2.accumulateProduct(scattered, window[C + k], plane)

    def _upsample(
        self, coarse: np.ndarray, rows: slice | None = None, cols: slice | None = None
    ) -> np.ndarray:
        """The coarse grid's maps (rows, cols, M) bilinearly upsampled to the image, or to its window: (M, h,
        w) float32, one plane per map."""
        cv2 = require_cv2()
        W, H = self.camera.width_px, self.camera.height_px
        if rows is None:
            rows, cols = slice(0, H), slice(0, W)
        gh, gw, m = coarse.shape
        # the affine map of cv2.resize (dst → src: x_s = (x_d + ½)·gw/W − ½), restricted to the window
        sx, sy = gw / W, gh / H
        M = np.array([[sx, 0.0, (cols.start + 0.5) * sx - 0.5], [0.0, sy, (rows.start + 0.5) * sy - 0.5]])
        out = np.empty((m, rows.stop - rows.start, cols.stop - cols.start), np.float32)
        for k in range(m):
            cv2.warpAffine(
                np.ascontiguousarray(coarse[..., k]),
                M,
                (out.shape[2], out.shape[1]),
                dst=out[k],
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_REPLICATE,
            )
        return out

    def __repr__(self) -> str:
        return (
            f"RenderedCamera({self.camera.width_px}×{self.camera.height_px} px, {self.board.n_markers} × "
            f"{self.board.dictionary} {self.board.marker_size_m:g} m, {self.sensor.color}, "
            f"ss {self.supersample}, {len(self.lamps)} lamps)"
        )

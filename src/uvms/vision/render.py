"""Drawing the marker board at a camera pose: its view (homography, clipped outline, mip level), its
supersampled raster (reflectance × coverage), and the range to its plane along pixel rays.

Pixel convention: that of :class:`~uvms.vision.camera.PinholeCamera`, continuous coordinates in which the
image spans [0, W] × [0, H] and pixel (column c, row r) is the unit square centred at (c + ½, r + ½). OpenCV
addresses that pixel by its integer index, so u_opencv = u − ½; at supersampling s, continuous u is s·u − ½ on
the s-times finer OpenCV grid, whose s × s block means (``cv2.INTER_AREA``) are exactly the camera's pixels.

The board is a plane, so one homography maps it into the image (Hartley & Zisserman 2004, §8.1): (u, v, 1)ᵀ ∝
K [r₁ r₂ t] (x_b, y_b, 1)ᵀ, with K the intrinsics, r₁, r₂ the board's x and y axes and t its origin in the
camera frame. ``cv2.warpPerspective`` samples the texture bilinearly, which aliases when a screen pixel spans
many texels. So, when the board is minified (a pixel spans more than one texel of the full-resolution
texture), it is drawn supersampled, from the mip level (Williams 1983) at which a supersampled pixel spans 1
to 2 texels along its most compressed direction, measured at the middle of the visible board; when it is
magnified, bilinear interpolation alone is the right filter, and it is drawn once per pixel from the full
texture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError
from uvms.vision._cv import require_cv2
from uvms.vision.board import MAX_MIP_LEVEL, MarkerBoard
from uvms.vision.camera import PinholeCamera

_UNIT_LUT = np.linspace(0.0, 1.0, 256, dtype=np.float32)
"""8-bit value → fraction (i/255), as a cv2.LUT table."""

NEAR_M = 0.01
"""The board is clipped to depths Z ≥ NEAR_M in the camera frame (a board that reaches behind the camera)."""


@dataclass(frozen=True, eq=False)
class BoardView:
    """The board seen from one camera pose.

    ``R_camera_board``, ``p_camera_board``: the board's pose in the camera frame. ``board_to_pixels`` (3×3)
    maps (x_b, y_b, 1) to continuous pixels (u, v, 1) up to scale. ``outline_px`` (M, 2): the board's outline
    clipped to Z ≥ NEAR_M, in continuous pixels (M = 0: the board is behind the camera or seen from its back).
    ``mip_level``: the texture level to draw with, ``supersample`` the samples per pixel and direction (1 when
    the board is magnified). The board's plane is n·X = ``plane_offset_m`` in the camera frame, with n =
    ``normal_camera`` the board's z axis (into the face); ``plane_offset_m`` > 0 when the camera faces the
    printed side.
    """

    R_camera_board: np.ndarray
    p_camera_board: np.ndarray
    board_to_pixels: np.ndarray
    outline_px: np.ndarray
    mip_level: int
    supersample: int
    center_board_m: np.ndarray

    @property
    def normal_camera(self) -> np.ndarray:
        return self.R_camera_board[:, 2]

    @property
    def plane_offset_m(self) -> float:
        return float(self.R_camera_board[:, 2] @ self.p_camera_board)

    @property
    def in_front(self) -> bool:
        """Whether some of the printed side of the board is in front of the camera."""
        return self.outline_px.shape[0] >= 3

    def center_camera_m(self) -> np.ndarray:
        """The middle of the visible part of the board (the point the mip level is chosen at), camera
        frame."""
        return self.R_camera_board[:, :2] @ self.center_board_m + self.p_camera_board


def view_board(
    board: MarkerBoard, camera: PinholeCamera, T_world_camera: np.ndarray, *, supersample: int = 2
) -> BoardView:
    """The :class:`BoardView` of ``board`` from the camera pose ``T_world_camera`` (4×4)."""
    T = np.asarray(T_world_camera, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"T_world_camera must be a finite 4×4 pose, got shape {T.shape}")
    R_world_camera, o_world_camera = T[:3, :3], T[:3, 3]
    R = R_world_camera.T @ board.T_world_board[:3, :3]
    p = R_world_camera.T @ (board.T_world_board[:3, 3] - o_world_camera)
    K = intrinsic_matrix(camera)
    board_to_pixels = K @ np.column_stack([R[:, 0], R[:, 1], p])
    outline_board = board.outline_board_m()
    if R[:, 2] @ p <= 0.0:  # the camera is behind the board's plane: it sees the back of the board
        clipped = np.empty((0, 2))
    else:
        depths = outline_board @ R[2, :2] + p[2]
        clipped = _clip_polygon(outline_board, depths, NEAR_M)
    if clipped.shape[0] < 3:
        return BoardView(R, p, board_to_pixels, np.empty((0, 2)), 0, 1, np.zeros(2))
    projected = np.column_stack([clipped, np.ones(len(clipped))]) @ board_to_pixels.T
    outline_px = projected[:, :2] / projected[:, 2:3]
    center = clipped.mean(axis=0)
    rho = texels_per_pixel(board, board_to_pixels, center)
    s = check_supersample(supersample) if rho > 1.0 else 1
    return BoardView(R, p, board_to_pixels, outline_px, mip_level(rho / s), s, center)


def intrinsic_matrix(camera: PinholeCamera) -> np.ndarray:
    """K (3×3): normalized coordinates (x, y, 1) to continuous pixels (u, v, 1)."""
    return np.array([[camera.fx_px, 0.0, camera.cx_px], [0.0, camera.fy_px, camera.cy_px], [0.0, 0.0, 1.0]])


def _clip_polygon(polygon: np.ndarray, depths: np.ndarray, near: float) -> np.ndarray:
    """The part of a convex polygon (M, 2) (board coordinates) where the affine depth is ≥ ``near``
    (Sutherland–Hodgman against one plane)."""
    if np.all(depths >= near):
        return polygon
    out = []
    m = len(polygon)
    for k in range(m):
        a, b = polygon[k], polygon[(k + 1) % m]
        za, zb = depths[k], depths[(k + 1) % m]
        if za >= near:
            out.append(a)
        if (za >= near) != (zb >= near):
            out.append(a + (near - za) / (zb - za) * (b - a))
    return np.array(out).reshape(-1, 2)


def mip_level(texels_per_sample: float) -> int:
    """floor(log₂ ρ) clamped to the levels there are: the level at which a sample spans 1 to 2 texels."""
    if not np.isfinite(texels_per_sample):
        return MAX_MIP_LEVEL
    if texels_per_sample <= 1.0:
        return 0
    return min(math.floor(math.log2(texels_per_sample)), MAX_MIP_LEVEL)


def texels_per_pixel(board: MarkerBoard, board_to_pixels: np.ndarray, center_board: np.ndarray) -> float:
    """ρ: the full-resolution texels that one pixel spans along the most compressed screen direction at the
    board point ``center_board``: the larger column norm of the inverse Jacobian of texels → pixels (∞ when
    singular). With J = ∂(u, v)/∂(x_b, y_b) = (B₂ₓ₂ − (u, v) ⊗ b₃)/w for the homography B, it is
    texels_per_m · max(‖(J₂₂, −J₁₀)‖, ‖(−J₀₁, J₀₀)‖)/|det J|."""
    B = board_to_pixels
    x, y = float(center_board[0]), float(center_board[1])
    w = B[2, 0] * x + B[2, 1] * y + B[2, 2]
    u = (B[0, 0] * x + B[0, 1] * y + B[0, 2]) / w
    v = (B[1, 0] * x + B[1, 1] * y + B[1, 2]) / w
    a, b = (B[0, 0] - u * B[2, 0]) / w, (B[0, 1] - u * B[2, 1]) / w
    c, d = (B[1, 0] - v * B[2, 0]) / w, (B[1, 1] - v * B[2, 1]) / w
    det = abs(a * d - b * c)
    if not det > 1e-300:
        return math.inf
    return board.texels_per_m * max(math.hypot(d, c), math.hypot(b, a)) / det


@dataclass(frozen=True, eq=False)
class BoardRaster:
    """The board drawn into a window of the image: ``rows``, ``cols`` (slices of the camera's pixels);
    ``coverage`` (h, w) α, the fraction of each pixel the board covers; ``reflectance`` (h, w) ρ·α, the
    board's reflectance premultiplied by its coverage (float32)."""

    rows: slice
    cols: slice
    coverage: np.ndarray
    reflectance: np.ndarray


def rasterize_board(
    board: MarkerBoard, camera: PinholeCamera, view: BoardView, *, pad_px: int = 0
) -> BoardRaster | None:
    """The board's raster over its bounding box in the image, widened by ``pad_px`` (room for a blur), or None
    when no part of it is in the image.

    Drawn at the view's supersampling and block-averaged (``cv2.INTER_AREA``): the texture by
    ``cv2.warpPerspective`` at the view's mip level (bilinear; the texture's edge replicated), the coverage by
    filling the clipped outline (``cv2.fillConvexPoly``, 8 bits of sub-pixel precision; with anti-aliased
    edges when not supersampled).
    """
    cv2 = require_cv2()
    s = view.supersample
    if not view.in_front:
        return None
    lo = np.floor(view.outline_px.min(axis=0)).astype(int) - pad_px - 1
    hi = np.ceil(view.outline_px.max(axis=0)).astype(int) + pad_px + 1
    x0, y0 = max(lo[0], 0), max(lo[1], 0)
    x1, y1 = min(hi[0], camera.width_px), min(hi[1], camera.height_px)
    if x1 <= x0 or y1 <= y0:
        return None
    w, h = x1 - x0, y1 - y0
    to_window = np.array([[s, 0.0, -0.5 - s * x0], [0.0, s, -0.5 - s * y0], [0.0, 0.0, 1.0]])
    level = view.mip_level
    M = to_window @ view.board_to_pixels @ board.texel_to_board(level)
    ink = cv2.warpPerspective(
        board.mip_levels[level], M, (w * s, h * s), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    mask = np.zeros((h * s, w * s), np.uint8)
    vertices = np.column_stack([view.outline_px, np.ones(len(view.outline_px))]) @ to_window[:2].T
    cv2.fillConvexPoly(
        mask,
        np.round(vertices * 256.0).astype(np.int32),
        255,
        lineType=cv2.LINE_8 if s > 1 else cv2.LINE_AA,
        shift=8,
    )
    if s > 1:
        ink = cv2.resize(ink, (w, h), interpolation=cv2.INTER_AREA)
        mask = cv2.resize(mask, (w, h), interpolation=cv2.INTER_AREA)
    coverage = cv2.LUT(mask, _UNIT_LUT)
    ink_to_reflectance = np.linspace(board.reflectance_black, board.reflectance_white, 256, dtype=np.float32)
    reflectance = cv2.multiply(cv2.LUT(ink, ink_to_reflectance), coverage)
    return BoardRaster(slice(y0, y1), slice(x0, x1), coverage, reflectance)


def check_supersample(supersample: int) -> int:
    if not (isinstance(supersample, (int, np.integer)) and 1 <= supersample <= 8):
        raise ConfigError(
            "camera.supersample", f"must be an integer from 1 to 8, got {supersample!r}", "1 … 8"
        )
    return int(supersample)


def pixel_grid(camera: PinholeCamera, step_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Continuous pixel coordinates (u, v), each (rows, cols), of a grid about ``step_px`` apart whose points
    are where ``cv2.resize(…, (W, H), cv2.INTER_LINEAR)`` puts the samples of a (rows, cols) array: u_j = (j +
    ½)·W/cols.
    """
    cols = max(2, math.ceil(camera.width_px / step_px))
    rows = max(2, math.ceil(camera.height_px / step_px))
    u = (np.arange(cols) + 0.5) * (camera.width_px / cols)
    v = (np.arange(rows) + 0.5) * (camera.height_px / rows)
    return np.meshgrid(u, v)


def ray_directions(camera: PinholeCamera, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rays d = ((u − c_x)/f_x, (v − c_y)/f_y, 1) (..., 3) through continuous pixels (u, v), camera frame."""
    return np.stack(
        [(u - camera.cx_px) / camera.fx_px, (v - camera.cy_px) / camera.fy_px, np.ones_like(u)], axis=-1
    )


def plane_hits(view: BoardView, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where rays (..., 3) from the camera centre meet the board's plane: (range_m (...), points_camera (...,
    3)).

    X = λ d with λ = h / (n·d) (plane n·X = h); the range is ‖X‖. A ray that misses the plane (λ ≤ 0, or a
    camera behind it) has range ∞ and point 0.
    """
    n, h = view.normal_camera, view.plane_offset_m
    along = rays @ n
    hit = along > 1e-12 if h > 0.0 else np.zeros(along.shape, bool)
    scale = np.where(hit, h / np.where(hit, along, 1.0), 0.0)
    points = rays * scale[..., None]
    ranges = np.where(hit, np.linalg.norm(points, axis=-1), np.inf)
    return ranges, points

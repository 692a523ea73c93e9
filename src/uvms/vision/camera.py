"""Pinhole camera: projection of world points, pixel conversion, visibility, pixel noise.

Camera frame (``uvms.conventions``): z along the optical axis, x to the right of the image, y down the image.
Normalized image coordinates are ``(x, y) = (X/Z, Y/Z)`` of a point ``(X, Y, Z)`` in the camera frame;
pixels are ``u = f_x x + c_x``, ``v = f_y y + c_y`` (no distortion). Defaults are the camera of docs/vehicle-model.md §4:
640×480 px, f_x = f_y = 500 px, principal point (320, 240) px.

Marker numbers in errors are 1-based (``marker 1`` is row 0 of the points), both in the message and in
``VisibilityError.marker``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError, VisibilityError
from uvms.spatial import jit

_VISIBLE = 0
_BEHIND = 1
_OUTSIDE = 2

MIN_DEPTH_M = 0.05  # default nearest visible depth [m]


@jit
def _project_and_check(T, P_world, fx, fy, cx, cy, width, height, margin, min_depth):
    """Camera-frame points, normalized and pixel coordinates, depths, and (kind, row) of the first point that
    is not visible (kind 0: all visible; the depth test comes first). NaN counts as not visible."""
    n = P_world.shape[0]
    P_camera = np.empty((n, 3))
    xy = np.empty((n, 2))
    uv = np.empty((n, 2))
    depth = np.empty(n)
    kind = _VISIBLE
    row = -1
    for i in range(n):
        d0 = P_world[i, 0] - T[0, 3]
        d1 = P_world[i, 1] - T[1, 3]
        d2 = P_world[i, 2] - T[2, 3]
        # p_camera = R_world_cameraᵀ (p_world − o_camera)
        for k in range(3):
            P_camera[i, k] = T[0, k] * d0 + T[1, k] * d1 + T[2, k] * d2
        Z = P_camera[i, 2]
        depth[i] = Z
        xy[i, 0] = P_camera[i, 0] / Z
        xy[i, 1] = P_camera[i, 1] / Z
        u = fx * xy[i, 0] + cx
        v = fy * xy[i, 1] + cy
        uv[i, 0] = u
        uv[i, 1] = v
        if kind == _VISIBLE:
            if not Z >= min_depth:
                kind = _BEHIND
                row = i
            elif not (margin <= u <= width - margin and margin <= v <= height - margin):
                kind = _OUTSIDE
                row = i
    return P_camera, xy, uv, depth, kind, row


@dataclass(frozen=True, eq=False)
class Observation:
    """What the camera sees of N points at one instant.

    ``normalized`` (N, 2) normalized image coordinates (x, y); ``pixels`` (N, 2) pixel coordinates (u, v);
    ``depth_m`` (N,) depth Z of each point in the camera frame; ``points_camera`` (N, 3) the points in the
    camera frame. The arrays are read-only.
    """

    normalized: np.ndarray
    pixels: np.ndarray
    depth_m: np.ndarray
    points_camera: np.ndarray

    @property
    def features(self) -> np.ndarray:
        """Stacked features p = [x1, y1, x2, y2, ...] (2N,) of Eq. (20) of the paper (a read-only view)."""
        return self.normalized.reshape(-1)


@dataclass(frozen=True)
class PinholeCamera:
    """Ideal pinhole camera without distortion (docs/vehicle-model.md §4).

    All parameters are in pixels; the image spans [0, width_px] × [0, height_px].
    """

    width_px: int = 640
    height_px: int = 480
    fx_px: float = 500.0
    fy_px: float = 500.0
    cx_px: float = 320.0
    cy_px: float = 240.0

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px", "fx_px", "fy_px"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"camera.{name}", f"must be a positive number, got {value!r}", "> 0")
        for name, limit in (("cx_px", self.width_px), ("cy_px", self.height_px)):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.0 <= value <= limit):
                raise ConfigError(
                    f"camera.{name}",
                    f"principal point {value!r} px lies outside the image",
                    f"0 to {limit} px",
                )

    # -- projection and pixel conversion -------------------------------------------------------------------

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """Normalized image coordinates (N, 2) ``(X/Z, Y/Z)`` of points (N, 3) given in the camera frame.

        No visibility check: a point behind the camera projects as well (with a flipped sign); use
        :meth:`observe` for checked measurements.
        """
        P = np.asarray(points_camera, dtype=float)
        return P[..., 0:2] / P[..., 2:3]

    def to_pixels(self, normalized: np.ndarray) -> np.ndarray:
        """Pixel coordinates ``(u, v) = (f_x x + c_x, f_y y + c_y)`` of normalized coordinates (..., 2)."""
        xy = np.asarray(normalized, dtype=float)
        uv = np.empty_like(xy)
        uv[..., 0] = self.fx_px * xy[..., 0] + self.cx_px
        uv[..., 1] = self.fy_px * xy[..., 1] + self.cy_px
        return uv

    def to_normalized(self, pixels: np.ndarray) -> np.ndarray:
        """Normalized coordinates ``((u − c_x)/f_x, (v − c_y)/f_y)`` of pixel coordinates (..., 2)."""
        uv = np.asarray(pixels, dtype=float)
        xy = np.empty_like(uv)
        xy[..., 0] = (uv[..., 0] - self.cx_px) / self.fx_px
        xy[..., 1] = (uv[..., 1] - self.cy_px) / self.fy_px
        return xy

    # -- measurement ---------------------------------------------------------------------------------------

    def observe(
        self,
        T_world_camera: np.ndarray,
        points_world: np.ndarray,
        *,
        t: float | None = None,
        margin_px: float = 0.0,
        min_depth_m: float = MIN_DEPTH_M,
    ) -> Observation:
        """Project world points (N, 3, inertial NED frame) seen from the camera pose ``T_world_camera`` (4×4).

        A point is visible when its depth is at least ``min_depth_m`` and its pixel lies in
        [margin, width − margin] × [margin, height − margin]. The first point (in row order) that is not
        raises :class:`~uvms.errors.VisibilityError`, naming the marker (1-based) and, when given, the time
        ``t`` (s).
        """
        measured = self._measure(T_world_camera, points_world, margin_px, min_depth_m)
        P_camera, xy, uv, depth_m, kind, row = measured
        if kind != _VISIBLE:
            raise self._visibility_error(kind, row, depth_m, uv, t, margin_px, min_depth_m)
        for a in (xy, uv, depth_m, P_camera):
            a.setflags(write=False)
        return Observation(normalized=xy, pixels=uv, depth_m=depth_m, points_camera=P_camera)

    def visible(
        self,
        T_world_camera: np.ndarray,
        points_world: np.ndarray,
        *,
        margin_px: float = 0.0,
        min_depth_m: float = MIN_DEPTH_M,
    ) -> bool:
        """Whether :meth:`observe` would succeed with the same arguments (never raises VisibilityError)."""
        return self._measure(T_world_camera, points_world, margin_px, min_depth_m)[4] == _VISIBLE

    def add_pixel_noise(
        self, normalized: np.ndarray, sigma_px: float, rng: np.random.Generator
    ) -> np.ndarray:
        """Normalized coordinates (..., 2) plus white Gaussian pixel noise of standard deviation ``sigma_px``.

        The noise is drawn in pixels and converted with f_x, f_y (σ_x = σ/f_x, σ_y = σ/f_y); the input is not
        modified.
        """
        scale = self.noise_scale(sigma_px)
        xy = np.array(normalized, dtype=float)
        if sigma_px == 0.0:
            return xy
        return self.apply_pixel_noise(xy, scale, rng.standard_normal(xy.shape))

    def noise_scale(self, sigma_px: float) -> np.ndarray:
        """(σ/f_x, σ/f_y): pixel noise of standard deviation ``sigma_px`` in normalized coordinates."""
        if not (np.isfinite(sigma_px) and sigma_px >= 0.0):
            raise ConfigError(
                "camera.noise_sigma_px", f"must be a non-negative number, got {sigma_px!r}", ">= 0"
            )
        return np.array([sigma_px / self.fx_px, sigma_px / self.fy_px])

    @staticmethod
    def apply_pixel_noise(xy: np.ndarray, scale: np.ndarray, standard_normal: np.ndarray) -> np.ndarray:
        """``xy`` (..., 2, modified) plus ``scale`` (from :meth:`noise_scale`) times given standard normals."""
        xy[..., 0] += scale[0] * standard_normal[..., 0]
        xy[..., 1] += scale[1] * standard_normal[..., 1]
        return xy

    def projection_parameters(self, margin_px: float, min_depth_m: float) -> tuple:
        """(f_x, f_y, c_x, c_y, width, height, margin, min depth) as the projection kernel takes them."""
        return (self.fx_px, self.fy_px, self.cx_px, self.cy_px, float(self.width_px), float(self.height_px),
                float(margin_px), float(min_depth_m))

    # -- internals -----------------------------------------------------------------------------------------

    def _measure(
        self, T_world_camera: np.ndarray, points_world: np.ndarray, margin_px: float, min_depth_m: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, int]:
        """(P_camera, normalized, pixels, depth_m, kind, row): see ``_project_and_check``."""
        T = np.ascontiguousarray(T_world_camera, dtype=float)
        P_world = np.ascontiguousarray(points_world, dtype=float)
        if T.shape != (4, 4):
            raise ValueError(f"T_world_camera must be 4×4, got shape {T.shape}")
        if P_world.ndim != 2 or P_world.shape[1] != 3:
            raise ValueError(f"points_world must have shape (N, 3), got {P_world.shape}")
        return _project_and_check(T, P_world, *self.projection_parameters(margin_px, min_depth_m))

    def _visibility_error(
        self,
        kind: int,
        i: int,
        depth_m: np.ndarray,
        uv: np.ndarray,
        t: float | None,
        margin_px: float,
        min_depth_m: float,
    ) -> VisibilityError:
        marker = i + 1
        when = f" at t = {t:.3f} s" if t is not None else ""
        if kind == _BEHIND:
            Z = depth_m[i]
            if Z <= 0.0 or not np.isfinite(Z):
                what = f"marker {marker} is behind the camera (Z = {Z:.3f} m){when}"
            else:
                what = (
                    f"marker {marker} is too close to the camera (Z = {Z:.3f} m < min_depth_m = "
                    f"{min_depth_m:.3f} m){when}"
                )
            hint = "the docking station must stay in front of the camera: start the approach facing it"
        else:
            what = (
                f"marker {marker} left the image at ({uv[i, 0]:.1f}, {uv[i, 1]:.1f}) px{when} (image "
                f"{self.width_px}×{self.height_px} px, margin {margin_px:g} px)"
            )
            hint = "start with the markers nearer the image centre, lower the IBVS gain or cap the velocity"
        return VisibilityError(f"{what}; {hint}", t=t, marker=marker)

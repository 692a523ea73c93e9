"""The docking camera of a scenario: ``[camera]``, ``[water]`` and the marker board of ``[dock]``, and the camera
part they build (docs/camera.md).

``camera.model = "ideal"`` (the default, the paper's) measures the exact pinhole projection of the four marker
centres every control period, with optional Gaussian pixel noise. ``"rendered"`` renders the station's marker
board through water at ``camera.rate_hz``, detects the markers with OpenCV and hands their centres to IBVS
(:mod:`uvms.sim.frames`): the water (``[water]``: a preset and overrides of its coefficients, the daylight's
depth), the lamps (``[[camera.lamps]]``, in the camera frame), the board (``dock.marker_dictionary``,
``dock.marker_size_m``) and the sensor (``camera.color``, ``camera.sensor_noise``) are those of
:class:`~uvms.vision.RenderedCamera`.
"""

from __future__ import annotations

import functools
import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from uvms.configfile import Finite, InvalidValue, NonNegative, Positive, Section, Vec3
from uvms.errors import ConfigError

RGB = Vec3  # per colour channel (R, G, B)
Fraction = Annotated[Finite, Field(ge=0.0, le=1.0)]


class LampSection(Section):
    """A lamp fixed to the camera (``[[camera.lamps]]``): position and direction in the camera frame (x right, y
    down, z along the optical axis), beam pattern cos^m θ, intensity relative to the surface daylight at 1 m."""

    position_m: Vec3 = (0.25, 0.0, 0.0)
    direction: Vec3 = (0.0, 0.0, 1.0)
    beam_exponent: Annotated[Finite, Field(ge=0.0, le=1e4)] = 4.0
    intensity: RGB = (0.03, 0.03, 0.03)  # 0.03: a lamp of about 3000 cd


DEFAULT_LAMPS = (LampSection(position_m=(0.25, 0.0, 0.0)), LampSection(position_m=(-0.25, 0.0, 0.0)))


class WaterSection(Section):
    """The water the rendered camera looks through: a preset (docs/camera.md gives each one's coefficients and
    sources) with any coefficient overridden, and the daylight (its irradiance below the surface, relative, and
    the scene's depth)."""

    preset: Literal["clear_ocean", "coastal", "turbid_harbor", "none"] = "clear_ocean"
    absorption_per_m: RGB | None = None  # a
    scattering_per_m: RGB | None = None  # b
    diffuse_attenuation_per_m: RGB | None = None  # K_d of the daylight
    direct_attenuation_per_m: RGB | None = None  # β_D (omitted: c = a + b)
    backscatter_attenuation_per_m: RGB | None = None  # β_B (omitted: c)
    veil_fraction: Fraction | None = None
    forward_scatter_loss: Fraction | None = None
    forward_blur_rad: Fraction | None = None
    phase_asymmetry: Annotated[Finite, Field(ge=-0.999, le=0.999)] | None = None
    depth_m: NonNegative = 10.0  # the scene's depth below the surface (the daylight's path)
    surface_irradiance: RGB = (1.0, 1.0, 1.0)  # daylight just below the surface (0: night, only the lamps)

    def water(self):
        """The :class:`~uvms.vision.optics.Water` of the section."""
        from uvms.vision.optics import water_preset

        overrides = {name: value for name, value in self.model_dump().items()
                     if value is not None and name not in ("preset", "depth_m", "surface_irradiance")}
        return water_preset(self.preset, **overrides)

    def daylight(self):
        from uvms.vision.optics import Daylight

        return Daylight(tuple(self.surface_irradiance), self.depth_m)


class CameraSection(Section):
    """The docking camera (module docstring)."""

    model: Literal["ideal", "rendered"] = "ideal"
    pixel_noise_px: NonNegative = 0.0  # ideal: σ of Gaussian pixel noise on every marker
    margin_px: NonNegative = 0.0  # ideal: a marker closer than this to the image border counts as lost
    rate_hz: Positive = 10.0  # rendered: frames per second (at most the control rate)
    latency_s: NonNegative = 0.0  # rendered: from a frame's capture to its features reaching IBVS
    dropout_hold_s: NonNegative = 0.5  # rendered: a missed marker is bridged this long, then the run fails
    dropout: Literal["predict", "hold"] = "predict"  # rendered: a missed marker moved with the camera, or held
    frames_every_s: NonNegative = 0.0  # rendered: a PNG under camera/ in the run folder this often (0: none)
    supersample: Annotated[int, Field(strict=True, ge=1, le=4)] = 2  # rendered: s × s samples per pixel
    corner_refinement: Literal["contour", "subpix", "apriltag", "none"] = "contour"
    color: Literal["mono", "rgb"] = "mono"
    sensor_noise: bool = True  # rendered: the sensor's shot and read noise (false: a noise-free sensor)
    lamps: tuple[LampSection, ...] = DEFAULT_LAMPS


def check_camera(config, control_rate_hz: float) -> None:
    """The rules between the camera's fields (InvalidValue naming them): a rendered camera takes frames at most
    at the control rate and has its sensor's noise, not the ideal camera's pixel noise."""
    cam = config.camera
    if cam.model != "rendered":
        return
    if cam.rate_hz > control_rate_hz + 1e-9:
        raise InvalidValue(f"camera.rate_hz = {cam.rate_hz:g} Hz is above simulation.control_rate_hz = "
                           f"{control_rate_hz:g} Hz", "a frame rate at most the control rate", field="camera.rate_hz")
    if cam.pixel_noise_px > 0.0:
        raise InvalidValue("camera.pixel_noise_px is the ideal camera's noise; the rendered camera's noise is its "
                           "sensor's", "camera.pixel_noise_px = 0 with camera.model = \"rendered\" "
                           "(camera.sensor_noise turns the sensor's noise off)", field="camera.pixel_noise_px")


def marker_board(config, station):
    """The station's marker board of ``[dock]`` (a ConfigError naming ``dock.marker_size_m`` or
    ``dock.marker_dictionary`` when the markers cannot be printed so). The board is read-only and built once for
    the config's check and the scenario's camera (:func:`_board`)."""
    from uvms.vision._cv import require_cv2

    try:
        require_cv2()
    except ImportError as exc:  # an input error of the run (one line from the command), not a traceback
        raise ConfigError("camera.model", f'"rendered": {exc}', '"ideal", or "rendered" with the extra') from None
    dock = config.dock
    return _board(dock.marker_dictionary, float(dock.marker_size_m), tuple(station.position_m.tolist()),
                  tuple(map(tuple, station.rotation.tolist())), tuple(map(tuple, station.marker_offsets_m.tolist())))


@functools.lru_cache(maxsize=4)
def _board(dictionary: str, marker_size_m: float, position_m, rotation, marker_offsets_m):
    """The :class:`~uvms.vision.board.MarkerBoard` of a station given by its position, rotation and marker
    offsets (tuples: the cache's key), printing its markers once."""
    from uvms.vision.board import MarkerBoard
    from uvms.vision.markers import DockingStation

    station = DockingStation(np.array(position_m), np.array(rotation), np.array(marker_offsets_m))
    return MarkerBoard.for_station(station, dictionary=dictionary, marker_size_m=marker_size_m)


def check_docked_corners(board, camera, station, standoff_m: float, side_m: float, image: str) -> None:
    """At the docked pose every corner of every marker lies in the image: the detector needs whole markers."""
    T = station.docked_camera_pose(standoff_m)
    corners = board.corners_world().reshape(-1, 3)
    P = (corners - T[:3, 3]) @ T[:3, :3]
    uv = camera.to_pixels(P[:, :2] / P[:, 2:3])
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= camera.width_px) & (uv[:, 1] >= 0) & (uv[:, 1] <= camera.height_px)
    if not np.all(inside):
        raise ConfigError("dock.marker_size_m", f"seen from dock.standoff_m = {standoff_m:g} m, markers of "
                          f"{board.marker_size_m:g} m on the {side_m:g} m square reach outside the "
                          f"{image}", "smaller markers, a smaller dock.marker_side_m or a larger dock.standoff_m")


def rendered_camera(config, camera, station):
    """The :class:`~uvms.vision.RenderedCamera` of a scenario's ``[camera]``, ``[water]`` and ``[dock]``."""
    from uvms.vision import RenderedCamera
    from uvms.vision.optics import Lamp
    from uvms.vision.sensor import Sensor

    cam = config.camera
    board = marker_board(config, station)
    lamps = []
    for i, lamp in enumerate(cam.lamps):
        try:
            lamps.append(Lamp(tuple(lamp.position_m), tuple(lamp.direction), lamp.beam_exponent,
                              tuple(lamp.intensity)))
        except ConfigError as exc:  # (named as the model names it: the config's name instead)
            key = {"position_camera_m": "position_m", "direction_camera": "direction"}.get(
                exc.field.rsplit(".", 1)[-1], exc.field.rsplit(".", 1)[-1])
            raise ConfigError(f"camera.lamps[{i}].{key}", exc.problem, exc.allowed) from None
    return RenderedCamera(camera, board, config.water.water(), lamps, config.water.daylight(),
                          Sensor(color=cam.color, noise=cam.sensor_noise), supersample=cam.supersample,
                          refinement=cam.corner_refinement)


def frame_sampler(config, plant, rendered):
    """The rendered camera's part in the loop (:class:`~uvms.sim.frames.FrameSampler`) around ``rendered`` (a
    :func:`rendered_camera`; None: the ideal camera, no part)."""
    cam = config.camera
    if rendered is None:
        return None
    from uvms.sim.frames import FrameSampler

    return FrameSampler(rendered, plant, "camera", config.control_period_s,
                        rate_hz=cam.rate_hz, latency_s=cam.latency_s, dropout_hold_s=cam.dropout_hold_s,
                        dropout=cam.dropout, frames_every_s=cam.frames_every_s, seed=config.simulation.seed)


def visibility_anchor_m(water) -> float:
    """4.6/c in the green band: the range at which a black target's contrast falls to 1 % (docs/camera.md)."""
    c = float(np.asarray(water.beam_attenuation_per_m)[1])
    return 4.6 / c if c > 0.0 else math.inf

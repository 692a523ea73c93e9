"""The camera sensor part: the end-effector camera seeing the station's markers, and IBVS of eq. 22 on them.

Each period (:func:`camera_stage`): the camera pose of the plant, the markers projected (ideal pinhole), white
pixel noise from the run's seeded stream, the twist ν_c = λE⁺(p* − p) (with integral action when k_I > 0) and
its filtered derivative (docs/controller.md §8). The mission routes ν_c and ν̇_c into the velocity and
acceleration references of a task. The features are also low-passed (time constant T_f) for the mission's
criteria: p_f ← a p_f + (1 − a) p, a = exp(−h/T_f), p_f = p at the first sample (T_f = 0: p_f = p).

A rendered camera (``frames``: a :class:`~uvms.sim.frames.FrameSampler`) measures at its own frame rate instead:
between compiled chunks, in Python, it renders and detects the markers and writes the measurement into the state
(``measured``, held between frames); the stage then runs IBVS on that measurement and keeps the exact projection
only for the log, beside the detections (:func:`~uvms.sim.channels.detection_columns`). A marker the detector
misses is the frames' to bridge or to fail on, never the stage's.

What the stage cannot do it reports, and the period then runs in Python: a marker leaving the image or coming too
close (:meth:`CameraIBVS.explain` raises the :class:`~uvms.errors.VisibilityError` with its marker and time), and
an interaction matrix of deficient rank (the period's twist is then the minimum-norm solution of
:meth:`~uvms.vision.IBVS.velocity`, by the SVD).

The pixel noise is drawn from a generator seeded by ``seed`` in blocks of :data:`NOISE_BLOCK` periods, so period
k always gets the same normals, whichever loop runs it and however the run is cut into chunks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvms import dynamics
from uvms.dynamics.kernels import frame_pose_kernel
from uvms.model.vehicle import VehicleModel
from uvms.records import by_part, copy_vector, record
from uvms.sim import channels as ch
from uvms.sim.frames import FrameSampler
from uvms.spatial import jit
from uvms.vision import IBVS, PinholeCamera
from uvms.vision.camera import MIN_DEPTH_M, _project_and_check
from uvms.vision.ibvs import _ibvs_twist, filtered_derivative_step, ibvs_integral_twist, low_pass_step

NOISE_BLOCK = 256  # control periods of pixel noise drawn at a time (the stream does not depend on it)
OK, LOST, RANK_DEFICIENT = 0, 1, 2  # what the stage reports

CameraParams = record("CameraParams", "frame intrinsics markers noise_scale ibvs p_star Z_star derivative_tau_s "
                      "filter_s sampled", """The camera sensor's constants: the plant frame it sits on, the projection
[f_x, f_y, c_x, c_y, width, height, margin, min depth] (pixels, metres), the markers (N × 3, world), the pixel
noise in normalized coordinates (σ/f_x, σ/f_y), IBVS (:data:`~uvms.vision.ibvs.IBVSGains`), the desired
features p* (2N) and depths Z* (N, m), the derivative filter's τ [s], the feature filter's T_f [s] (0: none),
and whether the features are sampled by frames (the rendered camera: :mod:`uvms.sim.frames` writes the state's
``measured``) rather than projected every period.""")

CameraState = record("CameraState", "active t_meas t_sample last estimate filtered integral noise noise_start "
                     "next_last next_estimate next_filtered next_integral measured detected n_detected t_frame",
                     """What the camera carries from period to period: on or off (1, 0), the time of the last
measurement and of the derivative's last sample (NaN: none yet), the derivative's last sample and its estimate
(6), the filtered features and the integral ∫(p* − p) dt (2N), the pixel noise of the periods from
``noise_start`` on (standard normals, rows × N × 2), the period's new values of the four (committed with the
period); with sampled features, the measurement in use (2N, NaN: none yet), the last frame's detections (2N, NaN
where missed), how many markers it found and its capture time [s].""")


def _no_camera_stage(cam, state, model, q, k, t, io):
    return OK


@by_part("cam", absent=_no_camera_stage, inline=True)
def camera_stage(cam, state, model, q, k, t, io):
    """The camera's measurement and IBVS twist of period k (time t) into ``io.features``, ``io.filtered``,
    ``io.twist``, ``io.twist_rate``; returns OK, LOST or RANK_DEFICIENT (nothing of the period is kept then).
    Without a camera, nothing (no kernel called)."""
    return _camera_stage(cam, state, model, q, k, t, io)


@jit
def _camera_stage(cam, state, model, q, k, t, io):
    n = cam.markers.shape[0]
    if state.active[0] == 0.0:  # off: no features, no twist
        for j in range(2 * n):
            io.features[j] = np.nan
            io.filtered[j] = np.nan
        io.twist[:] = 0.0
        io.twist_rate[:] = 0.0
        return OK
    R_wc, p_wc = frame_pose_kernel(model.body, model.frames, model.ints, q, cam.frame)
    T_wc = np.eye(4)
    for a in range(3):
        for c in range(3):
            T_wc[a, c] = R_wc[a, c]
        T_wc[a, 3] = p_wc[a]
    x = cam.intrinsics
    _, xy, _, depth, kind, _ = _project_and_check(T_wc, cam.markers, x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7])
    if cam.sampled:  # the features are the frames' (io.features: the exact projection, logged beside them)
        for m in range(n):
            io.features[2 * m] = xy[m, 0] if depth[m] > 0.0 else np.nan
            io.features[2 * m + 1] = xy[m, 1] if depth[m] > 0.0 else np.nan
        p = state.measured
        if not math.isfinite(p[0]):  # no frame has arrived yet: no twist
            io.filtered[:] = np.nan
            io.twist[:] = 0.0
            io.twist_rate[:] = 0.0
            return OK
    else:
        if kind != 0:
            return LOST
        p = io.features
        noise = state.noise[k - state.noise_start[0]]
        for m in range(n):
            p[2 * m] = xy[m, 0] + cam.noise_scale[0] * noise[m, 0]
            p[2 * m + 1] = xy[m, 1] + cam.noise_scale[1] * noise[m, 1]
    first = math.isnan(state.t_meas[0])
    h = 0.0 if first else t - state.t_meas[0]
    copy_vector(state.next_filtered, state.filtered)
    copy_vector(state.next_integral, state.integral)
    if first or not cam.filter_s > 0.0:
        copy_vector(state.next_filtered, p)
    else:
        low_pass_step(state.next_filtered, p, math.exp(-h / cam.filter_s))
    copy_vector(io.filtered, state.next_filtered)
    b = cam.ibvs
    if b.kappa > 0.0:
        solved, _ = ibvs_integral_twist(b, p, depth, cam.p_star, cam.Z_star, state.next_integral, h, io.twist)
    else:
        solved, _ = _ibvs_twist(b, p, depth, cam.p_star, cam.Z_star, io.twist)
    if not solved:
        return RANK_DEFICIENT
    derivative_step(cam, state, t, io)
    return OK


@jit
def derivative_step(cam, state, t, io):
    """ν̇_c: the filtered derivative of the twist (:class:`~uvms.vision.FilteredDerivative`) into
    ``io.twist_rate`` and the state's new values; the first sample after a reset gives zero."""
    copy_vector(state.next_last, state.last)
    copy_vector(state.next_estimate, state.estimate)
    if math.isnan(state.t_sample[0]):
        copy_vector(state.next_last, io.twist)
        state.next_estimate[:] = 0.0
    elif t - state.t_sample[0] > 0.0:
        filtered_derivative_step(state.next_estimate, state.next_last, t - state.t_sample[0], cam.derivative_tau_s,
                                 io.twist)
    copy_vector(io.twist_rate, state.next_estimate)


@jit
def camera_commit(cam, state, t, restart_derivative):
    """Keep the period's measurement; ``restart_derivative``: the controller changed its mode in this period,
    so the derivative restarts at the next sample (no kick from the switch)."""
    if cam is None:
        return
    if state.active[0] == 0.0 or (cam.sampled and not math.isfinite(state.measured[0])):
        return
    copy_vector(state.filtered, state.next_filtered)
    copy_vector(state.integral, state.next_integral)
    copy_vector(state.last, state.next_last)
    copy_vector(state.estimate, state.next_estimate)
    state.t_meas[0] = t
    state.t_sample[0] = np.nan if restart_derivative else t


def _no_camera_log(cam, state, io, t, row, o):
    return o


@by_part("cam", absent=_no_camera_log, inline=True)
def camera_log(cam, state, io, t, row, o):
    """‖p − p*‖ and p, the IBVS twist, and with a feature filter ‖p_f − p*‖. With sampled features, p is the
    exact projection, and ‖p_m − p*‖ of the measurement p_m, the last frame's detections, how many markers it
    found and the measurement's age [s] follow p. Without a camera, nothing."""
    return _camera_log(cam, state, io.features, io.filtered, io.twist, t, row, o)


@jit
def _camera_log(cam, state, features, filtered, twist, t, row, o):
    o = ch.features_into(row, o, features, cam.p_star)
    if cam.sampled:
        o = ch.copy_into(row, ch.distance_into(row, o, state.measured, cam.p_star), state.detected)
        row[o] = state.n_detected[0]
        row[o + 1] = t - state.t_frame[0]
        o += 2
    o = ch.copy_into(row, o, twist)
    if cam.filter_s > 0.0:
        o = ch.distance_into(row, o, filtered, cam.p_star)
    return o


@dataclass(eq=False)
class CameraIBVS:
    """The end-effector camera and IBVS (module docstring) as a loop part.

    ``route`` names the task whose velocity and acceleration references receive ν_c and ν̇_c; ``seed`` seeds
    the pixel noise stream; ``feature_filter_s`` is T_f; ``integral_gain_per_s2`` is k_I of the integral action
    ν_c = λE⁺(p* − p) + k_I E⁺∫(p* − p) dt (integrating only while the twist is not capped); ``active`` False:
    the camera starts off (no features, no twist)."""

    plant_model: VehicleModel
    camera: PinholeCamera
    markers_world: np.ndarray
    ibvs: IBVS
    p_star: np.ndarray
    Z_star: np.ndarray
    derivative_tau_s: float
    pixel_noise_px: float = 0.0
    margin_px: float = 0.0
    frame: str = "camera"
    route: str = "camera"
    seed: int = 0
    feature_filter_s: float = 0.0
    integral_gain_per_s2: float = 0.0
    active: bool = True
    name: str = "camera"
    frames: FrameSampler | None = None

    def __post_init__(self):
        self.markers_world = np.ascontiguousarray(self.markers_world, dtype=float)
        self.p_star = np.ascontiguousarray(self.p_star, dtype=float)
        self.Z_star = np.ascontiguousarray(self.Z_star, dtype=float)
        self.n_markers = len(self.markers_world)
        sampled = ch.detection_columns(self.n_markers) if self.frames is not None else []
        self.columns = tuple(ch.feature_columns(self.n_markers) + sampled + ch.twist_columns("ibvs")
                             + (["feature_error_filtered"] if self.feature_filter_s > 0.0 else []))
        self._noise_scale = self.camera.noise_scale(self.pixel_noise_px)

    def params(self) -> CameraParams:
        ibvs = self.ibvs.gains(self.integral_gain_per_s2)
        return CameraParams(int(self.plant_model.frame_index(self.frame)),
                            np.array(self.camera.projection_parameters(self.margin_px, MIN_DEPTH_M), dtype=float),
                            self.markers_world, np.asarray(self._noise_scale, dtype=float), ibvs, self.p_star,
                            self.Z_star, float(self.derivative_tau_s), float(self.feature_filter_s),
                            self.frames is not None)

    def new_state(self) -> CameraState:
        """The state at a run's start: on or off as configured, no sample yet (and no frame), the noise streams
        from their seeds."""
        m = 2 * self.n_markers
        self.rng = np.random.default_rng(self.seed)
        if self.frames is not None:
            self.frames.reset()
        noise = np.zeros((0, self.n_markers, 2))
        return CameraState(np.array([1.0 if self.active else 0.0]), np.array([np.nan]), np.array([np.nan]),
                           np.zeros(6), np.zeros(6), np.zeros(m), np.zeros(m), noise, np.zeros(1, dtype=np.int64),
                           np.zeros(6), np.zeros(6), np.zeros(m), np.zeros(m), np.full(m, np.nan),
                           np.full(m, np.nan), np.zeros(1), np.array([np.nan]))

    def with_noise(self, state: CameraState, k: int, n: int) -> CameraState:
        """``state`` whose noise rows cover periods k … k + n − 1 (drawn in blocks of :data:`NOISE_BLOCK` from the
        run's generator, in period order: the stream does not depend on how the run is cut)."""
        start, rows = int(state.noise_start[0]), state.noise
        if k < start:
            raise ValueError(f"pixel noise of period {k} was dropped already (the buffer starts at {start})")
        if k + n <= start + len(rows):
            return state
        keep = rows[k - start:]
        blocks = [keep]
        have = len(keep)
        while have < n:
            blocks.append(self._draw(keep.shape[1:]))
            have += NOISE_BLOCK
        state.noise_start[0] = k
        return state._replace(noise=np.ascontiguousarray(np.concatenate(blocks)))

    def _draw(self, shape) -> np.ndarray:
        if not self.pixel_noise_px > 0.0:
            return np.zeros((NOISE_BLOCK,) + tuple(shape))
        return self.rng.standard_normal((NOISE_BLOCK,) + tuple(shape))

    def explain(self, q, t: float) -> None:
        """Raise the :class:`~uvms.errors.VisibilityError` of a period whose markers the stage reported lost."""
        T_wc = dynamics.frame_pose(self.plant_model, q, self.frame)
        self.camera.observe(T_wc, self.markers_world, t=t, margin_px=self.margin_px)
        raise AssertionError("the camera stage reported a lost marker that the Python projection sees")

    def minimum_norm_twist(self, params: CameraParams, state: CameraState, q, k: int, t: float, io) -> None:
        """A period whose interaction matrix is rank deficient: ν_c by the SVD (:meth:`~uvms.vision.IBVS.
        velocity`), the rest of the stage as usual (the features, the filter and the derivative)."""
        T_wc = dynamics.frame_pose(self.plant_model, q, self.frame)
        if self.frames is None:
            depth = self.camera.observe(T_wc, self.markers_world, t=t, margin_px=self.margin_px).depth_m
            p = np.array(io.features)
        else:  # (the frames' features: no visibility check of the exact projection)
            depth = (self.markers_world - T_wc[:3, 3]) @ T_wc[:3, 2]
            p = np.array(state.measured)
        h = 0.0 if math.isnan(state.t_meas[0]) else t - state.t_meas[0]
        if params.ibvs.kappa > 0.0:
            nu = self.ibvs.velocity_with_integral(p, self.p_star, depth, self.Z_star, state.next_integral, h,
                                                  self.integral_gain_per_s2)
        else:
            nu = self.ibvs.velocity(p, self.p_star, depth, self.Z_star)
        io.twist[:] = nu
        derivative_step(params, state, t, io)

    def features_at(self, q) -> np.ndarray:
        """The noise-free features p (2N) the camera sees at q (no state changes; raises VisibilityError)."""
        T_wc = dynamics.frame_pose(self.plant_model, q, self.frame)
        return np.array(self.camera.observe(T_wc, self.markers_world, margin_px=self.margin_px).features)

"""The rendered camera in the loop: frames at the camera's own rate, their latency, and the dropout hold.

The ideal camera measures the markers every control period, in its compiled stage. A real camera takes frames at
``rate_hz`` (10 Hz by default, against a control rate of 100 Hz or more) and hands each frame's detections to the
controller ``latency_s`` later. Between two frames the controller uses the last measurement (a zero-order hold):
the camera's compiled stage reads it from the camera's state (:data:`~uvms.sim.camera.CameraState` ``measured``)
instead of projecting the markers itself. This part, in Python, fills it in, between compiled chunks:

* at the **capture** of frame i (period k_i = round(i f_control / f_camera)), it renders the marker board at the
  camera's pose (:class:`~uvms.vision.RenderedCamera`), detects the markers and keeps the detection;
* at its **arrival** (period k_i + round(latency_s / h)), the detected centres become the measurement. A marker
  the detector missed is bridged from its last detection for at most ``dropout_hold_s``: held as it was
  (``dropout = "hold"``), or predicted from the camera's motion since then (``"predict"``, the default: the
  marker's last centre back-projected at its depth then, ``X = Z [x, y, 1]``, moved into the camera's frame of
  now and projected again; the vehicle's navigation gives the motion, the depth is the one IBVS uses). A marker
  missing longer than that ends the run: a :class:`~uvms.errors.VisibilityError` that names the markers (numbered
  from 1, as the log's columns), since when they are missing and the hold.

Until the first frame arrives (a latency) there is no measurement, and the camera commands no twist.

:class:`FrameSampler` counts the frames, the detections, and the error of the detected centres against the exact
projection at the capture pose (the summary's ``detection_rate`` and ``detected_feature_error_rms_px``), and keeps
a PNG of a frame every ``frames_every_s`` for the run folder (``camera/``). It draws the sensor's noise from its
own stream, seeded by the run's seed: the same seed gives the same frames.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from uvms import dynamics
from uvms.errors import VisibilityError
from uvms.vision import RenderedCamera
from uvms.vision._cv import require_cv2

FRAMES_SEED_OFFSET = 0x5EED_F4A3  # the frames' noise stream: the run's seed with this, apart from the pixel noise


@dataclass
class _Capture:
    """A frame taken, waiting for its arrival."""

    k_arrival: int
    t_s: float
    T_world_camera: np.ndarray
    features: np.ndarray  # (2N,) normalized, NaN where not found
    found: np.ndarray  # (N,) bool


@dataclass
class FrameStats:
    """What the frames were: ``frames`` taken, ``all_found`` with every marker detected, ``markers_found`` over
    all frames, the detected centres' error against the exact projection (sum of squares and of the
    components [px]), the PNGs kept [(t_s, bytes)]."""

    frames: int = 0
    all_found: int = 0
    markers_found: int = 0
    error_sq_px2: float = 0.0
    error_sum_px: np.ndarray = field(default_factory=lambda: np.zeros(2))
    images: list = field(default_factory=list)

    def summary(self, n_markers: int) -> dict:
        """The summary's fields of the rendered camera."""
        n = self.markers_found
        return {
            "camera_frames": self.frames,
            "detection_rate": self.all_found / self.frames if self.frames else math.nan,
            "marker_detection_rate": n / (self.frames * n_markers) if self.frames else math.nan,
            "detected_feature_error_rms_px": math.sqrt(self.error_sq_px2 / n) if n else math.nan,
            "detected_feature_bias_px": [float(x) for x in self.error_sum_px / n] if n else [math.nan] * 2,
            "camera_frames_saved": len(self.images),
        }


class FrameSampler:
    """The rendered camera's frames in the loop (module docstring).

    ``rendered`` renders and detects; ``plant_model`` and ``frame`` give the camera's pose; ``period_s`` the
    control period h; ``rate_hz``, ``latency_s``, ``dropout_hold_s``, ``dropout`` ("predict" or "hold") and
    ``frames_every_s`` (0: no PNGs) as in the config's ``[camera]``; ``seed`` seeds the sensor's noise.
    """

    def __init__(self, rendered: RenderedCamera, plant_model, frame: str, period_s: float, *, rate_hz: float = 10.0,
                 latency_s: float = 0.0, dropout_hold_s: float = 0.5, dropout: str = "predict",
                 frames_every_s: float = 0.0, seed: int = 0):
        if dropout not in ("predict", "hold"):
            raise ValueError(f"dropout must be 'predict' or 'hold', not {dropout!r}")
        self.rendered = rendered
        self.plant_model = plant_model
        self.frame = frame
        self.period_s = float(period_s)
        self.periods_per_frame = 1.0 / (float(rate_hz) * self.period_s)  # f_control / f_camera
        self.latency_periods = int(round(latency_s / self.period_s))
        self.dropout_hold_s = float(dropout_hold_s)
        self.dropout = dropout
        self.frames_every_s = float(frames_every_s)
        self.seed = int(seed)
        self.markers_world = rendered.board.centers_world()
        self.n_markers = len(self.markers_world)
        self.reset()

    # --- state ----------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """No frame yet, the noise stream from its seed, the statistics empty."""
        self.rng = np.random.default_rng([self.seed, FRAMES_SEED_OFFSET])
        self.next_frame = 0  # index i of the next capture
        self.pending: list[_Capture] = []
        n = self.n_markers
        self.last_xy = np.full((n, 2), np.nan)  # each marker's last detected centre (normalized)
        self.last_T = np.repeat(np.eye(4)[None], n, axis=0)  # the camera's pose at that detection
        self.last_depth = np.full(n, np.nan)  # and the marker's depth then [m]
        self.last_seen_s = np.zeros(n)  # when it was last detected (0 before any frame: the hold runs from t = 0)
        self.next_image_s = 0.0
        self.stats = FrameStats()

    def python_state(self) -> dict:
        """A copy of everything that changes (for :meth:`~uvms.sim.engine.Simulation.snapshot`)."""
        state = {k: copy.deepcopy(v) for k, v in vars(self).items()
                 if k in ("next_frame", "pending", "last_xy", "last_T", "last_depth", "last_seen_s", "next_image_s",
                          "stats")}
        state["rng"] = copy.deepcopy(self.rng.bit_generator.state)
        return state

    def restore_python_state(self, state: dict) -> None:
        state = copy.deepcopy(state)
        self.rng.bit_generator.state = state.pop("rng")
        vars(self).update(state)

    # --- the schedule ---------------------------------------------------------------------------------------
    def capture_period(self, i: int) -> int:
        """The control period of frame i's capture."""
        return int(round(i * self.periods_per_frame))

    def _first_work(self) -> int:
        """The period of the next capture or arrival."""
        return min([self.capture_period(self.next_frame)] + [c.k_arrival for c in self.pending])

    def next_stop(self, k: int) -> int:
        """The first period ≥ k at which this part has work (a capture or an arrival): the compiled loop runs up
        to it."""
        return max(self._first_work(), k)

    def due(self, k: int) -> bool:
        return self._first_work() <= k

    # --- one stop -------------------------------------------------------------------------------------------
    def sample(self, k: int, q: np.ndarray, camera_state) -> None:
        """Period k's captures and arrivals, at the state ``q`` of its start; the arrivals into ``camera_state``
        (``measured``, ``detected``, ``n_detected``, ``t_frame``). Raises VisibilityError when a marker has been
        missing longer than the hold."""
        t = k * self.period_s
        T_wc = None
        if self.capture_period(self.next_frame) <= k:
            while self.capture_period(self.next_frame + 1) <= k:  # frames of a time the camera was off: none
                self.next_frame += 1
            T_wc = dynamics.frame_pose(self.plant_model, q, self.frame)
            self._capture(k, t, T_wc)
            self.next_frame += 1
        while self.pending and self.pending[0].k_arrival <= k:
            capture = self.pending.pop(0)
            if T_wc is None:
                T_wc = dynamics.frame_pose(self.plant_model, q, self.frame)
            self._arrive(capture, t, T_wc, camera_state)

    def _capture(self, k: int, t: float, T_wc: np.ndarray) -> None:
        rendered = self.rendered
        image = rendered.frame(T_wc, self.rng)
        detection = rendered.detect(image)
        found = np.asarray(detection.found, bool)
        stats = self.stats
        stats.frames += 1
        stats.all_found += bool(found.all())
        stats.markers_found += int(found.sum())
        if found.any():
            cam = rendered.camera
            ideal_px = cam.to_pixels(rendered.ideal_features(T_wc).reshape(-1, 2))
            error = detection.centers_px[found] - ideal_px[found]
            stats.error_sq_px2 += float(np.sum(error ** 2))
            stats.error_sum_px += error.sum(axis=0)
        if self.frames_every_s > 0.0 and t >= self.next_image_s - 1e-9:
            stats.images.append((t, _png(image)))
            self.next_image_s = t + self.frames_every_s
        self.pending.append(_Capture(k + self.latency_periods, t, T_wc, np.array(detection.features), found))

    def _arrive(self, capture: _Capture, t: float, T_wc_now: np.ndarray, camera_state) -> None:
        """A frame's detections become the measurement; missing markers bridged or the run failed."""
        found = capture.found
        xy = capture.features.reshape(-1, 2)
        T = capture.T_world_camera
        depth = (self.markers_world - T[:3, 3]) @ T[:3, 2]  # Z of each marker in the camera frame then
        self.last_xy[found] = xy[found]
        self.last_T[found] = T
        self.last_depth[found] = depth[found]
        self.last_seen_s[found] = capture.t_s
        missing = np.flatnonzero(~found)
        stale = [int(m) for m in missing if t - self.last_seen_s[m] > self.dropout_hold_s + 1e-9]
        if stale:
            never = not np.all(np.isfinite(self.last_xy[stale]))
            since = "since the run began" if never else f"since t = {min(self.last_seen_s[stale]):.3f} s"
            raise VisibilityError(
                f"t = {t:.3f} s: markers lost: marker{'s' if len(stale) > 1 else ''} "
                f"{', '.join(str(m + 1) for m in stale)} not detected {since}, longer than camera.dropout_hold_s "
                f"= {self.dropout_hold_s:g} s (the water, the range or the view: see the frames, "
                "camera.frames_every_s)", t=t, marker=stale[0] + 1)
        measured = xy.copy()
        for m in missing:
            measured[m] = self._bridged(m, T_wc_now)
        if not np.all(np.isfinite(measured)):  # a marker not detected yet: no measurement (no twist)
            measured[:] = np.nan
        camera_state.measured[:] = measured.reshape(-1)
        camera_state.detected[:] = capture.features
        camera_state.n_detected[0] = float(found.sum())
        camera_state.t_frame[0] = capture.t_s

    def _bridged(self, m: int, T_wc_now: np.ndarray) -> np.ndarray:
        """Marker m's centre while it is missing: its last detection, held or moved with the camera (NaN if it
        was never detected)."""
        xy = self.last_xy[m]
        if self.dropout == "hold" or not np.all(np.isfinite(xy)):
            return xy
        T = self.last_T[m]
        point_world = T[:3, :3] @ (self.last_depth[m] * np.array([xy[0], xy[1], 1.0])) + T[:3, 3]
        p = T_wc_now[:3, :3].T @ (point_world - T_wc_now[:3, 3])
        return p[:2] / p[2] if p[2] > 0.0 else np.full(2, np.nan)

    def summary(self) -> dict:
        return self.stats.summary(self.n_markers)


def _png(image: np.ndarray) -> bytes:
    """The frame as PNG bytes (an RGB frame stored as RGB)."""
    cv2 = require_cv2()
    bgr = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, data = cv2.imencode(".png", bgr)
    if not ok:
        raise RuntimeError("OpenCV could not encode a camera frame as PNG")
    return data.tobytes()

"""The camera's sensor: spectral channels, exposure, Poisson–Gaussian noise and 8-bit quantization.

Photometry: a pixel seeing radiance L (``uvms.vision.optics`` units) collects e = L·S·τ electrons, S =
``sensitivity_e`` at the longest exposure and τ ∈ (0, 1] the exposure as a fraction of it; the analog gain g ≥
1 scales them to the signal s = g·e/N_fw (fraction of full scale, N_fw = ``full_well_e``). The noise is the
Poisson–Gaussian model of raw sensor data (Foi et al. 2008; EMVA 1288): photon shot noise, Poisson in e, plus
Gaussian read noise σ_r (``read_noise_e``, electrons), both in the heteroscedastic normal approximation:

    s̃ = s + (g/N_fw)·√(e + σ_r²)·n = s + √(g s/N_fw + (g σ_r/N_fw)²)·n,   n ~ N(0, 1);
    DN = clip(round(255 s̃), 0, 255).

So a dark scene, exposed at full τ and high gain, is noisy; a bright one, at short τ and unity gain, is clean.

Exposure: fixed (``exposure``, ``gain``), or automatic: the scale k = s/L that meters the frame's mean to
``exposure_target``, unless that would push its brightest pixel past ``highlight_level`` (highlight priority:
a small white board on dark water stays unsaturated); then τ = min(1, k N_fw/S) (the exposure first), and the
gain makes up the rest, up to ``max_gain``. It is instantaneous, set from the frame itself (a real
auto-exposure lags by a few frames).

The standard normals come from the frame's ``numpy.random.Generator`` only, so one seed gives one image:
16-bit codes from its bit generator's raw output, mapped through the normal quantile function (a normal law on
65 536 equiprobable levels, |n| ≤ 4.3, indistinguishable from N(0, 1) after 8-bit quantization, and several
times cheaper than ``Generator.standard_normal``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError
from uvms.vision._cv import require_cv2

COLOR_MODES = ("mono", "rgb")

MONO_WEIGHTS = (0.299, 0.587, 0.114)
"""The mono channel as a weighting of the R, G, B bands: the ITU-R BT.601 luma weights, which are what
``cv2.cvtColor(…, COLOR_RGB2GRAY)`` uses, so that a mono frame is the grey image of the rgb frame."""

FULL_SCALE_DN = 255

MIN_EXPOSURE = 1e-5
"""The shortest exposure, as a fraction of the longest (e.g. 10 µs against 1/30 s would be 3e-4)."""


@functools.cache
def _normal_quantiles() -> np.ndarray:
    from scipy.special import ndtri

    return ndtri((np.arange(65536) + 0.5) / 65536.0).astype(np.float32)


def standard_normals(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Standard normals (float32) of ``shape`` from ``rng``: 16-bit codes from its bit generator's raw output
    (four per 64-bit word), through the normal quantile function (module docstring)."""
    n = int(np.prod(shape))
    words = rng.bit_generator.random_raw((n + 3) // 4)
    codes = words.astype("<u8", copy=False).view("<u2")[:n]
    return np.take(_normal_quantiles(), codes).reshape(shape)


@dataclass(frozen=True)
class Exposure:
    """One frame's exposure: ``fraction`` τ of the longest exposure and analog ``gain`` g; ``scale`` k = s/L,
    the signal (fraction of full scale) per unit radiance."""

    fraction: float
    gain: float
    scale: float


def _positive(field: str, value, low: float = 0.0) -> None:
    if not (isinstance(value, (int, float)) and np.isfinite(value) and value > low):
        raise ConfigError(field, f"must be a number > {low:g}, got {value!r}", f"> {low:g}")


@dataclass(frozen=True)
class Sensor:
    """``color``: ``"mono"`` (one channel, :data:`MONO_WEIGHTS`) or ``"rgb"`` (the three bands); photometry,
    noise (``noise = False`` for none) and exposure as in the module docstring.

    Defaults: a global-shutter machine-vision CMOS pixel of the 3.45 µm class (10 000 e⁻ full well, 3 e⁻ read
    noise, as their EMVA 1288 data sheets give), up to 24 dB of gain; S = 5·10⁶ e⁻ is derived in
    docs/camera.md (f/2, quantum efficiency 0.6, 1/30 s, a white board under 100 klux of daylight).
    """

    color: str = "mono"
    full_well_e: float = 10000.0
    read_noise_e: float = 3.0
    sensitivity_e: float = 5.0e6
    max_gain: float = 16.0
    noise: bool = True
    auto_exposure: bool = True
    exposure_target: float = 0.4
    highlight_level: float = 0.9
    exposure: float = 1.0
    gain: float = 1.0

    def __post_init__(self) -> None:
        if self.color not in COLOR_MODES:
            raise ConfigError("camera.color", f"unknown colour mode {self.color!r}", ", ".join(COLOR_MODES))
        for name in ("full_well_e", "sensitivity_e"):
            _positive(f"camera.{name}", getattr(self, name))
        if not (isinstance(self.read_noise_e, (int, float)) and 0.0 <= self.read_noise_e < np.inf):
            raise ConfigError(
                "camera.read_noise_e", f"must be a number ≥ 0, got {self.read_noise_e!r}", ">= 0"
            )
        for name in ("max_gain", "gain"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 1.0 <= value < np.inf):
                raise ConfigError(
                    f"camera.{name}", f"must be a number ≥ 1, got {value!r}", ">= 1 (unity gain)"
                )
        for name in ("exposure_target", "highlight_level", "exposure"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < value <= 1.0):
                raise ConfigError(f"camera.{name}", f"must lie in (0, 1], got {value!r}", "0 < value ≤ 1")

    @property
    def channel_weights(self) -> np.ndarray:
        """(C, 3): each output channel as a weighting of the R, G, B bands."""
        return np.array([MONO_WEIGHTS]) if self.color == "mono" else np.eye(3)

    def exposure_of(self, fraction: float, gain: float) -> Exposure:
        """The :class:`Exposure` of exposure ``fraction`` τ and ``gain`` g: k = S τ g / N_fw."""
        return Exposure(float(fraction), float(gain), self.sensitivity_e * fraction * gain / self.full_well_e)

    def exposure_for(self, radiance: np.ndarray) -> Exposure:
        """The exposure of a frame of ``radiance``: metered on the whole frame when ``auto_exposure`` (module
        docstring), else the fixed ``exposure`` and ``gain``."""
        if not self.auto_exposure:
            return self.exposure_of(self.exposure, self.gain)
        cv2 = require_cv2()
        flat = radiance.reshape(radiance.shape[0], -1)
        mean = float(cv2.mean(flat)[0])
        peak = float(cv2.minMaxLoc(flat)[1])
        if peak <= 0.0:
            return self.exposure_of(1.0, self.max_gain)
        wanted = min(
            self.exposure_target / mean, self.highlight_level / peak
        )  # k, in full scale per radiance
        unity = wanted * self.full_well_e / self.sensitivity_e  # τ·g needed
        fraction = float(np.clip(unity, MIN_EXPOSURE, 1.0))
        return self.exposure_of(fraction, float(np.clip(unity / fraction, 1.0, self.max_gain)))

    def capture(
        self, radiance: np.ndarray, rng: np.random.Generator | None, exposure: Exposure | None = None
    ) -> np.ndarray:
        """The 8-bit image (uint8, the shape of ``radiance``) of a radiance image (float32); ``exposure``
        defaults to :meth:`exposure_for`. ``rng`` may be None only without noise."""
        cv2 = require_cv2()
        x = self.exposure_for(radiance) if exposure is None else exposure
        k = x.scale
        if self.noise:
            if rng is None:
                raise ValueError("a noisy sensor needs a numpy.random.Generator (rng)")
            # in radiance units: σ_L² = (g s/N_fw + (g σ_r/N_fw)²) / k², s = k L, L ≥ 0 (one cv2 pass per
            # line)
            positive = cv2.threshold(radiance, 0.0, 0.0, cv2.THRESH_TOZERO)[1]
            g_over_n = x.gain / self.full_well_e
            sd = cv2.addWeighted(
                positive, g_over_n / k, positive, 0.0, (g_over_n * self.read_noise_e / k) ** 2
            )
            sd = cv2.sqrt(sd)
            noisy = cv2.add(radiance, cv2.multiply(sd, standard_normals(rng, radiance.shape)))
        else:
            noisy = radiance
        noisy = cv2.threshold(noisy, 0.0, 0.0, cv2.THRESH_TOZERO)[1]
        # round(255 k L), saturated to 0 … 255 (the argument is ≥ 0, so the absolute value is a no-op)
        return cv2.convertScaleAbs(noisy, alpha=FULL_SCALE_DN * k)

"""The camera's sensor: spectral channels, exposure, Poisson–Gaussian noise and 8-bit quantization.

Signal s (fraction of full scale) = exposure gain × radiance (``uvms.vision.optics`` units). The noise is the
Poisson–Gaussian model of raw sensor data (Foi et al. 2008; EMVA 1288): photon shot noise, Poisson in the
electrons s·N_fw (N_fw = ``full_well_e``, the electrons at full scale), plus Gaussian read noise σ_r
(``read_noise_e``), both in the heteroscedastic normal approximation that holds from a few electrons on:

    s̃ = s + √(σ_r²/N_fw² + s/N_fw) · n,   n ~ N(0, 1);   DN = clip(round(255 s̃), 0, 255).

The standard normals come from the frame's ``numpy.random.Generator`` only (as 16-bit uniform integers mapped
through the normal quantile function: a normal law on 65 536 equiprobable levels, |n| ≤ 4.3, indistinguishable
from N(0, 1) after 8-bit quantization and 4 times cheaper than ``Generator.standard_normal``), so one seed
gives one image.

Exposure: fixed (``exposure_gain``), or automatic: the mean of the frame metered to ``exposure_target``,
unless that would push the brightest pixel past ``highlight_level`` (highlight priority: a small white board
on dark water stays unsaturated), within [``min_exposure_gain``, ``max_exposure_gain``]. It is instantaneous,
set frame by frame from the frame itself (a real auto-exposure lags by a few frames).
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


@functools.cache
def _normal_quantiles() -> np.ndarray:
    from scipy.special import ndtri

    return ndtri((np.arange(65536) + 0.5) / 65536.0).astype(np.float32)


def standard_normals(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Standard normals (float32) of ``shape`` from ``rng`` (the 16-bit quantile method of the module
    docstring)."""
    codes = rng.integers(0, 65536, size=shape, dtype=np.uint16)
    return np.take(_normal_quantiles(), codes)


@dataclass(frozen=True)
class Sensor:
    """``color``: ``"mono"`` (one channel, :data:`MONO_WEIGHTS`) or ``"rgb"`` (the three bands); noise
    (``full_well_e``, ``read_noise_e``; ``noise = False`` for none) and exposure as in the module
    docstring."""

    color: str = "mono"
    full_well_e: float = 2500.0
    read_noise_e: float = 25.0
    noise: bool = True
    auto_exposure: bool = True
    exposure_target: float = 0.4
    highlight_level: float = 0.9
    exposure_gain: float = 1.0
    min_exposure_gain: float = 1e-3
    max_exposure_gain: float = 1e3

    def __post_init__(self) -> None:
        if self.color not in COLOR_MODES:
            raise ConfigError("camera.color", f"unknown colour mode {self.color!r}", ", ".join(COLOR_MODES))
        for name in ("full_well_e", "exposure_gain", "min_exposure_gain", "max_exposure_gain"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0.0):
                raise ConfigError(f"camera.{name}", f"must be a positive number, got {value!r}", "> 0")
        if not (
            isinstance(self.read_noise_e, (int, float))
            and np.isfinite(self.read_noise_e)
            and self.read_noise_e >= 0.0
        ):
            raise ConfigError(
                "camera.read_noise_e", f"must be a non-negative number, got {self.read_noise_e!r}", ">= 0"
            )
        for name in ("exposure_target", "highlight_level"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < value <= 1.0):
                raise ConfigError(
                    f"camera.{name}",
                    f"must lie in (0, 1], got {value!r}",
                    "0 < level ≤ 1 (a fraction of full scale)",
                )
        if self.min_exposure_gain > self.max_exposure_gain:
            raise ConfigError(
                "camera.min_exposure_gain",
                f"{self.min_exposure_gain!r} exceeds max_exposure_gain {self.max_exposure_gain!r}",
                "min ≤ max",
            )

    @property
    def channel_weights(self) -> np.ndarray:
        """(C, 3): each output channel as a weighting of the R, G, B bands."""
        return np.array([MONO_WEIGHTS]) if self.color == "mono" else np.eye(3)

    def exposure_for(self, radiance: np.ndarray) -> float:
        """The exposure gain for a frame of ``radiance``: when ``auto_exposure``, metered on every 2nd pixel
        in each direction (module docstring), else ``exposure_gain``."""
        if not self.auto_exposure:
            return float(self.exposure_gain)
        sample = radiance[::2, ::2]
        mean, peak = float(np.mean(sample)), float(np.max(sample))
        if peak <= 0.0:
            return float(self.max_exposure_gain)
        gain = min(self.exposure_target / mean, self.highlight_level / peak)
        return float(np.clip(gain, self.min_exposure_gain, self.max_exposure_gain))

    def capture(
        self, radiance: np.ndarray, rng: np.random.Generator | None, gain: float | None = None
    ) -> np.ndarray:
        """The 8-bit image (uint8, the shape of ``radiance``) of a radiance image (float32); ``gain`` defaults
        to :meth:`exposure_for`. ``rng`` may be None only without noise."""
        cv2 = require_cv2()
        k = self.exposure_for(radiance) if gain is None else float(gain)
        if self.noise:
            if rng is None:
                raise ValueError("a noisy sensor needs a numpy.random.Generator (rng)")
            # in radiance units: σ_L² = (σ_r²/N² + k L/N) / k²
            sd = np.maximum(radiance, 0.0) * np.float32(1.0 / (k * self.full_well_e))
            sd += np.float32((self.read_noise_e / (k * self.full_well_e)) ** 2)
            sd = cv2.sqrt(sd)
            sd *= standard_normals(rng, radiance.shape)
            sd += radiance
            np.maximum(sd, 0.0, out=sd)
            radiance = sd
        else:
            radiance = np.maximum(radiance, 0.0)
        # round(255 k L), saturated to 0 … 255 (the argument is ≥ 0 here, so the absolute value is a no-op)
        return cv2.convertScaleAbs(radiance, alpha=FULL_SCALE_DN * k)

"""Underwater image formation per colour band: water, daylight, vehicle lamps, and the coarse maps that the
rendered camera composes its image from. docs/camera.md derives the model and sources the coefficients.

Bands: R, G, B at 600, 525 and 450 nm; every per-band quantity is a length-3 array in that order.

Units: radiances are in units of 1/π of the radiance of a white Lambertian surface under unit irradiance (the
common factor 1/π is dropped from every term, which the exposure absorbs); irradiances are relative to the
daylight at the sea surface (``Daylight.surface_irradiance``); a lamp's ``intensity`` is the irradiance it
gives 1 m away on its axis in clear air.

The model (revised model of Akkaynak & Treibitz 2018, with a forward-scatter term after Jaffe 1990 and
McGlamery 1980), for a pixel that sees the board at range z with coverage α (the rest of the pixel sees open
water):

    I = α·[J e^{−β_D z} + (J ⊛ g_z)(e^{−G z} − e^{−β_D z}) + B∞ (1 − e^{−β_B z}) + B_L(z)]
        + (1 − α)·[B∞ + B_L(∞)]

* J = ρ·E: the board's radiance, reflectance ρ times the irradiance E on it (daylight E_d plus the lamps);
* β_D, β_B: the attenuation of the direct signal and of the backscatter (the revised model's point is that
  they differ for wideband channels; both default to the beam attenuation c = a + b, the narrow-band limit);
* G = a + κ b ≤ c: the attenuation of the forward-scattered image, which keeps the light scattered into small
  angles (κ = ``forward_scatter_loss``), blurred by a Gaussian g_z of angular σ = φ b z (φ =
  ``forward_blur_rad``);
* B∞ = μ (b/c) E_d: the veiling light, the radiance of an infinitely long line of sight (μ =
  ``veil_fraction``);
* B_L(z): the lamps' light scattered back into the pixel's ray within the range z (single scattering).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError

BANDS = ("R", "G", "B")
BAND_WAVELENGTHS_NM = (600.0, 525.0, 450.0)

_MIN_LAMP_DISTANCE_M = 0.02
"""Lamp irradiance is capped at that of this distance (the lamp's own size), so a ray through the lamp stays
finite."""


def _triple(field: str, value, *, allow_none: bool = False) -> tuple[float, float, float] | None:
    """A per-band coefficient (R, G, B) of non-negative finite numbers; a scalar applies to all three
    bands."""
    if value is None and allow_none:
        return None
    a = (
        np.broadcast_to(np.asarray(value, dtype=float), (3,))
        if np.ndim(value) == 0
        else np.asarray(value, float)
    )
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise ConfigError(
            field, f"must be three non-negative numbers (R, G, B), got {value!r}", "(R, G, B) ≥ 0"
        )
    return tuple(float(x) for x in a)


def _fraction(field: str, value: float, low: float = 0.0, high: float = 1.0) -> float:
    if not (isinstance(value, (int, float)) and low <= value <= high):
        raise ConfigError(
            field, f"must be a number from {low:g} to {high:g}, got {value!r}", f"{low:g} … {high:g}"
        )
    return float(value)


@dataclass(frozen=True)
class Water:
    """Inherent optical properties per band (R, G, B), in 1/m, and the coefficients of the image model.

    ``absorption_per_m`` a, ``scattering_per_m`` b, ``diffuse_attenuation_per_m`` K_d (of downwelling
    daylight); ``direct_attenuation_per_m`` β_D and ``backscatter_attenuation_per_m`` β_B (None: the beam
    attenuation c = a + b); ``veil_fraction`` μ; ``forward_scatter_loss`` κ; ``forward_blur_rad`` φ;
    ``phase_asymmetry`` g of the Henyey–Greenstein phase function (module docstring). Field names are the
    ``[water]`` config keys.
    """

    absorption_per_m: tuple[float, float, float]
    scattering_per_m: tuple[float, float, float]
    diffuse_attenuation_per_m: tuple[float, float, float]
    direct_attenuation_per_m: tuple[float, float, float] | None = None
    backscatter_attenuation_per_m: tuple[float, float, float] | None = None
    veil_fraction: float = 0.3
    forward_scatter_loss: float = 0.3
    forward_blur_rad: float = 0.02
    phase_asymmetry: float = 0.924

    def __post_init__(self) -> None:
        for name in (
            "absorption_per_m",
            "scattering_per_m",
            "diffuse_attenuation_per_m",
            "direct_attenuation_per_m",
            "backscatter_attenuation_per_m",
        ):
            object.__setattr__(
                self,
                name,
                _triple(
                    f"water.{name}",
                    getattr(self, name),
                    allow_none=name.startswith(("direct", "backscatter")),
                ),
            )
        object.__setattr__(self, "veil_fraction", _fraction("water.veil_fraction", self.veil_fraction))
        object.__setattr__(
            self, "forward_scatter_loss", _fraction("water.forward_scatter_loss", self.forward_scatter_loss)
        )
        object.__setattr__(
            self, "forward_blur_rad", _fraction("water.forward_blur_rad", self.forward_blur_rad, 0.0, 1.0)
        )
        object.__setattr__(
            self, "phase_asymmetry", _fraction("water.phase_asymmetry", self.phase_asymmetry, -0.999, 0.999)
        )

    # -- coefficients (arrays over the bands) ----------------------------------------------------------------

    @property
    def beam_attenuation_per_m(self) -> np.ndarray:
        """c = a + b."""
        return np.add(self.absorption_per_m, self.scattering_per_m)

    @property
    def beta_direct_per_m(self) -> np.ndarray:
        """β_D: attenuation of unscattered light (the board's signal, and the lamps' beams)."""
        d = self.direct_attenuation_per_m
        return self.beam_attenuation_per_m if d is None else np.array(d)

    @property
    def beta_backscatter_per_m(self) -> np.ndarray:
        """β_B: the rate at which the daylight backscatter approaches the veiling light."""
        d = self.backscatter_attenuation_per_m
        return self.beam_attenuation_per_m if d is None else np.array(d)

    @property
    def forward_attenuation_per_m(self) -> np.ndarray:
        """G = a + κ b, the attenuation of the forward-scattered image (Jaffe 1990)."""
        return np.asarray(self.absorption_per_m) + self.forward_scatter_loss * np.asarray(
            self.scattering_per_m
        )

    @property
    def single_scattering_albedo(self) -> np.ndarray:
        """b/c (0 where c = 0)."""
        c = self.beam_attenuation_per_m
        return np.divide(self.scattering_per_m, c, out=np.zeros(3), where=c > 0.0)

    def visibility_m(self, band: str = "G") -> float:
        """The horizontal visibility of a black target in daylight, 4.6/c (Zaneveld & Pegau 2003), in
        ``band``."""
        c = self.beam_attenuation_per_m[BANDS.index(band)]
        return math.inf if c == 0.0 else 4.6 / float(c)

    def scaled(self, factor: float) -> Water:
        """The same water with every coefficient (a, b, K_d, β_D, β_B) times ``factor``: more or less turbid
        with the same colour and albedo."""
        if not (np.isfinite(factor) and factor >= 0.0):
            raise ConfigError("water.scale", f"must be a non-negative number, got {factor!r}", ">= 0")

        def times(v):
            return None if v is None else tuple(factor * x for x in v)

        return dataclasses.replace(
            self,
            absorption_per_m=times(self.absorption_per_m),
            scattering_per_m=times(self.scattering_per_m),
            diffuse_attenuation_per_m=times(self.diffuse_attenuation_per_m),
            direct_attenuation_per_m=times(self.direct_attenuation_per_m),
            backscatter_attenuation_per_m=times(self.backscatter_attenuation_per_m),
        )

    # -- the terms of the model ------------------------------------------------------------------------------

    def transmission(self, range_m: np.ndarray) -> np.ndarray:
        """e^{−β_D z} (..., 3) of the direct signal over ranges (...) (∞ gives 0)."""
        return np.exp(-np.multiply.outer(np.asarray(range_m, float), self.beta_direct_per_m))

    def forward_scatter(self, range_m: np.ndarray) -> np.ndarray:
        """e^{−G z} − e^{−β_D z} (..., 3), ≥ 0: the fraction of the board's light that arrives
        forward-scattered."""
        z = np.asarray(range_m, float)
        return np.maximum(
            np.exp(-np.multiply.outer(z, self.forward_attenuation_per_m)) - self.transmission(z), 0.0
        )

    def veiling_light(self, daylight: Daylight) -> np.ndarray:
        """B∞ = μ (b/c) E_d (3,): the radiance of open water, the background of every image."""
        return self.veil_fraction * self.single_scattering_albedo * daylight.irradiance(self)

    def backscatter(self, range_m: np.ndarray, daylight: Daylight) -> np.ndarray:
        """B∞ (1 − e^{−β_B z}) (..., 3): daylight scattered into a line of sight of length z."""
        z = np.asarray(range_m, float)
        return self.veiling_light(daylight) * -np.expm1(-np.multiply.outer(z, self.beta_backscatter_per_m))

    def phase_function(self, cos_angle: np.ndarray) -> np.ndarray:
        """Henyey–Greenstein phase function p(ψ) (1/sr, ∫ p dΩ = 1) of the scattering angle's cosine."""
        g = self.phase_asymmetry
        return (1.0 - g * g) / (4.0 * math.pi * (1.0 + g * g - 2.0 * g * np.asarray(cos_angle)) ** 1.5)


WATER_PRESETS: dict[str, Water] = {
    # Petzold (1972) a, b at ~530 nm in G; R and B after the spectral shape of a Jerlov (1976) water type
    # (clear_ocean ≈ IB, coastal ≈ 3C, turbid_harbor ≈ 9C); derivation and sources in docs/camera.md
    "clear_ocean": Water((0.276, 0.114, 0.099), (0.033, 0.037, 0.044), (0.245, 0.054, 0.036)),
    "coastal": Water((0.289, 0.179, 0.341), (0.193, 0.219, 0.258), (0.33, 0.20, 0.39)),
    "turbid_harbor": Water((0.213, 0.366, 1.063), (1.611, 1.824, 2.148), (0.60, 0.78, 1.60)),
    "none": Water((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
}


def water_preset(name: str = "clear_ocean", **overrides) -> Water:
    """The preset ``name`` (``[water] preset``) with fields replaced by ``overrides`` (the other ``[water]``
    keys)."""
    if name not in WATER_PRESETS:
        raise ConfigError("water.preset", f"unknown water preset {name!r}", ", ".join(WATER_PRESETS))
    fields = {f.name for f in dataclasses.fields(Water)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ConfigError(
            f"water.{unknown[0]}", "is not a coefficient of the water model", ", ".join(sorted(fields))
        )
    return dataclasses.replace(WATER_PRESETS[name], **overrides)


@dataclass(frozen=True)
class Daylight:
    """Daylight from the surface: ``surface_irradiance`` (R, G, B) just below the surface, attenuated to the
    scene's ``depth_m`` as E_d = E_d(0) e^{−K_d d}. It lights the board (as a horizontal surface would be lit)
    and makes the veiling light. ``surface_irradiance = 0`` is a night or deep dive: only the lamps light the
    scene."""

    surface_irradiance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    depth_m: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "surface_irradiance", _triple("daylight.surface_irradiance", self.surface_irradiance)
        )
        if not (isinstance(self.depth_m, (int, float)) and np.isfinite(self.depth_m) and self.depth_m >= 0.0):
            raise ConfigError(
                "daylight.depth_m", f"must be a non-negative depth, got {self.depth_m!r}", ">= 0 m"
            )

    def irradiance(self, water: Water) -> np.ndarray:
        """E_d (3,) at the scene's depth."""
        return np.asarray(self.surface_irradiance) * np.exp(
            -np.asarray(water.diffuse_attenuation_per_m) * self.depth_m
        )


@dataclass(frozen=True)
class Lamp:
    """A vehicle lamp fixed to the camera: ``position_camera_m`` and ``direction_camera`` (normalized) in the
    camera frame, beam pattern D(θ) = cos^m θ (m = ``beam_exponent``; 0 outside the front half-space),
    ``intensity`` (R, G, B) the irradiance on the axis 1 m away without water, relative to the surface
    daylight (about 100 klux): the default 0.03 is a 3000 cd lamp, a diver's or a small ROV's LED lamp of a
    few thousand lumens."""

    position_camera_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction_camera: tuple[float, float, float] = (0.0, 0.0, 1.0)
    beam_exponent: float = 4.0
    intensity: tuple[float, float, float] = (0.03, 0.03, 0.03)

    def __post_init__(self) -> None:
        p = np.asarray(self.position_camera_m, float)
        a = np.asarray(self.direction_camera, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(
                "lamp.position_camera_m",
                f"must be 3 finite numbers, got {self.position_camera_m!r}",
                "(x, y, z) m",
            )
        norm = np.linalg.norm(a) if a.shape == (3,) and np.all(np.isfinite(a)) else 0.0
        if norm == 0.0:
            raise ConfigError(
                "lamp.direction_camera",
                f"must be a non-zero vector, got {self.direction_camera!r}",
                "(x, y, z), not 0",
            )
        if not (isinstance(self.beam_exponent, (int, float)) and 0.0 <= self.beam_exponent <= 1e4):
            raise ConfigError(
                "lamp.beam_exponent",
                f"must be a number from 0 to 1e4, got {self.beam_exponent!r}",
                "0 (a hemisphere) … 1e4 (a pencil beam)",
            )
        object.__setattr__(self, "position_camera_m", tuple(float(x) for x in p))
        object.__setattr__(self, "direction_camera", tuple(float(x) for x in a / norm))
        object.__setattr__(self, "intensity", _triple("lamp.intensity", self.intensity))

    @property
    def half_power_angle_deg(self) -> float:
        """The angle off the axis at which the beam falls to half: cos^m θ = ½."""
        return 90.0 if self.beam_exponent == 0 else math.degrees(math.acos(0.5 ** (1.0 / self.beam_exponent)))

    def beam_irradiance(self, water: Water, points_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(E (..., 3), w (..., 3)): the irradiance on a surface facing the lamp at points (..., 3) of the
        camera frame, I₀ D(θ) e^{−β_D d} / d² (inverse square, attenuation along the light path), and the unit
        direction w of the light's travel."""
        v = np.asarray(points_camera, float) - np.asarray(self.position_camera_m)
        d = np.linalg.norm(v, axis=-1)
        w = v / np.maximum(d, 1e-300)[..., None]
        cos_axis = np.clip(w @ np.asarray(self.direction_camera), 0.0, 1.0)
        pattern = cos_axis**self.beam_exponent if self.beam_exponent > 0 else (cos_axis > 0.0).astype(float)
        falloff = pattern / np.maximum(d, _MIN_LAMP_DISTANCE_M) ** 2
        E = (falloff[..., None] * np.asarray(self.intensity)) * np.exp(
            -np.multiply.outer(d, water.beta_direct_per_m)
        )
        return E, w


def lamp_irradiance(
    lamps: Sequence[Lamp], water: Water, points_camera: np.ndarray, normal_into_board: np.ndarray
) -> np.ndarray:
    """Σ_lamps I₀ D(θ) e^{−β_D d} cos θ_i / d² (..., 3): the lamps' irradiance on the board at points (..., 3)
    of the camera frame, θ_i the angle of incidence (the board faces −``normal_into_board``; light from behind
    is 0)."""
    P = np.asarray(points_camera, float)
    total = np.zeros(P.shape[:-1] + (3,))
    n = np.asarray(normal_into_board, float)
    for lamp in lamps:
        E, w = lamp.beam_irradiance(water, P)
        total += E * np.clip(w @ n, 0.0, None)[..., None]
    return total


class LampBackscatter:
    """The lamps' light scattered back along each ray of a grid, by range (single scattering; Jaffe 1990,
    §III):

        B_L(z) = ∫₀^z b p(ψ(s)) Σ_lamps E_lamp(s d̂) e^{−β_D s} ds

    with E_lamp the irradiance of the beam at the point s d̂ on the ray (:meth:`Lamp.beam_irradiance`), ψ the
    angle between the beam's travel and the way back to the camera, p the Henyey–Greenstein phase function
    (times π, the radiance unit of the module docstring). The lamps move with the camera, so the integral
    depends on the ray and the range only: it is tabulated once per ray at ``n_steps`` ranges, quadratically
    spaced up to ``max_range_m`` (6/β_D: the integrand has fallen by e^{−12} there), and looked up per frame.
    """

    def __init__(self, lamps: Sequence[Lamp], water: Water, rays_camera: np.ndarray, n_steps: int = 96):
        self.shape = rays_camera.shape[:-1]
        b = np.asarray(water.scattering_per_m)
        self.table = None
        beta = water.beta_direct_per_m
        self.max_range_m = float(np.clip(6.0 / max(float(beta.min()), 1e-6), 1.0, 200.0))
        self.n_steps = int(n_steps)
        if not lamps or not np.any(b > 0.0):
            return
        unit = rays_camera / np.linalg.norm(rays_camera, axis=-1, keepdims=True)
        s = self.max_range_m * np.linspace(0.0, 1.0, self.n_steps) ** 2
        points = unit[..., None, :] * s[:, None]  # (..., K, 3)
        integrand = np.zeros(points.shape[:-1] + (3,))
        for lamp in lamps:
            E, w = lamp.beam_irradiance(water, points)
            cos_psi = -np.einsum("...kj,...j->...k", w, unit)
            integrand += E * water.phase_function(cos_psi)[..., None]
        integrand *= math.pi * b * np.exp(-np.multiply.outer(s, beta))
        ds = np.diff(s)[:, None]
        cumulative = np.zeros_like(integrand)
        cumulative[..., 1:, :] = np.cumsum(
            0.5 * (integrand[..., 1:, :] + integrand[..., :-1, :]) * ds, axis=-2
        )
        self.table = cumulative.astype(np.float32)
        self._index = np.indices(self.shape)

    def along(self, range_m: np.ndarray) -> np.ndarray:
        """B_L (…, 3) along each ray of the grid up to ``range_m`` (grid shape; ∞ for the whole ray)."""
        if self.table is None:
            return np.zeros(self.shape + (3,))
        k = (self.n_steps - 1) * np.sqrt(np.clip(np.asarray(range_m) / self.max_range_m, 0.0, 1.0))
        k0 = np.minimum(k.astype(int), self.n_steps - 2)
        f = (k - k0)[..., None]
        rows, cols = self._index
        return self.table[rows, cols, k0] * (1.0 - f) + self.table[rows, cols, k0 + 1] * f

    def total(self) -> np.ndarray:
        """B_L(∞) (…, 3)."""
        return self.along(np.full(self.shape, np.inf))


@dataclass(frozen=True, eq=False)
class FormationMaps:
    """The image model's terms on a coarse grid of pixels (rows, cols, C) for C output channels, so that

        I = background + ρα·direct + (ρα ⊛ g)·forward + α·board

    (module docstring): ``background`` = B∞ + B_L(∞); ``direct`` = E e^{−β_D z}; ``forward`` = E (e^{−G z} −
    e^{−β_D z}); ``board`` = B_L(z) − B_L(∞) − B∞ e^{−β_B z}; ``blur_px`` (C,) the σ of g in pixels."""

    background: np.ndarray
    direct: np.ndarray
    forward: np.ndarray
    board: np.ndarray
    blur_px: np.ndarray


class ImageFormation:
    """The image model for one camera grid, water and lighting; :meth:`maps` evaluates it for one board pose.

    ``rays_camera`` (rows, cols, 3): the rays of the grid's pixels; ``channel_weights`` (C, 3): each output
    channel as a weighted sum of the bands (the sensor's spectral response); ``focal_px`` turns the blur's
    angle into pixels.
    """

    def __init__(
        self,
        rays_camera: np.ndarray,
        water: Water,
        daylight: Daylight,
        lamps: Sequence[Lamp],
        channel_weights: np.ndarray,
        focal_px: float,
    ):
        self.water = water
        self.daylight = daylight
        self.lamps = tuple(lamps)
        self.weights = np.asarray(channel_weights, float)
        self.focal_px = float(focal_px)
        self.veil = water.veiling_light(daylight)
        self.ambient = daylight.irradiance(water)
        self.lamp_backscatter = LampBackscatter(self.lamps, water, rays_camera)
        self._open_water = self.lamp_backscatter.total()
        self._background = self._channels(self.veil + self._open_water)

    def background(self) -> np.ndarray:
        """B∞ + B_L(∞) (rows, cols, C): what a pixel sees when the board is nowhere in its ray."""
        return self._background

    def maps(
        self,
        ranges_m: np.ndarray,
        points_camera: np.ndarray,
        normal_into_board: np.ndarray,
        center_camera: np.ndarray,
    ) -> FormationMaps:
        """The maps for the board's plane met at ``ranges_m`` (rows, cols) (∞: no hit) and ``points_camera``
        (rows, cols, 3); the blur is that of the range of ``center_camera`` (3,), the middle of the board."""
        w = self.water
        hit = np.isfinite(ranges_m)
        # the grid's points and the board's middle in one evaluation of the lamps
        points = np.concatenate([points_camera.reshape(-1, 3), np.reshape(center_camera, (1, 3))])
        E_all = self.ambient + lamp_irradiance(self.lamps, w, points, normal_into_board)
        E = np.where(hit[..., None], E_all[:-1].reshape(points_camera.shape), 0.0)
        ranges_all = np.append(ranges_m.reshape(-1), np.linalg.norm(center_camera))
        t_all = w.transmission(ranges_all)
        forward_all = np.maximum(
            np.exp(-np.multiply.outer(ranges_all, w.forward_attenuation_per_m)) - t_all, 0.0
        )
        t, forward = t_all[:-1].reshape(E.shape), forward_all[:-1].reshape(E.shape)
        board = (
            self.lamp_backscatter.along(ranges_m)
            - self._open_water
            - self.veil * np.exp(-np.multiply.outer(ranges_m, w.beta_backscatter_per_m))
        )
        # the blur of each output channel: the bands' σ weighted by their forward-scattered light there
        sigma_bands = self.focal_px * w.forward_blur_rad * np.asarray(w.scattering_per_m) * ranges_all[-1]
        forward_center = self.weights * (E_all[-1] * forward_all[-1])
        total = forward_center.sum(axis=1)
        blur = np.divide(forward_center @ sigma_bands, total, out=np.zeros(len(total)), where=total > 0.0)
        return FormationMaps(
            self._background, self._channels(E * t), self._channels(E * forward), self._channels(board), blur
        )

    def _channels(self, bands: np.ndarray) -> np.ndarray:
        return (bands @ self.weights.T).astype(np.float32)

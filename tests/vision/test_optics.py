"""The underwater image model's terms: attenuation, backscatter, lamps, phase function, presets; and the
sensor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms.errors import ConfigError
from uvms.vision.optics import (
    WATER_PRESETS,
    Daylight,
    Lamp,
    LampBackscatter,
    Water,
    lamp_irradiance,
    water_preset,
)
from uvms.vision.sensor import Sensor, standard_normals


def test_the_presets_are_petzolds_waters_in_green():
    """G is Petzold's clear ocean, coastal and turbid harbour; the visibility anchor 4.6/c follows."""
    c = {
        name: WATER_PRESETS[name].beam_attenuation_per_m[1]
        for name in ("clear_ocean", "coastal", "turbid_harbor")
    }
    assert c == pytest.approx({"clear_ocean": 0.151, "coastal": 0.398, "turbid_harbor": 2.190})
    assert WATER_PRESETS["coastal"].visibility_m() == pytest.approx(4.6 / 0.398)
    assert WATER_PRESETS["none"].visibility_m() == math.inf
    # the colour casts: in clear water red goes first, in harbour water blue does
    clear, harbour = (
        WATER_PRESETS["clear_ocean"].beam_attenuation_per_m,
        WATER_PRESETS["turbid_harbor"].beam_attenuation_per_m,
    )
    assert clear[0] > clear[1] > clear[2] and harbour[2] > harbour[1] > harbour[0]


def test_preset_overrides_and_their_errors():
    w = water_preset("coastal", veil_fraction=0.2, direct_attenuation_per_m=(0.5, 0.4, 0.6))
    assert w.veil_fraction == 0.2 and w.beta_direct_per_m.tolist() == [0.5, 0.4, 0.6]
    np.testing.assert_allclose(w.beta_backscatter_per_m, w.beam_attenuation_per_m)
    with pytest.raises(ConfigError) as info:
        water_preset("murky")
    assert info.value.field == "water.preset" and "clear_ocean" in info.value.allowed
    with pytest.raises(ConfigError) as info:
        water_preset("coastal", turbidity=3.0)
    assert info.value.field == "water.turbidity"
    with pytest.raises(ConfigError) as info:
        Water((0.1, 0.1), (0.1, 0.1, 0.1), (0.1, 0.1, 0.1))
    assert info.value.field == "water.absorption_per_m"
    assert water_preset("coastal").scaled(2.0).beam_attenuation_per_m == pytest.approx(
        2.0 * WATER_PRESETS["coastal"].beam_attenuation_per_m
    )


def test_direct_signal_decays_as_exp_minus_beta_d_z():
    w = water_preset("coastal", direct_attenuation_per_m=(0.7, 0.5, 0.9))
    z = np.array([0.0, 1.0, 2.5, 10.0])
    np.testing.assert_allclose(w.transmission(z), np.exp(-np.outer(z, [0.7, 0.5, 0.9])), rtol=1e-15)
    assert np.all(w.transmission(np.inf) == 0.0)


def test_backscatter_saturates_to_the_veiling_light():
    """B∞ (1 − e^{−β_B z}): 0 at the camera, B∞ = μ (b/c) E_d at infinity, at the rate β_B ≠ β_D."""
    w = water_preset("coastal", backscatter_attenuation_per_m=(0.3, 0.25, 0.35))
    daylight = Daylight(depth_m=5.0)
    veil = w.veiling_light(daylight)
    E_d = np.exp(-np.array(w.diffuse_attenuation_per_m) * 5.0)
    np.testing.assert_allclose(veil, 0.3 * np.array(w.scattering_per_m) / w.beam_attenuation_per_m * E_d)
    np.testing.assert_allclose(w.backscatter(0.0, daylight), 0.0, atol=1e-18)
    np.testing.assert_allclose(w.backscatter(200.0, daylight), veil, rtol=1e-12)
    np.testing.assert_allclose(
        w.backscatter(2.0, daylight), veil * (1 - np.exp(-2.0 * np.array([0.3, 0.25, 0.35])))
    )
    assert np.all(WATER_PRESETS["none"].veiling_light(daylight) == 0.0)


def test_forward_scatter_is_between_the_two_attenuations():
    w = WATER_PRESETS["turbid_harbor"]
    z = np.linspace(0.0, 5.0, 11)
    fwd = w.forward_scatter(z)
    G = np.array(w.absorption_per_m) + 0.3 * np.array(w.scattering_per_m)
    np.testing.assert_allclose(fwd, np.exp(-np.outer(z, G)) - np.exp(-np.outer(z, w.beam_attenuation_per_m)))
    assert np.all(fwd >= 0.0) and fwd[0].tolist() == [0.0, 0.0, 0.0]


def test_lamp_inverse_square_and_attenuation_along_the_light_path():
    lamp = Lamp((0.1, 0.0, 0.0), (0.0, 0.0, 1.0), beam_exponent=6.0, intensity=(2.0, 1.0, 0.5))
    d = np.array([0.5, 1.0, 2.0, 4.0])
    on_axis = np.column_stack([np.full_like(d, 0.1), np.zeros_like(d), d])
    normal = np.array([0.0, 0.0, 1.0])  # a board facing the lamp
    E_air = lamp_irradiance([lamp], WATER_PRESETS["none"], on_axis, normal)
    np.testing.assert_allclose(E_air, np.outer(1.0 / d**2, [2.0, 1.0, 0.5]), rtol=1e-14)
    w = WATER_PRESETS["coastal"]
    E = lamp_irradiance([lamp], w, on_axis, normal)
    np.testing.assert_allclose(E, E_air * np.exp(-np.outer(d, w.beam_attenuation_per_m)), rtol=1e-14)
    # off the axis: cos^m θ, times the incidence cos θ_i on the board; nothing from behind the board
    off = np.array([[0.1 + 1.0, 0.0, 1.0]])
    cos = 1 / math.sqrt(2)
    np.testing.assert_allclose(
        lamp_irradiance([lamp], WATER_PRESETS["none"], off, normal),
        [[2.0 * cos**7 / 2.0, cos**7 / 2.0, 0.5 * cos**7 / 2.0]],
        rtol=1e-14,
    )
    assert lamp_irradiance([lamp], w, on_axis, -normal).max() == 0.0
    assert lamp.half_power_angle_deg == pytest.approx(math.degrees(math.acos(0.5 ** (1 / 6))))


def test_the_phase_function_integrates_to_one():
    w = WATER_PRESETS["coastal"]
    mu = np.linspace(-1.0, 1.0, 400001)
    p = w.phase_function(mu)
    integral = 2 * math.pi * np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(mu))
    assert integral == pytest.approx(1.0, rel=1e-4)
    assert w.phase_function(1.0) > 1000 * w.phase_function(-1.0)  # strongly forward (g = 0.924)


def test_lamp_backscatter_grows_with_range_and_saturates():
    rays = np.array([[[0.0, 0.0, 1.0], [0.3, 0.0, 1.0]]])
    lamps = [Lamp((0.3, 0.0, 0.0)), Lamp((-0.3, 0.0, 0.0))]
    table = LampBackscatter(lamps, WATER_PRESETS["coastal"], rays)
    z = [0.0, 0.3, 1.0, 3.0, 10.0, 50.0]
    B = np.array([table.along(np.full((1, 2), r))[0, 0] for r in z])
    assert B[0].tolist() == [0.0, 0.0, 0.0]
    assert np.all(np.diff(B, axis=0) >= 0.0)
    np.testing.assert_allclose(B[-1], table.total()[0, 0], rtol=1e-6)
    assert np.all(B[3] > 0.5 * B[-1])  # most of it comes from the first metres, where the beams are strong
    # doubling the lamps' intensity doubles it; no scattering, no backscatter
    twice = [Lamp((0.3, 0.0, 0.0), intensity=(0.06,) * 3), Lamp((-0.3, 0.0, 0.0), intensity=(0.06,) * 3)]
    brighter = LampBackscatter(twice, WATER_PRESETS["coastal"], rays)
    np.testing.assert_allclose(brighter.total(), 2.0 * table.total(), rtol=1e-6)
    assert np.all(LampBackscatter(lamps, WATER_PRESETS["none"], rays).total() == 0.0)


def test_sensor_noise_is_poisson_gaussian():
    """At gain g the variance of the signal is g s/N_fw + (g σ_r/N_fw)² (full-scale units), plus the 8-bit
    quantization's 1/12 DN²."""
    sensor = Sensor(
        auto_exposure=False,
        exposure=1 / 400,
        gain=4.0,
        full_well_e=1000.0,
        read_noise_e=10.0,
        sensitivity_e=1e5,
    )
    assert sensor.exposure_for(np.zeros((2, 2), np.float32)).scale == pytest.approx(1.0)  # s = L
    rng = np.random.default_rng(3)
    for s in (0.2, 0.4, 0.7):
        image = sensor.capture(np.full((200, 300), s, np.float32), rng).astype(float)
        expected = 255.0**2 * (4.0 * s / 1000.0 + (4.0 * 10.0 / 1000.0) ** 2) + 1.0 / 12.0
        assert image.mean() == pytest.approx(255 * s, abs=0.25)  # 5 standard errors
        assert image.var() == pytest.approx(expected, rel=0.05)
    z = standard_normals(rng, (1000, 1000))
    assert z.dtype == np.float32 and abs(z.mean()) < 3e-3 and z.std() == pytest.approx(1.0, abs=2e-3)


def test_auto_exposure_meters_the_mean_protects_highlights_and_gains_in_the_dark():
    sensor = Sensor(noise=False)  # S = 5e6 e⁻, N_fw = 1e4 e⁻: unity gain and full exposure give k = 500
    flat = np.full((100, 100), 0.01, np.float32)
    x = sensor.exposure_for(flat)
    assert x.scale == pytest.approx(40.0) and x.gain == 1.0 and x.fraction == pytest.approx(0.08)
    spot = flat.copy()
    spot[40:60, 40:60] = 1.0
    assert sensor.exposure_for(spot).scale == pytest.approx(0.9)  # the white spot would saturate at 40
    assert sensor.capture(spot, None).max() == round(0.9 * 255)
    dark = sensor.exposure_for(np.full((10, 10), 1e-6, np.float32))
    assert (dark.fraction, dark.gain) == (1.0, 16.0) and dark.scale == pytest.approx(8000.0)
    with pytest.raises(ValueError, match="Generator"):
        Sensor().capture(flat, None)
    with pytest.raises(ConfigError) as info:
        Sensor(color="bgr")
    assert info.value.field == "camera.color"
    with pytest.raises(ConfigError) as info:
        Sensor(gain=0.5)
    assert info.value.field == "camera.gain"


def test_the_coefficients_validate_as_config():
    """Water, Lamp, Daylight and Sensor are plain dataclasses: pydantic validates them from config tables, and
    their own checks come through as validation errors naming the field."""
    pydantic = pytest.importorskip("pydantic")
    table = {
        "absorption_per_m": [0.2, 0.1, 0.1],
        "scattering_per_m": [0.1] * 3,
        "diffuse_attenuation_per_m": [0.1] * 3,
    }
    water = pydantic.TypeAdapter(Water).validate_python(table | {"veil_fraction": 0.2})
    assert water.absorption_per_m == (0.2, 0.1, 0.1) and water.veil_fraction == 0.2
    lamp = pydantic.TypeAdapter(Lamp).validate_python(
        {"position_camera_m": [0.2, 0, 0], "direction_camera": [0, 0, 2]}
    )
    assert lamp.direction_camera == (0.0, 0.0, 1.0)
    assert pydantic.TypeAdapter(Sensor).validate_python({"color": "rgb"}).color == "rgb"
    with pytest.raises(pydantic.ValidationError, match="water.absorption_per_m"):
        pydantic.TypeAdapter(Water).validate_python(table | {"absorption_per_m": [0.2, 0.1, -1.0]})

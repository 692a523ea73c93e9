"""IBVS law (Eq. (22) of the paper, docs/controller.md §8) on a free-flying camera, and the filtered derivative."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from uvms.errors import ConfigError
from uvms.spatial import rotation_about_axis, rotation_log, skew, transform
from uvms.vision import (
    IBVS,
    DockingStation,
    FilteredDerivative,
    PinholeCamera,
    interaction_matrix,
    interaction_matrix_for_mode,
)

DT_S = 0.01
STANDOFF_M = 0.5


def twist_hat(nu: np.ndarray) -> np.ndarray:
    H = np.zeros((4, 4))
    H[:3, :3] = skew(nu[3:6])
    H[:3, 3] = nu[0:3]
    return H


def displaced(T: np.ndarray, offset_camera_m, axis, angle_deg: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    R = rotation_about_axis(axis, math.radians(angle_deg))
    return T @ transform(R, np.asarray(offset_camera_m, float))


def fly(ibvs: IBVS, station: DockingStation, T0: np.ndarray, duration_s: float):
    """Free-flying camera: T ← T·exp(ν_c dt) with ν_c the commanded twist in the camera frame."""
    camera = PinholeCamera()
    p_star = station.desired_features(camera, STANDOFF_M)
    Z_star = station.desired_depths_m(STANDOFF_M)
    markers = station.markers_world()
    T = T0.copy()
    twists, errors, features = [], [], []
    for k in range(round(duration_s / DT_S)):
        obs = camera.observe(T, markers, t=k * DT_S)  # raises if a marker leaves the image
        nu = ibvs.velocity(obs.features, p_star, obs.depth_m, Z_star)
        twists.append(nu)
        features.append((obs.features, obs.depth_m))
        errors.append(np.linalg.norm(p_star - obs.features))
        T = T @ expm(DT_S * twist_hat(nu))
    final_error = np.linalg.norm(p_star - camera.observe(T, markers).features)
    return T, np.array(twists), np.array(errors), final_error, features, (p_star, Z_star)


@pytest.fixture(scope="module")
def station() -> DockingStation:
    return DockingStation.facing([5.0, 2.0, 10.0], 0.7)


@pytest.mark.parametrize("depth", ["true", "desired", "mean"])
def test_free_flying_camera_converges_to_the_docked_pose(station, depth):
    T_docked = station.docked_camera_pose(STANDOFF_M)
    T0 = displaced(T_docked, [0.08, -0.06, -0.35], [0.3, -0.5, 0.8], 12.0)
    ibvs = IBVS(gain=1.0, max_linear_m_s=None, max_angular_rad_s=None, depth=depth)
    T, _, errors, final_error, _, _ = fly(ibvs, station, T0, 15.0)
    assert errors[0] > 0.1
    assert final_error < 1e-4
    assert np.linalg.norm(T[:3, 3] - T_docked[:3, 3]) < 1e-3
    angle_error_deg = math.degrees(np.linalg.norm(rotation_log(T_docked[:3, :3].T @ T[:3, :3])))
    assert angle_error_deg < 0.1


def test_caps_are_respected_and_keep_the_direction(station):
    T0 = displaced(station.docked_camera_pose(STANDOFF_M), [0.15, -0.1, -1.2], [0.2, 0.1, 1.0], 15.0)
    capped = IBVS(gain=1.0, max_linear_m_s=0.2, max_angular_rad_s=0.2)
    free = IBVS(gain=1.0, max_linear_m_s=None, max_angular_rad_s=None)
    _, twists, _, final_error, features, (p_star, Z_star) = fly(capped, station, T0, 20.0)
    v = np.linalg.norm(twists[:, :3], axis=1)
    w = np.linalg.norm(twists[:, 3:], axis=1)
    assert np.all(v <= 0.2 * (1 + 1e-12)) and np.all(w <= 0.2 * (1 + 1e-12))
    assert np.sum(np.isclose(v, 0.2, rtol=1e-9)) > 100  # the cap was active for a while
    for nu, (p, Z) in zip(twists[::50], features[::50], strict=True):
        nu_free = free.velocity(p, p_star, Z, Z_star)
        scale = np.linalg.norm(nu) / np.linalg.norm(nu_free)
        assert scale <= 1.0 + 1e-12
        np.testing.assert_allclose(nu, scale * nu_free, rtol=0, atol=1e-12)
    assert final_error < 1e-4


@pytest.mark.parametrize("rotation_deg, offset_m", [(40.0, [0.0, 0.0, 0.0]), (2.0, [0.1, 0.05, -0.8])])
def test_caps_on_one_twist(station, rotation_deg, offset_m):
    # a rotation about the optical axis makes the angular cap bind, a translation the linear one
    camera = PinholeCamera()
    T = displaced(station.docked_camera_pose(STANDOFF_M), offset_m, [0.0, 0.0, 1.0], rotation_deg)
    obs = camera.observe(T, station.markers_world())
    p_star, Z_star = station.desired_features(camera, STANDOFF_M), station.desired_depths_m(STANDOFF_M)
    nu_free = IBVS(gain=1.0, max_linear_m_s=None, max_angular_rad_s=None).velocity(
        obs.features, p_star, obs.depth_m, Z_star
    )
    capped = IBVS(gain=1.0, max_linear_m_s=0.2, max_angular_rad_s=0.2)
    nu = capped.velocity(obs.features, p_star, obs.depth_m, Z_star)
    v_free, w_free = np.linalg.norm(nu_free[:3]), np.linalg.norm(nu_free[3:])
    expected_scale = min(1.0, 0.2 / v_free, 0.2 / w_free)
    assert expected_scale < 0.5
    np.testing.assert_allclose(nu, expected_scale * nu_free, rtol=1e-12, atol=1e-15)
    assert max(np.linalg.norm(nu[:3]), np.linalg.norm(nu[3:])) == pytest.approx(0.2, rel=1e-12)
    assert np.linalg.norm(nu[:3]) <= 0.2 * (1 + 1e-12) and np.linalg.norm(nu[3:]) <= 0.2 * (1 + 1e-12)
    binding = "angular" if 0.2 / w_free < 0.2 / v_free else "linear"
    assert binding == ("angular" if rotation_deg > 10 else "linear")


def test_sign_convention_error_is_desired_minus_actual():
    # for an error in the range of E, E ν_c = λ (p* − p): the features move towards the goal at rate λ
    rng = np.random.default_rng(4)
    p = rng.uniform(-0.3, 0.3, 8)
    Z = rng.uniform(0.5, 1.5, 4)
    E = interaction_matrix(p, Z)
    delta = 1e-3 * rng.normal(size=6)
    p_star = p + E @ delta
    nu = IBVS(gain=0.4, max_linear_m_s=None, max_angular_rad_s=None).velocity(p, p_star, Z, Z)
    np.testing.assert_allclose(nu, 0.4 * delta, rtol=1e-9)
    np.testing.assert_allclose(E @ nu, 0.4 * (p_star - p), rtol=1e-9)
    np.testing.assert_array_equal(IBVS().velocity(p, p, Z, Z), np.zeros(6))


@pytest.mark.parametrize("depth", ["true", "desired", "mean"])
def test_velocity_is_the_pseudo_inverse_solution(depth):
    rng = np.random.default_rng(12)
    ibvs = IBVS(gain=0.7, max_linear_m_s=None, max_angular_rad_s=None, depth=depth)
    for _ in range(10):
        p, p_star = rng.uniform(-0.4, 0.4, 8), rng.uniform(-0.4, 0.4, 8)
        Z, Z_star = rng.uniform(0.4, 3.0, 4), rng.uniform(0.4, 3.0, 4)
        E = interaction_matrix_for_mode(depth, p, Z, p_star, Z_star)
        expected = 0.7 * np.linalg.pinv(E) @ (p_star - p)
        np.testing.assert_allclose(ibvs.velocity(p, p_star, Z, Z_star), expected, rtol=1e-9, atol=1e-13)


def test_rank_deficient_interaction_matrix_gives_the_minimum_norm_twist():
    # four coincident image points: E has rank 2, E⁺ e is the minimum-norm least-squares solution
    p = np.tile([0.1, -0.05], 4)
    Z = np.full(4, 1.2)
    p_star = p + np.array([0.01, 0.02, -0.01, 0.0, 0.03, 0.01, 0.0, -0.02])
    E = interaction_matrix(p, Z)
    assert np.linalg.matrix_rank(E) == 2
    nu = IBVS(gain=0.5, max_linear_m_s=None, max_angular_rad_s=None).velocity(p, p_star, Z, Z)
    np.testing.assert_allclose(nu, 0.5 * np.linalg.pinv(E) @ (p_star - p), rtol=1e-9, atol=1e-14)


def test_adaptive_gain():
    ibvs = IBVS(adaptive=(0.5, 0.1, 2.0), max_linear_m_s=None, max_angular_rad_s=None)
    assert ibvs.gain_at(0.0) == pytest.approx(0.5)
    assert ibvs.gain_at(1e3) == pytest.approx(0.1)
    h = 1e-6
    assert (ibvs.gain_at(h) - ibvs.gain_at(0.0)) / h == pytest.approx(-2.0, rel=1e-4)
    rng = np.random.default_rng(8)
    p, p_star = rng.uniform(-0.3, 0.3, 8), rng.uniform(-0.3, 0.3, 8)
    Z = rng.uniform(0.5, 1.5, 4)
    lam = ibvs.gain_at(np.max(np.abs(p_star - p)))
    constant = IBVS(gain=lam, max_linear_m_s=None, max_angular_rad_s=None)
    np.testing.assert_allclose(ibvs.velocity(p, p_star, Z, Z), constant.velocity(p, p_star, Z, Z), rtol=1e-12)


def test_invalid_configuration():
    with pytest.raises(ConfigError) as info:
        IBVS(depth="pnp")
    assert info.value.field == "vision.depth"
    with pytest.raises(ConfigError) as info:
        IBVS(gain=-1.0)
    assert info.value.field == "vision.gain"
    with pytest.raises(ConfigError) as info:
        IBVS(adaptive=(0.1, 0.5, 1.0))
    assert info.value.field == "vision.adaptive"


# -- filtered derivative -------------------------------------------------------------------------------------


def test_derivative_of_a_ramp_is_the_exact_first_order_response():
    rng = np.random.default_rng(2)
    tau_s = 0.1
    slope = np.array([0.3, -1.2, 2.0])
    offset = np.array([1.0, 2.0, -3.0])
    f = FilteredDerivative(tau_s)
    t = 0.7 + np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.02, 300)])  # varying period
    outputs = np.array([f.update(tk, offset + slope * tk) for tk in t])
    np.testing.assert_array_equal(outputs[0], np.zeros(3))
    expected = slope * (1.0 - np.exp(-(t - t[0]) / tau_s))[:, None]  # exact for any step sequence
    np.testing.assert_allclose(outputs, expected, rtol=0, atol=1e-12)
    assert t[-1] - t[0] > 2.0
    np.testing.assert_allclose(outputs[-1], slope, rtol=1e-7)


def test_reset():
    f = FilteredDerivative(0.05)
    for k in range(100):
        f.update(0.01 * k, np.array([2.0 * 0.01 * k]))
    assert f.value[0] == pytest.approx(2.0, rel=1e-6)
    f.reset()
    assert f.value is None
    # after the reset the first update only stores the sample: a jump in the signal gives no spike
    np.testing.assert_array_equal(f.update(1.0, np.array([100.0])), [0.0])
    np.testing.assert_array_equal(f.update(1.01, np.array([100.0])), [0.0])
    # the same time again returns the estimate unchanged; time going backwards is an error
    np.testing.assert_array_equal(f.update(1.01, np.array([200.0])), [0.0])
    with pytest.raises(ValueError, match="backwards"):
        f.update(1.0, np.array([100.0]))


def test_derivative_of_sine_is_a_lagging_cosine():
    tau_s, h, omega = 0.1, 0.01, 1.0
    f = FilteredDerivative(tau_s)
    t = h * np.arange(1001)
    y = np.array([f.update(tk, np.array([math.sin(omega * tk)]))[0] for tk in t])
    steady = t > 1.5
    # exact steady state of the discrete system: backward difference, then y_k = a y_(k-1) + (1 − a) d_k
    a = math.exp(-h / tau_s)
    z_inv = np.exp(-1j * omega * h)
    H = (1 - z_inv) / h * (1 - a) / (1 - a * z_inv)
    exact = np.abs(H) * np.sin(omega * t[steady] + np.angle(H))
    np.testing.assert_allclose(y[steady], exact, rtol=0, atol=1e-6)
    # close to the continuous low-pass: cos(t − atan(τω)) / sqrt(1 + (τω)²), about 0.1 rad behind cos(t)
    lagged = np.cos(omega * t - math.atan(tau_s * omega)) / math.hypot(1.0, tau_s * omega)
    assert np.max(np.abs(y[steady] - lagged[steady])) < 5e-3
    assert np.max(np.abs(y[steady] - np.cos(omega * t[steady]))) > 0.05

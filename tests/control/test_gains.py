"""The gains of uvms.control.gains. The mapping between the three controllers: at the nominal configuration the OSF has
the compliance controller's natural frequency and damping ratio on every task axis, and TPIK's cascade its
slower pole; the velocity loop is uniform."""

from __future__ import annotations

import numpy as np
import pytest

from uvms.control import CameraTask, JointTask, Level, SphereDistanceTask
from uvms.control.gains import (
    AxisDynamics,
    map_gains,
    nominal_dynamics,
    osf_levels,
    shaped_gains,
    tpik_axis_gains,
)
from uvms.control.setbased import SetBasedTask


def nominal(model):
    q = model.neutral_configuration()
    q[0:3] = [0.5, -0.3, 0.4]
    q[7:] = np.radians([45, 0, 45, 0, 45, 0, 45, 0])
    levels = [Level(CameraTask(), 0.0, np.array([300.0] * 3 + [60.0] * 3)), Level(JointTask(), 20.0, 15.0)]
    obstacle = SetBasedTask(SphereDistanceTask(center_m=(-1.2, -0.55, 0.25)), lower=0.5, stiffness=60.0,
                            damping=150.0)
    return q, levels, [obstacle]


def test_the_osf_gets_the_compliance_natural_frequency_and_damping_ratio(aiauv):
    q, levels, sets = nominal(aiauv)
    mapped = map_gains(aiauv, q, levels, sets)
    axes, _, _ = nominal_dynamics(aiauv, q, levels)
    for ax, lv, inertia, damping in zip(axes, osf_levels(levels, mapped), mapped.osf_inertias, mapped.osf_dampings):
        # OSF closed loop Λ_d ẍ̃ + D_osf ẋ̃ + K x̃ = 0 (δ cancelled) against Λ ẍ̃ + (D + δ) ẋ̃ + K x̃ = 0
        shaped = AxisDynamics(ax.name, inertia, np.zeros_like(inertia), ax.stiffness, damping)
        np.testing.assert_allclose(shaped.natural_frequency, ax.natural_frequency, rtol=1e-12)
        np.testing.assert_allclose(shaped.damping_ratio, ax.damping_ratio, rtol=1e-12)
        assert np.all(lv.inertia == inertia) and np.all(inertia > 0.0)
    assert len(mapped.osf_set_inertias) == 1 and mapped.osf_set_inertias[0] > 0.0


@pytest.mark.parametrize("stiffness, damping", [(0.0, 300.0), (100.0, 400.0), (1000.0, 400.0), (20.0, 15.0)])
def test_the_tpik_cascade_matches_the_slower_pole(stiffness, damping):
    ax = AxisDynamics("x", np.array([47.0]), np.array([3.6]), np.array([stiffness]), np.array([damping]))
    g, b = (float(x[0]) for x in tpik_axis_gains(ax))
    lam, d = 47.0, damping + 3.6
    roots = np.roots([lam, d, stiffness])
    if np.all(np.isreal(roots)):  # (s + b)(s + g) = s² + (d/Λ)s + K/Λ
        assert b + g == pytest.approx(d / lam, rel=1e-12) and b * g == pytest.approx(stiffness / lam, rel=1e-12,
                                                                                     abs=1e-15)
        assert g <= b
    else:  # the same natural frequency, critically damped
        assert g == b == pytest.approx(np.sqrt(stiffness / lam), rel=1e-12)


def test_the_velocity_loop_is_the_slowest_top_axis(aiauv):
    q, levels, sets = nominal(aiauv)
    mapped = map_gains(aiauv, q, levels, sets)
    top = mapped.velocity_bandwidths[:6]
    assert mapped.velocity_gain == pytest.approx(top.min())
    assert mapped.velocity_gain >= max(float(np.max(g)) for g in mapped.tpik_gains)
    assert np.all(mapped.tpik_gains[0] == 0.0)  # the velocity-mode camera task (K = 0): no CLIK gain


def test_inertia_shaped_gains_give_every_direction_one_frequency_and_damping_ratio():
    """K = ω²Λ, D = 2ζωΛ: Λ⁻¹K = ω²I and Λ⁻¹D = 2ζωI, however far Λ is from diagonal."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6))
    lam = A @ A.T + np.diag([1e-4, 1e-2, 0.1, 1.0, 5.0, 25.0])  # a light wrist on a heavy vehicle
    K, D = shaped_gains(lam, 4.0, 0.8)
    np.testing.assert_allclose(np.linalg.solve(lam, K), 16.0 * np.eye(6), atol=1e-9)
    np.testing.assert_allclose(np.linalg.solve(lam, D), 6.4 * np.eye(6), atol=1e-9)


def test_a_shaped_gain_keeps_the_stiffness_of_its_own_along_one_axis():
    """Along e: K e = K_e e (a push's force law K_e δ), D e = 2ζ√(K_e eᵀΛe) e; across e: ω²Λ projected."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(6, 6))
    lam = A @ A.T + 0.1 * np.eye(6)
    e = np.zeros(6)
    e[2] = 1.0
    K, D = shaped_gains(lam, 3.0, 1.0, axis=e, axis_stiffness=250.0)
    np.testing.assert_allclose(K @ e, 250.0 * e, atol=1e-12)
    np.testing.assert_allclose(D @ e, 2.0 * np.sqrt(250.0 * lam[2, 2]) * e, atol=1e-12)
    P = np.eye(6) - np.outer(e, e)
    np.testing.assert_allclose(P @ K @ P, 9.0 * P @ lam @ P, atol=1e-12)
    for G in (K, D):
        np.testing.assert_allclose(G, G.T, atol=1e-12)
        assert np.linalg.eigvalsh(G).min() > 0.0

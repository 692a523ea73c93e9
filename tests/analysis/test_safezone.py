"""The safe-zone bound d_min of the obstacle task (the paper's Section V-C, eq. 25; docs/controller.md §13, item 7).

* ``penetration_depth``: the closed-form deepest excursion of Λẍ + cẋ + Kx = 0, x(0) = 0, ẋ(0) = −v, against a
  numerical integration (under-, critically and over-damped), and its monotonicity.
* ``obstacle_task_dynamics``: Λ_obs = 1/(J M⁻¹ Jᵀ) and μ_obs + δ_obs = Z(C + D)Z − Λ J̇Z of the top-level task.
* ``estimate_d_min``: d_min > d_r and its reported parts add up.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from helpers import base_rotation, fd_along, random_state
from uvms import dynamics as dyn
from uvms.analysis.safezone import obstacle_task_dynamics, penetration_depth
from uvms.scenarios.docking import d_min_estimate as estimate_d_min
from uvms.control import SphereDistanceTask
from uvms.scenarios.config import load_scenario


def integrated_depth(lam: float, damping: float, stiffness: float, speed: float, t_end: float = 400.0) -> float:
    """−min x(t) of Λẍ + cẋ + Kx = 0, x(0) = 0, ẋ(0) = −speed, by DOP853 up to the first ẋ = 0 (the deepest
    point when c ≥ 0: later extrema of a damped system are smaller)."""

    def rhs(t, y):
        return [y[1], -(damping * y[1] + stiffness * y[0]) / lam]

    def turning(t, y):
        return y[1]

    turning.terminal = True
    turning.direction = 1.0
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, -speed], method="DOP853", events=turning, rtol=1e-12, atol=1e-16)
    assert sol.status in (0, 1), sol.message
    if sol.t_events[0].size:
        return -float(sol.y_events[0][0][0])
    return -float(sol.y[0].min())


def _zeta(lam, c, K):
    return c / (2.0 * math.sqrt(K * lam))


# (Λ [kg], c [kg/s], K [N/m], v [m/s])
UNDER = [(20.0, 10.0, 60.0, 0.4), (9.8, 40.0, 60.0, 0.43), (53.8, 100.0, 60.0, 0.2), (1.0, 0.01, 1.0, 1.0)]
CRITICAL = [(4.0, 12.0, 9.0, 0.3), (1.0, 2.0, 1.0, 1.0), (16.0, 40.0, 25.0, 0.7)]  # c = 2√(KΛ) exactly
OVER = [(20.0, 300.0, 60.0, 0.4), (9.78, 145.0, 60.0, 0.432), (53.75, 163.8, 60.0, 0.432), (2.0, 1e4, 60.0, 0.1)]
NEAR_CRITICAL = [(20.0, 2.0 * math.sqrt(1200.0) * (1.0 + e), 60.0, 0.4) for e in (-1e-6, -1e-9, 1e-9, 1e-6)]


@pytest.mark.parametrize("lam, c, K, v", UNDER + CRITICAL + OVER + NEAR_CRITICAL)
def test_penetration_depth_matches_numerical_integration(lam, c, K, v):
    z = _zeta(lam, c, K)
    exact = integrated_depth(lam, c, K, v)
    got = penetration_depth(lam, c, K, v)
    assert got == pytest.approx(exact, rel=1e-6), f"ζ = {z:.9f}: closed form {got:.12g} vs integrated {exact:.12g}"


def test_the_damping_regimes_are_all_covered():
    assert all(_zeta(*case[:3]) < 1.0 for case in UNDER)
    assert all(_zeta(*case[:3]) == 1.0 for case in CRITICAL), "critical cases must hit ζ == 1 exactly"
    assert all(_zeta(*case[:3]) > 1.0 for case in OVER)


def test_penetration_depth_special_cases():
    assert penetration_depth(20.0, 100.0, 60.0, 0.0) == 0.0
    assert penetration_depth(20.0, 100.0, 60.0, -0.3) == 0.0  # moving away: no penetration
    # undamped: amplitude v/ω_n
    assert penetration_depth(10.0, 0.0, 60.0, 0.4) == pytest.approx(0.4 * math.sqrt(10.0 / 60.0), rel=1e-14)
    assert penetration_depth(10.0, 0.0, 60.0, 0.4) == pytest.approx(integrated_depth(10.0, 0.0, 60.0, 0.4, 1.0),
                                                                   rel=1e-6)
    assert penetration_depth(10.0, 0.0, 0.0, 0.4) == math.inf
    # no stiffness: a damped free slide, depth Λv/c
    assert penetration_depth(10.0, 50.0, 1e-12, 0.4) == pytest.approx(10.0 * 0.4 / 50.0, rel=1e-5)


def test_negative_damping_is_not_bounded():
    lam, c, K, v = 10.0, -1.0, 60.0, 0.4
    first_minimum = integrated_depth(lam, c, K, v)
    assert first_minimum > v * math.sqrt(lam / K)
    assert penetration_depth(lam, c, K, v) >= first_minimum


@pytest.mark.parametrize("c, K", [(10.0, 60.0), (69.3, 60.0), (150.0, 60.0), (400.0, 60.0), (150.0, 5.0)])
def test_penetration_depth_is_monotonic_in_speed_and_inertia(c, K):
    speeds = np.linspace(0.01, 1.0, 40)
    by_speed = np.array([penetration_depth(20.0, c, K, float(v)) for v in speeds])
    assert np.all(np.diff(by_speed) > 0.0)
    # linear system: the depth is proportional to the speed
    assert np.allclose(by_speed / speeds, by_speed[0] / speeds[0], rtol=1e-12)
    lams = np.geomspace(0.5, 500.0, 80)  # crosses ζ = 1 for every (c, K) above
    by_inertia = np.array([penetration_depth(float(lam), c, K, 0.4) for lam in lams])
    assert np.all(np.diff(by_inertia) > 0.0), f"not increasing in Λ: {by_inertia}"
    dampings = np.linspace(0.0, 500.0, 60)
    by_damping = np.array([penetration_depth(20.0, float(cc), K, 0.4) for cc in dampings])
    assert np.all(np.diff(by_damping) < 0.0), "more damping must not penetrate deeper"


# ------------------------------------------------------------------------------------------------------------
# obstacle_task_dynamics
# ------------------------------------------------------------------------------------------------------------
def test_obstacle_task_inertia_is_inverse_of_J_Minv_Jt(aiauv):
    rng = np.random.default_rng(8)
    for _ in range(6):
        q, zeta = random_state(aiauv, rng)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        lam, damp = obstacle_task_dynamics(aiauv, q, zeta, direction)
        # J independently: σ = ‖p_o − p_b‖ ⇒ J = [−n̂ᵀR_b, 0, 0] with n̂ = direction
        J = np.zeros(aiauv.nv)
        J[0:3] = -direction @ base_rotation(q)
        task = SphereDistanceTask(center_m=tuple(q[0:3] + direction * 1.0))
        assert np.allclose(task.jacobian(aiauv, q)[0], J, atol=1e-14)
        M, C, D, _ = dyn.dynamics_terms(aiauv, q, zeta)
        expected_lam = 1.0 / float(J @ np.linalg.solve(M, J))
        assert lam == pytest.approx(expected_lam, rel=1e-10)
        assert lam > 0.0
        # μ_11 + δ_11 = Zᵀ(C + D)Z − Λ J̇ Z with Z = M⁻¹JᵀΛ (docs/controller.md §3), J̇ by an independent difference
        Z = np.linalg.solve(M, J) * expected_lam
        Jdot = fd_along(lambda qs, task=task: task.jacobian(aiauv, qs)[0], q, zeta, h=1e-6)
        expected_damp = float(Z @ (C + D) @ Z - expected_lam * (Jdot @ Z))
        assert damp == pytest.approx(expected_damp, rel=1e-5, abs=1e-6 * expected_lam)


def test_obstacle_task_dynamics_at_rest_has_only_the_damping_of_D(aiauv):
    q, _ = random_state(aiauv, np.random.default_rng(2))
    zeta = np.zeros(aiauv.nv)
    lam, damp = obstacle_task_dynamics(aiauv, q, zeta, np.array([0.0, 1.0, 0.0]))
    M, _, D, _ = dyn.dynamics_terms(aiauv, q, zeta)
    J = np.zeros(aiauv.nv)
    J[0:3] = -np.array([0.0, 1.0, 0.0]) @ base_rotation(q)
    Z = np.linalg.solve(M, J) * lam
    assert damp == pytest.approx(float(Z @ D @ Z), rel=1e-10)
    assert damp > 0.0  # zᵀDz > 0


# ------------------------------------------------------------------------------------------------------------
# estimate_d_min
# ------------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def default_estimate():
    config = load_scenario()
    return config, estimate_d_min(config)


def test_estimate_d_min_exceeds_the_radius_and_its_parts_add_up(default_estimate):
    config, e = default_estimate
    assert e.radius_m == config.obstacle.radius_m
    assert e.d_min_m > e.radius_m
    assert 0.0 < e.lambda_min <= e.lambda_max
    assert e.damping_min <= e.damping_max
    assert e.stiffness == config.controller.obstacle_stiffness
    assert e.task_damping == config.controller.obstacle_damping
    assert e.penetration_m > 0.0 and e.activation_travel_m > 0.0 and e.margin_m == 0.05
    assert e.d_min_m == pytest.approx(e.radius_m + e.penetration_m + e.activation_travel_m + e.margin_m, rel=1e-14)
    assert e.activation_travel_m == pytest.approx(e.approach_speed_m_s / config.simulation.control_rate_hz)
    assert e.approach_speed_m_s >= config.ibvs.max_linear_m_s
    # the penetration is the worst corner of the reported bounds
    corners = [penetration_depth(lam, c + e.task_damping, e.stiffness, e.approach_speed_m_s)
               for lam in (e.lambda_min, e.lambda_max) for c in (e.damping_min, e.damping_max)]
    assert e.penetration_m == pytest.approx(max(corners), rel=1e-14)
    # and every interior combination penetrates less
    for lam in np.linspace(e.lambda_min, e.lambda_max, 7):
        for c in np.linspace(e.damping_min, e.damping_max, 7):
            assert penetration_depth(lam, c + e.task_damping, e.stiffness, e.approach_speed_m_s) <= (
                e.penetration_m * (1 + 1e-12))
    assert e.samples == 256
    text = e.report()
    assert f"{e.d_min_m:.3f}" in text and "d_min" in text


def test_estimate_d_min_responds_to_its_inputs(default_estimate):
    config, e = default_estimate
    bigger = estimate_d_min(load_scenario(overrides=["obstacle.radius_m=0.45"]))
    assert bigger.d_min_m - 0.45 == pytest.approx(e.d_min_m - e.radius_m, rel=1e-12)  # radius only shifts it
    soft = estimate_d_min(load_scenario(overrides=["controller.obstacle_stiffness=20.0",
                                                   "controller.obstacle_damping=40.0"]))
    assert soft.penetration_m > e.penetration_m
    margin = estimate_d_min(config, margin_m=0.2)
    assert margin.d_min_m == pytest.approx(e.d_min_m + 0.15, rel=1e-12)
    again = estimate_d_min(config)
    assert again == e, "the estimate must be deterministic for a fixed seed"


def test_penetration_depth_of_a_huge_damping_ratio_is_finite():
    """ζ ≈ 1e9: the slow root no longer cancels to zero (it gave ZeroDivisionError); the depth tends to
    speed/(c/Λ)·… → 0 as damping grows, and stays positive."""
    deep = penetration_depth(1.0, 1e9, 1.0, 0.2)
    assert 0.0 < deep < penetration_depth(1.0, 1e3, 1.0, 0.2)

"""d_min of eq. 25 at σ = d_min, for hull tasks, and the envelope check after a run (issue 14, item 2).

* The reproduction's estimate (the obstacle 1 m away, ±20°) is kept (to 1e-9 m: its last bits are LAPACK's); bounded at σ = d_min the same
  method gives a slightly larger d_min (the curvature term of J̇ grows like 1/σ), and the d_min found is the
  smallest σ (to the tolerance) whose bound does not exceed σ.
* The "energy" bound: for a scalar task at the top μ = Λ̇/2 does no work, so the penetration of
  Λ(t)σ̈ + (Λ̇/2 + c)σ̇ + Kx̃ = 0 is at most that of the constant inertia Λ_max at damping c, whatever Λ(t) does
  within [Λ_min, Λ_max] (checked by integrating random Λ(t)).
* Hull estimates are finite and their parts add up; the envelope check reads the run's largest excursions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms import load_vehicle
from uvms.analysis.safezone import FIXED_POINT_TOLERANCE_M, envelope_check, penetration_depth
from uvms.control.tasks.hull import HullDistanceTask
from uvms.model.shapes import PlacedShape, Sphere, seabed
from uvms.scenarios.config import load_scenario
from uvms.scenarios.docking import d_min_estimate
from uvms.scenarios.run import run_docking

AT_D_MIN = ["obstacle.d_min_fixed_point=true"]
HULL = ['obstacle.distance="hull"', 'obstacle.d_min_method="energy"', "obstacle.d_min_fixed_point=true",
        "obstacle.d_min_joint_spread_deg=90", "obstacle.d_min_attitude_deg=25", "controller.obstacle_stiffness=200",
        "controller.obstacle_damping=400"]


def test_the_reproductions_estimate_is_unchanged():
    """0.48114302394 m (the 0.481 m of docs/results.md). The estimate solves and inverts small matrices through LAPACK, whose
    kernels (chosen by processor) move its last bits: 3e-13 m between OpenBLAS's Zen, Sandybridge and Prescott
    kernels. 1e-9 m is far above that and far below any change of the method or the bounds (1e-4 m and more)."""
    assert d_min_estimate(load_scenario()).d_min_m == pytest.approx(0.4811430239452, abs=1e-9)


def test_at_sigma_d_min_the_base_estimate_is_slightly_larger_and_minimal():
    config = load_scenario(overrides=AT_D_MIN)
    at_1m, at_d_min = d_min_estimate(load_scenario()), d_min_estimate(config)
    assert at_d_min.evaluations > 1 and at_d_min.evaluated_at_m == at_d_min.d_min_m
    assert at_1m.d_min_m < at_d_min.d_min_m < at_1m.d_min_m + 0.03
    # the bound that the dynamics at σ = d_min ask for does not exceed d_min; just below, it does
    again = d_min_estimate(config, evaluated_at_m=at_d_min.d_min_m)
    assert again.d_min_m <= at_d_min.d_min_m + 0.1 * FIXED_POINT_TOLERANCE_M
    below = at_d_min.d_min_m - 2.0 * FIXED_POINT_TOLERANCE_M
    assert d_min_estimate(config, evaluated_at_m=below).d_min_m > below


def test_the_wider_envelope_gives_a_larger_d_min():
    narrow = d_min_estimate(load_scenario(overrides=AT_D_MIN))
    wide = d_min_estimate(load_scenario(overrides=AT_D_MIN + ["obstacle.d_min_joint_spread_deg=30"]))
    assert wide.joint_spread_deg == 30.0 and wide.d_min_m > narrow.d_min_m


@pytest.mark.parametrize("seed", range(6))
def test_energy_bound_holds_for_a_time_varying_inertia(seed):
    """Λ(t) σ̈ + (Λ̇/2 + c) σ̇ + K x = 0 from x = 0, ẋ = −v with Λ(t) jumping smoothly inside [Λ_lo, Λ_hi]: the
    deepest x is within penetration_depth(Λ_hi, c, K, v) (docs/controller.md §12)."""
    rng = np.random.default_rng(seed)
    lo, hi = 10.0, 130.0
    c, K, v = rng.uniform(100.0, 400.0), rng.uniform(50.0, 250.0), rng.uniform(0.1, 0.9)
    knots = rng.uniform(lo, hi, 40)
    times = np.linspace(0.0, 20.0, 40)

    def lam(t):  # a smooth random inertia in [lo, hi]
        return float(np.interp(t, times, knots))

    dt, x, xd, deepest = 1e-4, 0.0, -v, 0.0
    for k in range(int(20.0 / dt)):
        t = k * dt
        L = lam(t)
        L_dot = (lam(t + dt) - lam(t - dt)) / (2.0 * dt)
        xdd = -((0.5 * L_dot + c) * xd + K * x) / L
        xd += dt * xdd
        x += dt * xd
        deepest = max(deepest, -x)
    assert deepest <= penetration_depth(hi, c, K, v) * (1.0 + 1e-3)


@pytest.mark.parametrize("body", [PlacedShape("rock", Sphere(0.3), None, np.eye(3), (0.0, 0.0, 0.0)), seabed(2.0)],
                         ids=["sphere", "seabed"])
def test_hull_estimate_is_finite_and_its_parts_add_up(body):
    model = load_vehicle("aiauv")
    task = HullDistanceTask.of(model, body)
    e = d_min_estimate(load_scenario(overrides=HULL), model, task)
    assert e.task == "hull" and e.method == "energy" and e.radius_m == 0.0 and math.isfinite(e.d_min_m)
    bound = e.penetration_m + e.activation_travel_m + e.margin_m  # what the dynamics at σ = d_min ask for
    assert bound <= e.d_min_m + 0.1 * FIXED_POINT_TOLERANCE_M and e.d_min_m - bound < 2 * FIXED_POINT_TOLERANCE_M
    assert e.penetration_m == pytest.approx(penetration_depth(e.lambda_max, 400.0 + e.delta_min, 200.0,
                                                              e.approach_speed_m_s), rel=1e-12)
    assert 0.05 < e.d_min_m < 0.4
    assert e.evaluations > 1 and "hull" in e.report()


def test_the_default_run_reports_that_it_leaves_the_reproductions_envelope():
    """The default run reaches 22° from the C-shape when it gives up a joint, beyond the ±20° of its estimate."""
    result = run_docking(load_scenario(), None)
    s = result.summary
    assert s["d_min_envelope_ok"] is False
    joint, bound = s["d_min_envelope"]["joint_deviation_deg"]
    assert bound == 20.0 and 21.0 < joint < 24.0
    assert "joint_deviation_deg" in s["d_min_envelope"]["checked"]
    # the same run against a covering envelope: every quantity inside
    covering = d_min_estimate(load_scenario(overrides=AT_D_MIN + ["obstacle.d_min_joint_spread_deg=30",
                                                                  "obstacle.d_min_joint_rate_rad_s=0.2"]))
    check = envelope_check(covering, result.run.trajectory, result.run.scenario.theta_C,
                           {"obstacle": "obstacle_distance_rate_m_s"})
    assert check["ok"], check


def test_an_explicit_d_min_has_no_envelope_to_check():
    s = run_docking(load_scenario(overrides=["obstacle.d_min_m=0.6", "simulation.duration_s=2"]), None).summary
    assert s["d_min_envelope_ok"] is None

"""Docking in real water (issue #18): a current the controller's model does not know, pixel noise, and the paper
still reproduced.

* With the momentum observer on, the default scenario docks in a 0.2 m/s current from four headings (without
  it, the damping-only camera task stops short by an offset that grows with the current).
* With 0.5 px of pixel noise it docks: the criterion reads the features low-passed over 1 s (the raw error, which
  the noise keeps above the criterion, stays in the summary).
* ``docking-current.toml`` (0.3 m/s across the docking axis, observer, pixel noise) docks without the hull
  touching the obstacle.
* With the observer off (the default), the default run keeps its reference decisions and numbers
  (tests/sim/test_engine.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms.scenarios import load_scenario, packaged_path
from uvms.scenarios.run import simulate, summarize

STOP = "simulation.stop_when_docked=true"


def current(speed_m_s: float, heading_deg: float) -> str:
    a = math.radians(heading_deg)
    return f"vehicle.current_m_s=[{speed_m_s * math.cos(a):.6f}, {speed_m_s * math.sin(a):.6f}, 0.0]"


@pytest.mark.parametrize("heading_deg", [0, 90, 180, 270])
def test_with_the_observer_it_docks_in_a_0_2_m_s_current_from_four_headings(heading_deg):
    s = summarize(simulate(load_scenario(overrides=[current(0.2, heading_deg), "controller.disturbance_observer=true",
                                                    STOP])))
    assert s["status"] == "ok" and s["docked"], s
    assert s["final_feature_error"] < 1e-3 and s["final_position_error_m"] < 0.01
    assert not s["collision"] and s["saturated_fraction"] < 0.01


def test_without_the_observer_it_stops_short_in_a_current():
    s = summarize(simulate(load_scenario(overrides=[current(0.2, 0), "simulation.duration_s=45"])))
    assert s["status"] == "ok" and not s["docked"]
    assert s["final_feature_error"] > 1e-2  # the 4.6e-2 at 60 s


def test_with_pixel_noise_it_docks_on_the_filtered_features():
    run = simulate(load_scenario(overrides=["camera.pixel_noise_px=0.5"]))
    s = summarize(run)
    assert s["feature_filter_s"] == 1.0  # the default with pixel noise
    assert s["docked"] and s["final_feature_error_filtered"] < 0.5e-3
    assert s["final_feature_error"] > 1e-3  # the raw error, as the issue found it: noise keeps it above 1e-3
    traj = run.trajectory
    after = traj["t_s"] >= s["docking_time_s"]
    assert (traj["feature_error_filtered"][after] < 1e-3).all()
    # the filter is a first-order low-pass of the features; without it the same run does not dock
    raw = summarize(simulate(load_scenario(overrides=["camera.pixel_noise_px=0.5", "docking.feature_filter_s=0"])))
    assert not raw["docked"] and math.isnan(raw["final_feature_error_filtered"])


def test_the_docking_current_scenario_docks_with_its_hull_clear_of_the_obstacle():
    config = load_scenario(packaged_path("docking-current.toml"))
    assert config.vehicle.current_m_s == (0.0, 0.3, 0.0) and config.camera.pixel_noise_px == 0.5
    assert config.controller.disturbance_observer
    run = simulate(config)
    s = summarize(run)
    assert s["status"] == "ok" and s["docked"], s
    assert s["final_feature_error_filtered"] < 1e-3 and s["final_position_error_m"] < 0.01
    assert 0.0 < s["bodies"]["obstacle"]["min_hull_clearance_m"] < s["min_obstacle_distance_m"] - s["obstacle_radius_m"]
    # the estimate of the current's drag is logged; at rest at the dock it is steady
    traj = run.trajectory
    late = traj["t_s"] > 55.0
    assert np.ptp(traj["tau_ext_fy_N"][late]) < 0.1 * np.abs(traj["tau_ext_fy_N"][late]).mean()


def test_with_a_thruster_lag_the_delivered_force_serves_the_observer_better():
    """A 0.3 s thruster lag: the allocated force is not yet what the plant gets, and the difference shows in τ̂ as
    a transient; the lag model's output ("delivered") removes it and docks sooner."""
    base = [current(0.3, 90), "controller.disturbance_observer=true", "actuators.thruster_time_constant_s=0.3", STOP]
    allocated = summarize(simulate(load_scenario(overrides=base)))
    delivered = summarize(simulate(load_scenario(overrides=[*base, 'controller.observer_force="delivered"'])))
    assert delivered["docked"] and delivered["docking_time_s"] < allocated["docking_time_s"] - 5.0

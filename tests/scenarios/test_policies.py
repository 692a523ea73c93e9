"""The three activation policies on the fixed default docking scenario (45 s; docs/controller.md §6).

The paper reports that Algorithm 1 re-activates the obstacle task over and over while the state travels along the
cone border, and that the switching saturates the actuators (its Figs. 5-6). Here: "paper" chatters, "robust"
(look-ahead, hysteresis, dwell time) and "smooth" (robust + torque blend) switch at most a few times, and the smooth
policy never saturates. The runs are deterministic, but an activation count is a property of the whole run (it moves
with any change of the numerics that shifts one decision), so each count is a range, with the reason for it.
"""

from __future__ import annotations

import pytest

from uvms.scenarios.config import load_scenario
from uvms.scenarios.run import run_docking

DURATION_S = 45.0
POLICIES = ("paper", "robust", "smooth")
# (low, high, why) per policy; observed on the default scenario (45 s, d_min = 0.481 m): 312, 1, 1 (362, 2, 1 before
# the |s_k| swap test and the excluded-joint memory)
EXPECTED_ACTIVATIONS = {
    "paper": (100, 1000, "Algorithm 1 chatters along the cone border (the paper's Fig. 5): σ̇ > 0 releases the task "
                         "at once and the prior brings it back a few periods later, hundreds of times in one pass"),
    "robust": (1, 3, "one pass by the obstacle: the dwell time (0.5 s) and the release band (Δ_h/2 with an inward "
                     "prior) keep it in; a second activation at most if the base grazes the boundary again"),
    "smooth": (1, 3, "the robust decisions with the torque blended: the same one pass"),
}


@pytest.fixture(scope="module")
def summaries() -> dict:
    out = {}
    for policy in POLICIES:
        config = load_scenario(overrides=[f"simulation.duration_s={DURATION_S}", f'controller.activation="{policy}"'])
        out[policy] = run_docking(config, None).summary
    print("\npolicy  activations  saturated_fraction  min σ [m]  excluded-joint switches  docked")
    for policy, s in out.items():
        print(f"{policy:7} {s['obstacle_activations']:11d}  {s['saturated_fraction']:18.6f}  "
              f"{s['min_obstacle_distance_m']:9.4f}  {s['excluded_joint_switches']:23d}  {s['docked']}")
    return out


@pytest.mark.parametrize("policy", POLICIES)
def test_each_policy_completes_the_default_run_safely(summaries, policy):
    s = summaries[policy]
    assert s["status"] == "ok", s["reason"]
    assert s["activation_policy"] == policy
    assert s["sim_time_s"] == pytest.approx(DURATION_S)
    assert not s["collision"] and s["min_obstacle_distance_m"] >= s["obstacle_radius_m"]
    assert s["d_min_m"] > s["obstacle_radius_m"]
    assert s["docked"], f"{policy}: not docked (final feature error {s['final_feature_error']:.2e})"


def test_paper_policy_chatters(summaries):
    assert summaries["paper"]["obstacle_activations"] >= 50


@pytest.mark.parametrize("policy", ["robust", "smooth"])
def test_robust_and_smooth_policies_switch_only_a_few_times(summaries, policy):
    assert 1 <= summaries[policy]["obstacle_activations"] <= 3


@pytest.mark.parametrize("policy", POLICIES)
def test_activation_counts_are_in_their_ranges(summaries, policy):
    """The obstacle-task activations of each policy, within the range its behaviour explains."""
    low, high, why = EXPECTED_ACTIVATIONS[policy]
    count = summaries[policy]["obstacle_activations"]
    assert low <= count <= high, (f"{policy}: {count} activations, outside [{low}, {high}] ({why}); all: "
                                  f"{ {p: s['obstacle_activations'] for p, s in summaries.items()} }")


def test_smooth_policy_never_saturates(summaries):
    assert summaries["smooth"]["saturated_fraction"] == 0.0
    assert summaries["smooth"]["max_thrust_N"] <= 60.0 and summaries["smooth"]["max_joint_torque_Nm"] <= 20.0

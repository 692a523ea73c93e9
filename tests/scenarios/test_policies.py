"""The three activation policies on the fixed default docking scenario (45 s; CONTROLLER.md §7 (i)-(iii)).

The paper reports that Algorithm 1 re-activates the obstacle task over and over while the state travels along the
cone border, and that the switching saturates the actuators (its Figs. 5-6). Here: "paper" chatters, "robust"
(look-ahead, hysteresis, dwell time) and "smooth" (robust + torque blend) switch at most a few times, and the smooth
policy never saturates. The runs are deterministic, so the observed counts are pinned exactly.
"""

from __future__ import annotations

import pytest

from uvms.scenarios.config import load_scenario
from uvms.scenarios.run import run_docking

DURATION_S = 45.0
POLICIES = ("paper", "robust", "smooth")
# observed on the default scenario (45 s, d_min from estimate_d_min = 0.481 m) at commit 6fff8a1; a change of the
# controller numerics or of the joint swap can move them (they were 362/2/1 before the |s_k| swap test and the
# excluded-joint memory): re-pin after checking that "paper" still chatters and the others still do not.
EXPECTED_ACTIVATIONS = {"paper": 312, "robust": 1, "smooth": 1}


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
def test_activation_counts_are_pinned(summaries, policy):
    """Deterministic runs: the exact numbers of obstacle-task activations."""
    assert summaries[policy]["obstacle_activations"] == EXPECTED_ACTIVATIONS[policy], (
        {p: s["obstacle_activations"] for p, s in summaries.items()})


def test_smooth_policy_never_saturates(summaries):
    assert summaries["smooth"]["saturated_fraction"] == 0.0
    assert summaries["smooth"]["max_thrust_N"] <= 60.0 and summaries["smooth"]["max_joint_torque_Nm"] <= 20.0

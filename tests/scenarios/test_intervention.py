"""The intervention scenario: a BlueROV2 Heavy with an Alpha 5 in a current brings its jaw to a handle and pushes on
it with the compliance of its pose task.

What it must show: the force law F = K_c δ (± 5 %) at three stiffnesses; the joint limits never crossed, also in a
placement (a sloped panel) where the elbow must reach its limit and the limit task holds it; the parts it adds (the
s_k test with joints outside the joint task, the turning pose ramp) on their own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms.errors import ConfigError
from uvms.scenarios import build, load_scenario, packaged_path, simulate, summarize
from uvms.scenarios.intervention import InterventionScenario
from uvms.sim.mission import PoseRamp
from uvms.spatial import rotation_log


def intervention(*overrides: str):
    return load_scenario(packaged_path("intervention.toml"), list(overrides))


@pytest.fixture(scope="module")
def default_run():
    run = simulate(intervention())
    return run, summarize(run)


def test_the_default_run_holds_station_reaches_the_handle_and_pushes(default_run):
    run, s = default_run
    assert isinstance(run.scenario, InterventionScenario)
    assert s["status"] == "ok" and s["pushed"] is True, s["reason"]
    assert s["reason"].startswith("pushed: 10 N")
    assert s["push_force_reference_N"] == pytest.approx(10.0)
    assert abs(s["push_force_N"] - 10.0) <= 0.05 * 10.0
    assert 0.0 < s["push_start_s"] < s["push_time_s"]
    # the jaw touched the handle and nothing else touched anything
    assert s["collision"] is False
    assert s["bodies"]["handle"]["max_contact_force_N"] > 5.0 and s["bodies"]["panel"]["max_contact_force_N"] == 0.0
    # the current acts (the plant has it; the controller's model does not) and the thrusters hold against it
    assert s["max_thrust_N"] > 1.0 and s["saturated_fraction"] == 0.0
    assert s["min_joint_limit_margin_rad"] > math.radians(10.0)  # far from every limit: no limit task entered
    assert s["limit_activations"] == 0
    # the vehicle kept level (its roll and pitch task)
    traj = run.trajectory
    assert np.abs(traj["base_roll_rad"]).max() < math.radians(3.0)
    assert np.abs(traj["base_pitch_rad"]).max() < math.radians(3.0)


@pytest.mark.parametrize("stiffness", [100.0, 200.0, 400.0])
def test_the_force_law_holds_at_three_stiffnesses(stiffness):
    """F = K_c δ within 5 % over the hold, for K_c = 100, 200, 400 N/m and δ = 5 cm."""
    s = summarize(simulate(intervention(f"push.stiffness_N_m={stiffness}")))
    target = stiffness * 0.05
    assert s["pushed"] is True, s["reason"]
    assert s["push_force_reference_N"] == pytest.approx(target)
    assert abs(s["push_force_N"] - target) <= 0.05 * target
    assert s["push_force_error"] < 0.05


def test_near_a_limit_the_limit_task_holds_the_elbow_and_the_push_still_succeeds():
    """A panel sloped 40° up: the tool's pitch takes the elbow (joint 3) past θ_max − margin, its limit task
    enters (the posture gives up the shoulder), and the joint never crosses θ_max, under the contact's torque too."""
    run = simulate(intervention("handle.pitch_deg=40"))
    s = summarize(run)
    assert s["pushed"] is True, s["reason"]
    assert s["limit_activations_per_joint"][2] > 0
    assert s["min_joint_limit_margin_rad"] > 0.0
    traj = run.trajectory
    theta_max = run.scenario.limits[2][1]
    assert traj["theta_3_rad"].max() < theta_max
    # while the elbow's limit task is active, the posture gave up the shoulder (joint 2, 1-based in the log)
    active = traj["limit_3_task_active"] > 0.0
    assert set(np.unique(traj["excluded_joint"][active])) <= {2.0}
    assert traj["limit_3_angle_rad"].max() < theta_max  # (a joint-limit task logs its angle)


def test_the_s_k_test_counts_the_joints_outside_the_posture():
    """With the elbow's limit task on top, giving up the base's yaw joint leaves the posture holding the shoulder,
    and the tool's orientation then has two parallel vertical axes (the vehicle's yaw, the arm's base): a singular
    hierarchy. The plan gives up the shoulder."""
    scenario = build(intervention("handle.pitch_deg=40"))
    controller = scenario.controller
    q = scenario.q0.copy()
    q[7 + 2] = scenario.set_tasks[2].upper + 0.01  # beyond the elbow's safe set...
    zeta = np.zeros(scenario.plant.nv)
    zeta[6 + 2] = 0.5  # ...and leaving it
    sim = scenario.simulation()
    refs = sim.mission.references_at(0.0)
    out = controller.compute(0.0, q, zeta, refs)
    assert "limit_3" in out.active
    assert out.excluded_joints == (1,)  # the shoulder (0-based)


def test_a_sloped_push_down_pushes_too():
    s = summarize(simulate(intervention("handle.pitch_deg=-30")))
    assert s["pushed"] is True, s["reason"]


@pytest.mark.parametrize("override, field", [
    ('vehicle.name="aiauv"', "vehicle.name"),
    ("controller.posture_joints=[1, 1]", "controller.posture_joints"),
    ('tool.frame="nowhere"', "tool.frame"),
    ("controller.limit_margin_deg=120", "controller.limit_margin_deg"),
    ("controller.posture_deg=[180, 60, 140]", "controller.posture_deg"),
])
def test_bad_input_names_its_field(override, field):
    with pytest.raises(ConfigError) as info:
        build(intervention(override))
    assert info.value.field == field


def test_a_turning_pose_ramp_moves_position_and_rotation_together():
    """The ramp's reference: the rotation goes from R0 to R1 about one axis in proportion to the distance, and its
    twist is the derivative of that pose in the moving frame."""
    c, s_ = math.cos(0.6), math.sin(0.6)
    R1 = np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]])
    T0 = np.eye(4)
    T0[:3, 3] = [1.0, 2.0, 3.0]
    direction = np.array([0.0, 0.6, 0.8])
    ramp = PoseRamp("tool", T0, direction, 0.1, 1.0, 0.5, R1=R1)
    start, end = ramp.reference(0.5), ramp.reference(10.0)
    np.testing.assert_allclose(start.position, T0, atol=1e-15)
    np.testing.assert_allclose(end.position[:3, :3], R1, atol=1e-12)
    np.testing.assert_allclose(end.position[:3, 3], T0[:3, 3] + 0.5 * direction, atol=1e-12)
    assert not start.velocity.any() and not end.velocity.any()  # at rest before and after the motion
    t, h = 3.0, 1e-6
    a, b, mid = ramp.reference(t - h), ramp.reference(t + h), ramp.reference(t)
    R = mid.position[:3, :3]
    v_fd = R.T @ (b.position[:3, 3] - a.position[:3, 3]) / (2 * h)
    w_fd = rotation_log(a.position[:3, :3].T @ b.position[:3, :3]) / (2 * h)
    np.testing.assert_allclose(mid.velocity[:3], v_fd, atol=1e-8)
    np.testing.assert_allclose(mid.velocity[3:], w_fd, atol=1e-8)
    assert np.linalg.norm(mid.velocity[3:]) == pytest.approx(0.6 / 0.5 * 0.1)

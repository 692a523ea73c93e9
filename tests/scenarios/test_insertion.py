"""Docking into the station (uvms.scenarios.insertion): the compliance measured in the seated hold, the peak force
against the gains, strict priority under contact, passivity of the hold, capture and its failure, and the two loops
agreeing. The runs start from the packaged docking-insertion scenario without its obstacle (the approach is the
paper's; the obstacle is not this file's subject)."""

from __future__ import annotations

import numpy as np
import pytest

from uvms import dynamics
from uvms.control import TaskReference
from uvms.control.tasks.camera import CameraTask
from uvms.geometry.contact import STATS_WIDTH, contact_pass, contact_workspace
from uvms.scenarios import build, load_scenario, packaged_path

BASE = ["obstacle.enabled=false"]
GAINS = {"stiff": (2000.0, 400.0), "nominal": (1000.0, 400.0), "soft": (500.0, 200.0)}


def run_insertion(*overrides, fast=True):
    config = load_scenario(packaged_path("docking-insertion.toml"), BASE + list(overrides))
    scenario = build(config)
    sim = scenario.simulation()
    run = sim.run_for(config.simulation.duration_s, fast=fast)
    return scenario, sim, run, scenario.summarize(run)


@pytest.fixture(scope="module")
def gains_runs():
    out = {}
    for name, (K, D) in GAINS.items():
        out[name] = run_insertion(f"insertion.axial_stiffness_N_m={K}", f"insertion.damping=[{D},{D},{D},60.0,60.0,60.0]")
    return out


def test_the_seated_push_is_the_axial_stiffness_times_the_preload(gains_runs):
    """|F − K_c δ| ≤ 5 % of K_c δ over the hold, for three K_c: the compliance of eq. 17 with no force sensing."""
    for name, (scenario, _, run, s) in gains_runs.items():
        K, delta = scenario.config.insertion.axial_stiffness_N_m, scenario.config.insertion.preload_m
        assert s["latched"], (name, s["insertion_failure"], s["reason"])
        assert abs(s["preload_force_N"] - K * delta) <= 0.05 * K * delta, (name, s["preload_force_N"], K * delta)
        assert not s["collision"]  # only the probe touched, and only the station


def test_the_peak_force_falls_with_the_gains(gains_runs):
    peaks = [gains_runs[name][3]["peak_contact_force_N"] for name in ("stiff", "nominal", "soft")]
    assert peaks[0] > peaks[1] > peaks[2] > 0.0


def state_columns(traj):
    cols = traj.columns
    qi = [cols.index(c) for c in ("base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz")] + \
        [cols.index(f"theta_{i + 1}_rad") for i in range(8)]
    zi = [cols.index(c) for c in ("base_u_m_s", "base_v_m_s", "base_w_m_s", "base_p_rad_s", "base_q_rad_s",
                                  "base_r_rad_s")] + [cols.index(f"theta_dot_{i + 1}_rad_s") for i in range(8)]
    return qi, zi


def test_strict_priority_holds_under_contact(gains_runs):
    """At the seated state (the probe pushing on the seat, τ_ext ≠ 0), another joint-task reference changes the
    controller's τ but no acceleration of the camera task: J_c M⁻¹(τ + τ_ext − h) + J̇_c ζ is the same."""
    scenario, sim, run, _ = gains_runs["nominal"]
    model, plant = scenario.control_model, sim.plant
    qi, zi = state_columns(run.trajectory)
    row = run.trajectory.last()
    q, zeta = row[qi], row[zi]
    tau_ext = np.zeros(model.nv)
    c = plant.contact
    body, _, ints, _ = plant.model.arrays
    contact_pass(body, ints, c.vehicle_rows, c.body_rows, c.material_rows, True, q, zeta, True,
                 contact_workspace(plant.model.n_bodies, model.nv), tau_ext,
                 np.empty((len(plant.body_names), STATS_WIDTH)))
    assert np.linalg.norm(tau_ext[:3]) > 10.0  # the seat pushes back
    mission = scenario.mission_used
    ctl = sim.controller
    J = dynamics.frame_jacobian(model, q, "camera")
    M = dynamics.mass_matrix(model, q)
    h = dynamics.nonlinear_effects(model, q, zeta)
    accelerations, torques = [], []
    for shift in (0.0, 0.3, -0.2):
        theta = mission.references["joints"].position + shift
        refs = {"joints": TaskReference(theta, np.zeros(8), np.zeros(8)), "camera": mission.ramp.reference(run.t_end_s)}
        tau = ctl.decide(run.t_end_s, q, zeta, refs).tau  # (a decision, not kept: the state stays)
        torques.append(tau)
        accelerations.append(J @ np.linalg.solve(M, tau + tau_ext - h))
    assert np.linalg.norm(torques[1] - torques[0]) > 1.0  # the joint task's force did change
    for acc in accelerations[1:]:
        assert np.max(np.abs(acc - accelerations[0])) <= 1e-9 * max(1.0, np.max(np.abs(accelerations[0])))


def camera_energy(model, q, zeta, T_ref, K):
    """½ ẋᵀΛẋ + ½ x̃ᵀK x̃ of the camera task (Λ = (J M⁻¹ Jᵀ)⁻¹, the top level's), the reference fixed."""
    J = dynamics.frame_jacobian(model, q, "camera")
    Lam = np.linalg.inv(J @ np.linalg.solve(dynamics.mass_matrix(model, q), J.T))
    xd = J @ zeta
    e = CameraTask().error(model, q, TaskReference(T_ref))
    return 0.5 * xd @ Lam @ xd + 0.5 * e @ (K * e)


def test_the_seated_hold_is_passive(gains_runs):
    """Once the reference stops (the ramp's end) the task energy plus the contact's elastic energy never rises
    (beyond 1e-6 J): compliance with a passive environment, no energy injected by the lower levels."""
    scenario, sim, run, s = gains_runs["nominal"]
    ramp = scenario.mission_used.ramp
    t_stop = ramp.t0_s + ramp.length_m / ramp.speed_m_s
    T_ref = ramp.reference(t_stop + 1.0).position
    ins = scenario.config.insertion
    K = np.array([ins.lateral_stiffness_N_m] * 2 + [ins.axial_stiffness_N_m] + [ins.angular_stiffness_Nm_rad] * 3)
    model = scenario.control_model
    traj = run.trajectory
    cols = traj.columns
    qi, zi = state_columns(traj)
    a = traj.array()
    k_seat = scenario.config.contact.material.stiffness_N_m
    rows = a[a[:, 0] >= t_stop]
    assert len(rows) > 50
    energy = []
    for row in rows:
        depth = max(0.0, -row[cols.index("station_clearance_m")])
        energy.append(camera_energy(model, row[qi], row[zi], T_ref, K) + 0.5 * k_seat * depth ** 2)
    assert np.max(np.diff(energy)) <= 1e-6


def test_a_misaligned_approach_within_the_funnel_latches_and_one_outside_says_why():
    _, _, _, inside = run_insertion("insertion.lateral_offset_m=0.05")
    assert inside["latched"], inside["insertion_failure"]
    _, _, _, outside = run_insertion("insertion.lateral_offset_m=0.2")
    assert not outside["latched"]
    assert outside["insertion_failure"].startswith(("missed the receptacle", "jammed")), outside["insertion_failure"]


def test_the_python_loop_gives_the_compiled_run(gains_runs):
    _, _, fast, s_fast = gains_runs["nominal"]
    _, _, slow, s_slow = run_insertion(f"insertion.axial_stiffness_N_m={GAINS['nominal'][0]}",
                                       "insertion.damping=[400.0,400.0,400.0,60.0,60.0,60.0]", fast=False)
    a, b = fast.trajectory.array(), slow.trajectory.array()
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    assert s_fast["latch_time_s"] == s_slow["latch_time_s"]


def test_the_log_has_each_bodys_contact_force_and_centre_of_pressure(gains_runs):
    """Per body, the logged force vector has the logged magnitude; its centre of pressure is logged exactly
    where the body pushes (NaN elsewhere); seated, it stays put: once the reference stops, the probe rests on the
    seat plate (the station's face) and the centre of pressure moves by less than 1 cm."""
    scenario, _, run, _ = gains_runs["nominal"]
    ramp = scenario.mission_used.ramp
    traj = run.trajectory
    a = traj.array()
    for body in ("station", "receptacle"):
        force = traj.take_columns([f"{body}_contact_f{c}_N" for c in "xyz"])
        centre = traj.take_columns([f"{body}_contact_{c}_m" for c in "xyz"])
        magnitude = a[:, traj.columns.index(f"{body}_contact_force_N")]
        np.testing.assert_allclose(np.linalg.norm(force, axis=1), magnitude, rtol=1e-12, atol=1e-12)
        pushing = magnitude > 0.0
        assert np.all(np.isfinite(centre[pushing])) and np.all(np.isnan(centre[~pushing]))
    seated = a[:, 0] >= ramp.t0_s + ramp.length_m / ramp.speed_m_s
    centre = traj.take_columns([f"station_contact_{c}_m" for c in "xyz"])[seated]
    assert len(centre) > 50 and np.all(np.isfinite(centre))
    assert np.max(np.linalg.norm(centre - centre[0], axis=1)) < 0.01

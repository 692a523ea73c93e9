"""The estimate of τ_ext in use: compensation of a current, and the compliance kept in contact (freeze).

Station keeping holds the camera pose (K_c = 2000 N/m) in a 0.2 m/s current. With the observer compensating, the
current's drag leaves no offset. A contact force at the camera (an external force source of the plant, along the
optical axis) must meet the camera's compliance, x̃ = F/K_c: compensating it away loses the compliance, freezing
the compensation as contact begins keeps it — by the mission's phase, by a call, or by the observer itself when
its estimate leaves the slow compensation (a low-pass of the estimate alone only delays the loss).
"""

from __future__ import annotations

import numpy as np
import pytest

from uvms import dynamics
from uvms.scenarios import build, load_scenario, packaged_path
from uvms.scenarios.run import simulate
from uvms.sim.mission import Mission
from uvms.sim.plant import Plant

CONTACT_N = 20.0  # pushes the camera back along its optical axis
CONTACT_AT_S = 8.0
K_CAMERA = 2000.0  # N/m, station-keeping.toml


def station_keeping(*overrides, duration_s=20.0):
    return load_scenario(packaged_path("station-keeping.toml"), [f"simulation.duration_s={duration_s}", *overrides])


class CameraContact:
    """A force on the camera from CONTACT_AT_S on: τ_ext = J_cᵀ[f; 0] with f in the camera frame."""

    def generalized_force(self, model, q, zeta, t):
        if t < CONTACT_AT_S:
            return np.zeros(model.nv)
        return dynamics.frame_jacobian(model, q, "camera").T @ np.array([0.0, 0.0, -CONTACT_N, 0.0, 0.0, 0.0])


class ContactPhase(Mission):
    """The station-keeping mission with a second phase from CONTACT_AT_S on that freezes the compensation."""

    def on_event(self, t, sim=None):
        self.freeze_compensation = True
        self.watch_events = False
        return False


def run_with_contact(config, *, freeze_by=None):
    """The run of ``config`` with the camera contact; ``freeze_by`` = "mission" or "call" freezes the compensation
    as contact begins."""
    scenario = build(config)
    sim = scenario.simulation()
    sim.plant = Plant(scenario.plant, sim.plant.dt_s, sim.plant.substeps, forces=(CameraContact(),))
    contact_period = round(CONTACT_AT_S / sim.period_s)
    if freeze_by == "mission":
        m = sim.mission
        sim.mission = ContactPhase(references=m.references, criteria={"t_s": 1e9},
                                   settle_periods=contact_period - 1, watch_events=True, targets=m.targets)
    sim.reset()
    n = round(config.simulation.duration_s / sim.period_s)
    if freeze_by == "call":
        sim.run_periods(contact_period)
        sim.controller.freeze_compensation(True)
        sim.run_periods(n - contact_period)
    else:
        sim.run_periods(n)
    return sim.trajectory


def test_the_observer_removes_the_offset_of_station_keeping_in_a_current():
    plain = simulate(station_keeping()).trajectory["camera_position_error_m"]
    observed = simulate(station_keeping("controller.disturbance_observer=true")).trajectory
    after = observed["t_s"] >= 10.0
    assert plain[-1] > 1e-3  # x̃ = F_drag/K_c without the estimate
    assert observed["camera_position_error_m"][after].max() < 1e-5
    assert observed["tau_ext_fx_N"][-1] != 0.0 and not observed["compensation_frozen"].any()


@pytest.mark.parametrize("freeze_by", ["mission", "call", "detection"])
def test_frozen_compensation_keeps_the_compliance_in_contact(freeze_by):
    """Contact after CONTACT_AT_S: the camera yields F/K_c = 1 cm with the compensation frozen (the current's
    drag stays compensated at its value before contact), and 0 when the compensation follows the estimate."""
    observer = ["controller.disturbance_observer=true"]
    follow = run_with_contact(station_keeping(*observer))
    if freeze_by == "detection":  # a slow compensation; the contact's step leaves it by more than 10 N
        config = station_keeping(*observer, "controller.compensation_time_constant_s=2.0",
                                 "controller.compensation_freeze_threshold=10.0")
        frozen = run_with_contact(config)
    else:
        frozen = run_with_contact(station_keeping(*observer), freeze_by=freeze_by)
    t = frozen["t_s"]
    settled = t >= CONTACT_AT_S + 6.0
    assert follow["camera_position_error_m"][settled].max() < 5e-4  # the compliance is compensated away
    yielded = frozen["camera_position_error_m"][settled]
    assert yielded == pytest.approx(CONTACT_N / K_CAMERA, rel=0.03)
    flag = frozen["compensation_frozen"]
    assert not flag[t < CONTACT_AT_S].any() and flag[t >= CONTACT_AT_S + 0.1].all()
    # the estimate still sees the contact (for the prior): about CONTACT_N more along the camera axis
    assert np.abs(frozen["tau_ext_fz_N"][-1] - follow["tau_ext_fz_N"][-1]) < 1.0


def test_a_low_pass_compensation_alone_only_delays_the_loss_of_compliance():
    """T_c = 5 s: the contact force is felt at first, then compensated away as τ_c catches up."""
    lowpass = run_with_contact(station_keeping("controller.disturbance_observer=true",
                                               "controller.compensation_time_constant_s=5.0", duration_s=30.0))
    t, e = lowpass["t_s"], lowpass["camera_position_error_m"]
    early = e[(t > CONTACT_AT_S + 2.0) & (t < CONTACT_AT_S + 3.0)].max()
    assert early > 0.3 * CONTACT_N / K_CAMERA and e[-1] < 0.1 * early


def test_a_mission_freeze_runs_compiled_like_the_python_loop():
    """Without contact the loop runs compiled; the phase that freezes the compensation is taken by both loops
    alike (the frozen τ_c keeps compensating the constant current)."""
    config = station_keeping("controller.disturbance_observer=true", duration_s=10.0)
    runs = []
    for fast in (True, False):
        sim = build(config).simulation()
        m = sim.mission
        sim.mission = ContactPhase(references=m.references, criteria={"t_s": 1e9}, settle_periods=299,
                                   watch_events=True, targets=m.targets)  # (the camera's pose logged against its hold)
        sim.reset()
        runs.append(sim.run_for(config.simulation.duration_s, fast=fast).trajectory)
    a, b = runs
    np.testing.assert_allclose(a.array(), b.array(), rtol=1e-9, atol=1e-10)
    assert a["compensation_frozen"][-1] == 1.0 and a["compensation_frozen"][:300].sum() == 0.0
    assert a["camera_position_error_m"][-1] < 1e-4  # (frozen at 3 s, before the estimate had settled)

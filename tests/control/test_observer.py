"""The momentum observer of τ_ext (uvms.control.observer) against the true external force.

The truth is computed in the test, at the same state, from the two models: the plant's acceleration under the
applied τ (its current, its quadratic drag, its external force sources) put into the controller model's inverse
dynamics gives τ + τ_ext as the controller's model sees it. The observer must reach it to 1 % after 5/K_O, from
random initial states: for a constant external wrench, and for a uniform current (a vehicle held at rest in it, and
one drifting with it); along any motion it must be the first-order filter of time constant 1/K_O of that truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms import dynamics, load_vehicle
from uvms.control import CameraTask, HierarchicalComplianceController, JointTask, Level, TaskReference
from uvms.control.observer import DisturbanceObserver
from uvms.errors import ConfigError
from uvms.sim.plant import Plant
from uvms.spatial import quat_to_rotation, rpy_to_quat

PERIOD_S = 0.01
C_SHAPE = np.radians([45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0])


@pytest.fixture(scope="module")
def control_model():
    return load_vehicle("aiauv")  # linear damping, no current: the controller's model


def random_state(model, rng, speed=0.1):
    """A configuration around the C-shape (any position, attitude within ±17°, joints ±17°) and a random ζ."""
    q = model.neutral_configuration()
    q[0:3] = rng.uniform(-2.0, 2.0, 3)
    q[3:7] = rpy_to_quat(*rng.uniform(-0.3, 0.3, 3))
    q[7:] = C_SHAPE + rng.uniform(-0.3, 0.3, model.n_joints)
    return q, rng.normal(0.0, speed, model.nv)


def true_tau_ext(plant_model, control_model, q, zeta, tau, forces=()):
    """τ_ext as the controller's model sees it at (q, ζ) under the applied τ: ID_controller(q, ζ, ζ̇_plant) − τ."""
    tau_total = tau + sum((f.generalized_force(plant_model, q, zeta, 0.0) for f in forces), np.zeros(len(tau)))
    zeta_dot = dynamics.forward_dynamics(plant_model, q, zeta, tau_total)
    return dynamics.inverse_dynamics(control_model, q, zeta, zeta_dot) - tau


def hold_controller(model, observer):
    """The camera holds its pose (K_c > 0) over the joint task: a bounded motion to observe."""
    return HierarchicalComplianceController(
        model, [Level(CameraTask(), np.array([2000.0] * 3 + [200.0] * 3), np.array([400.0] * 3 + [40.0] * 3)),
                Level(JointTask(n_joints=model.n_joints), 20.0, 15.0)], observer=observer)


class ConstantWrench:
    def __init__(self, w):
        self.w = np.asarray(w, dtype=float)

    def generalized_force(self, model, q, zeta, t):
        return self.w


def simulate(control_model, plant_model, observer, q, zeta, duration_s, *, forces=(), torque=None):
    """Periods of the closed loop (the hold controller, or the given ``torque(q, ζ)``) with the observer:
    (times, estimates r_k, the τ held over each period, states)."""
    ctl = hold_controller(control_model, observer)
    refs = {"camera": TaskReference(dynamics.frame_pose(control_model, q, "camera"), np.zeros(6), np.zeros(6)),
            "joints": TaskReference(q[7:].copy(), np.zeros(8), np.zeros(8))}
    plant = Plant(plant_model, PERIOD_S, 1, forces)
    times, estimates, taus, states = [], [], [], []
    for k in range(round(duration_s / PERIOD_S)):
        out = ctl.compute(k * PERIOD_S, q, zeta, refs)
        tau = out.tau if torque is None else torque(q, zeta)
        times.append(k * PERIOD_S)
        estimates.append(out.tau_ext_estimate)
        taus.append(tau)
        states.append((q, zeta))
        ctl.actuated(tau)
        q, zeta = plant.period(q, zeta, tau, k * PERIOD_S)
    return np.array(times), np.array(estimates), np.array(taus), states


@pytest.mark.parametrize("gain", [2.0, 10.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_constant_external_wrench_is_estimated_to_1_percent_after_5_time_constants(control_model, gain, seed):
    """Plant = the controller's model plus a constant generalized force: τ_ext is that force exactly. From a
    random state of the vehicle, and from a random initial estimate, the error decays as e^{−K_O t}."""
    rng = np.random.default_rng(seed)
    w = np.concatenate([rng.normal(0.0, 20.0, 3), rng.normal(0.0, 5.0, 3), rng.normal(0.0, 1.0, 8)])
    q, zeta = random_state(control_model, rng)
    for r0 in (np.zeros(control_model.nv), rng.normal(0.0, 1.0, control_model.nv) * np.abs(w)):
        observer = DisturbanceObserver(control_model.nv, gain, PERIOD_S, compensate=False, initial_estimate=r0)
        t, r, _, _ = simulate(control_model, control_model, observer, q, zeta, 6.0 / gain,
                              forces=(ConstantWrench(w),))
        error = np.linalg.norm(r - w, axis=1)
        after = t >= 5.0 / gain - 1e-9
        assert error[after].max() <= 0.01 * max(np.linalg.norm(w), error[0]), (gain, seed)
        # the time constant is 1/K_O: e(t_k) = e(0) e^{−K_O t_k} (r_0 = r(0); then one update per period)
        k = int(np.flatnonzero(after)[0])
        assert error[k] == pytest.approx(error[0] * math.exp(-gain * t[k]), rel=0.05)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_drag_of_a_uniform_current_is_estimated_to_1_percent_after_5_time_constants(control_model, seed):
    """A plant with a uniform current (and its quadratic drag), which the controller's model does not have.

    Held at rest by the force that balances the current (computed from the plant model), the vehicle stays
    still and τ_ext is the current's drag minus what the controller's model has at rest; drifting with the current
    (ζ_r = 0), τ_ext is what the controller's model would feel moving through still water at that speed. Either
    way it is constant, and the observer reaches it to 1 % after 5/K_O, from any configuration."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(0.0, 2.0 * math.pi)
    current = 0.3 * np.array([math.cos(heading), math.sin(heading), 0.0])
    plant_model = load_vehicle("aiauv", quadratic_drag=True, current_m_s=current)
    gain = 5.0
    q, _ = random_state(control_model, rng)
    # (a) held at rest
    zero = np.zeros(control_model.nv)
    hold = dynamics.inverse_dynamics(plant_model, q, zero, zero)
    truth = true_tau_ext(plant_model, control_model, q, zero, hold)
    observer = DisturbanceObserver(control_model.nv, gain, PERIOD_S, compensate=False)
    t, r, _, states = simulate(control_model, plant_model, observer, q, zero, 6.0 / gain, torque=lambda q, z: hold)
    assert np.abs(states[-1][1]).max() < 1e-9  # (it did stay at rest)
    assert np.linalg.norm(truth[:3]) > 5.0  # the drag of 0.3 m/s on the hull [N]
    error = np.linalg.norm(r - truth, axis=1) / np.linalg.norm(truth)
    assert error[t >= 5.0 / gain - 1e-9].max() <= 0.01
    # (b) drifting with the current: ζ_r = 0, the plant feels no hydrodynamic force but restoring
    R = quat_to_rotation(q[3:7])
    drift = np.zeros(control_model.nv)
    drift[:3] = R.T @ current
    g = dynamics.restoring_forces(plant_model, q)
    truth = true_tau_ext(plant_model, control_model, q, drift, g)
    observer = DisturbanceObserver(control_model.nv, gain, PERIOD_S, compensate=False)
    t, r, _, states = simulate(control_model, plant_model, observer, q, drift, 6.0 / gain, torque=lambda q, z: g)
    np.testing.assert_allclose(states[-1][1], drift, atol=1e-9)
    error = np.linalg.norm(r - truth, axis=1) / np.linalg.norm(truth)
    assert error[t >= 5.0 / gain - 1e-9].max() <= 0.01


@pytest.mark.parametrize("seed", [0, 1])
def test_along_any_motion_the_estimate_is_the_first_order_filter_of_the_true_force(control_model, seed):
    """From a random state in a 0.3 m/s current, held by the camera's stiffness (the vehicle moves, so τ_ext
    changes): r follows ṙ = K_O(τ_ext − r). Filtering the true τ_ext of each period (the trapezoid of its values
    at both ends of the period, under the τ held over it) exactly like that gives r to 0.1 % of ‖τ_ext‖."""
    rng = np.random.default_rng(10 + seed)
    plant_model = load_vehicle("aiauv", quadratic_drag=True, current_m_s=[0.2, -0.2, 0.05])
    gain = 5.0
    q, zeta = random_state(control_model, rng)
    observer = DisturbanceObserver(control_model.nv, gain, PERIOD_S, compensate=False)
    t, r, taus, states = simulate(control_model, plant_model, observer, q, zeta, 4.0)
    a = math.exp(-gain * PERIOD_S)
    filtered = np.zeros(control_model.nv)
    worst, scale = 0.0, 0.0
    for k in range(1, len(t)):
        (q0, z0), (q1, z1), tau = states[k - 1], states[k], taus[k - 1]
        mean = 0.5 * (true_tau_ext(plant_model, control_model, q0, z0, tau)
                      + true_tau_ext(plant_model, control_model, q1, z1, tau))
        filtered = a * filtered + (1.0 - a) * mean
        scale = max(scale, np.linalg.norm(mean))
        worst = max(worst, np.linalg.norm(r[k] - filtered))
    assert worst <= 1e-3 * scale


def test_the_observer_checks_its_parameters_and_freezes_on_request(control_model):
    nv = control_model.nv
    for bad in ({"gain_per_s": 0.0}, {"gain_per_s": math.inf}, {"period_s": -1.0},
                {"compensation_time_constant_s": -1.0}, {"freeze_threshold": 0.0}):
        with pytest.raises(ConfigError):
            DisturbanceObserver(nv, **{"gain_per_s": 5.0, "period_s": 0.01, **bad})
    obs = DisturbanceObserver(nv, 5.0, 0.01)
    p = np.zeros(nv)
    obs.update(p, p)
    obs.actuated(-np.ones(nv))  # a constant force on a vehicle that does not move: τ_ext = +1
    obs.update(p, p)
    first = obs.compensation
    assert np.allclose(first, 1.0 - math.exp(-0.05)) and np.allclose(obs.estimate, first)
    obs.freeze()
    obs.update(p, p)
    assert obs.frozen and np.array_equal(obs.compensation, first) and (obs.estimate > first).all()
    obs.release()
    obs.update(p, p)
    assert not obs.frozen and np.array_equal(obs.compensation, obs.estimate)
    obs.reset()
    assert not obs.estimate.any() and not obs.frozen

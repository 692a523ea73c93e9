"""The closed-loop engine (``uvms.sim``): the compiled loop against the Python loop body, on whole runs of every
packaged scenario kind; the default docking run against today's reference; the parts as data.

The compiled chunks take over the periods in which nothing needs a decision and hand every other period back to
the Python step, so both loops must log the same trajectory and reach the same summary: with the obstacle task
switching (paper and smooth policies, with its blend), with pixel noise from the run's seeded stream, with a
thruster lag, with and without the obstacle, when the run stops once docked, for station keeping, and with hull
set tasks (several active at once, the active modes continued compiled).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from uvms.scenarios import build, load_scenario, packaged_path
from uvms.scenarios.common import base_origin_distance
from uvms.scenarios.run import simulate, summarize
from uvms.sim import loop
from uvms.sim.channels import expand, state_columns
from uvms.sim.engine import Simulation
from uvms.sim.plant import Plant, plant_stage
from uvms.sim.trajectory import Trajectory

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
import make_reference  # the reference's own generator (tests/sim/data/make_reference.py)

CASES = {
    "paper": (None, ["simulation.duration_s=25"]),
    "smooth, 2 ms plant step": (None, ["simulation.duration_s=25", 'controller.activation="smooth"',
                                       "simulation.dt_s=0.002"]),
    "pixel noise": (None, ["simulation.duration_s=15", "camera.pixel_noise_px=0.5", "simulation.seed=3"]),
    "no obstacle": (None, ["simulation.duration_s=10", "obstacle.enabled=false"]),
    "thruster lag": (None, ["simulation.duration_s=15", "actuators.thruster_time_constant_s=0.1"]),
    "stop when docked": (None, ["simulation.duration_s=45", "simulation.stop_when_docked=true",
                                "simulation.settle_time_s=0.5"]),
    "station keeping": ("station-keeping.toml", ["simulation.duration_s=10"]),
    "observer in a current, noise, integral action": (None, [
        "simulation.duration_s=25", "vehicle.current_m_s=[0.2, 0.1, 0.0]", "controller.disturbance_observer=true",
        "camera.pixel_noise_px=0.5", "ibvs.integral_gain=0.05"]),
    "observer, slow compensation, smooth policy": (None, [
        "simulation.duration_s=25", "vehicle.current_m_s=[-0.1, 0.25, 0.0]", "controller.disturbance_observer=true",
        "controller.compensation_time_constant_s=1.0", 'controller.activation="smooth"']),
    "station keeping with the observer": ("station-keeping.toml", ["simulation.duration_s=10",
                                                                   "controller.disturbance_observer=true"]),
    "observer, thruster lag, delivered force": (None, [
        "simulation.duration_s=15", "vehicle.current_m_s=[0.0, 0.3, 0.0]", "controller.disturbance_observer=true",
        "actuators.thruster_time_constant_s=0.3", 'controller.observer_force="delivered"']),
    # hull set tasks on four bodies, active modes continued compiled (several at once, joints swapped)
    "docking-safety": ("docking-safety.toml", ["simulation.duration_s=20"]),
    "docking-safety, smooth": ("docking-safety.toml", ["simulation.duration_s=12", 'controller.activation="smooth"']),
    "hull, paper policy": (None, ["simulation.duration_s=20", 'obstacle.distance="hull"', "obstacle.d_min_m=0.25"]),
    # the compiled decision with the observer (its compensation in every mode, τ̂_ext in the prior) and baselines
    "docking-safety, observer in a current": ("docking-safety.toml", [
        "simulation.duration_s=12", "vehicle.current_m_s=[0.0, 0.2, 0.0]", "controller.disturbance_observer=true"]),
    "docking-safety, TPIK": ("docking-safety.toml", ["simulation.duration_s=12", 'controller.kind="tpik"']),
    "docking-safety, OSF": ("docking-safety.toml", ["simulation.duration_s=12", 'controller.kind="osf"']),
    "intervention: approach and push": ("intervention.toml", ["simulation.duration_s=9"]),
}
SUMMARY_FIELDS = ("status", "docked", "held", "docking_time_s", "obstacle_activations", "excluded_joint_switches",
                  "saturated_fraction", "sim_time_s")


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_loop_gives_the_python_loop_run(case):
    file, overrides = CASES[case]
    config = load_scenario(packaged_path(file) if file else None, overrides)
    fast, python = simulate(config, fast=True), simulate(config, fast=False)
    a, b = fast.trajectory.array(), python.trajectory.array()
    assert a.shape == b.shape
    # the kernels are the same; inlined into the chunk they may contract a few operations differently (FMA),
    # which the acceleration prior (through M⁻¹) would show at 1e-11
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-10)
    sa, sb = summarize(fast), summarize(python)
    for key in SUMMARY_FIELDS:
        if key in sa:
            assert sa[key] == sb[key] or (sa[key] != sa[key] and sb[key] != sb[key]), key  # NaN: not docked
    if "min_obstacle_distance_m" in sa:
        assert sa["min_obstacle_distance_m"] == pytest.approx(sb["min_obstacle_distance_m"], rel=1e-13,
                                                              nan_ok=True)
    if case == "stop when docked":
        assert sa["docked"] and "docked; stopped" in fast.reason and sa["sim_time_s"] < 45.0


def periods_by_path(config) -> tuple[int, int]:
    """(compiled, Python) control periods of a whole run, as the run counts them."""
    run = simulate(config)
    assert len(run.trajectory) == run.periods_compiled + run.periods_python == run.control_steps
    return run.periods_compiled, run.periods_python


def test_compiled_loop_runs_most_periods_of_both_scenarios():
    """On the default docking scenario the chunks carry the periods without a decision (all but about 800 of
    6000); docking-safety, whose four hull set tasks are active for most of its first 30 s, continues the active
    modes compiled (all but about 50 of 6000, the switches); station keeping, which never has a decision, runs
    compiled from its second period on."""
    compiled_periods, _ = periods_by_path(load_scenario())
    assert compiled_periods > 0.8 * 6000
    compiled_periods, _ = periods_by_path(load_scenario(packaged_path("docking-safety.toml")))
    assert compiled_periods > 0.98 * 6000
    compiled_periods, python_periods = periods_by_path(
        load_scenario(packaged_path("station-keeping.toml"), ["simulation.duration_s=5"]))
    assert (compiled_periods, python_periods) == (499, 1)


def test_a_controller_of_the_users_runs_in_python_around_the_compiled_stages():
    """A controller of the user's (here one that asks the built-in controller's Python decision every period)
    runs every period in Python, between the compiled sensing and the compiled actuation and plant: the same run,
    column for column, as the built-in controller's."""
    config = load_scenario(overrides=["simulation.duration_s=3"])
    reference = simulate(config)
    builtin = build(config).simulation().controller

    class UserController:
        set_task_names = builtin.set_task_names

        def reset(self):
            builtin.reset()

        def compute(self, t, q, zeta, refs):
            return builtin.decide(t, q, zeta, refs)

    sim = Simulation.from_scenario(config, controller=UserController())
    assert not sim.fast_path_ready()
    run = sim.run_for(config.simulation.duration_s)
    assert run.status == "ok" and run.periods_python == len(run.trajectory) == 300 and run.periods_compiled == 0
    shared = [c for c in run.trajectory.columns if c in reference.trajectory.columns]
    assert len(shared) > 60 and not any(c.startswith("sigma_min") for c in run.trajectory.columns)
    np.testing.assert_allclose(run.trajectory.take_columns(shared), reference.trajectory.take_columns(shared),
                               rtol=1e-9, atol=1e-10)


def _decisions(run, reference) -> dict:
    """The run's decisions in the reference's form (tests/sim/data/make_reference.py)."""
    a, columns = run.trajectory.array(), list(run.trajectory.columns)
    return {c: make_reference.changes(a[:, columns.index(c)]) for c in reference["decisions"]}


def test_the_default_docking_run_keeps_the_reference_decisions_and_numbers():
    """The packaged default run against its stored reference (tests/sim/data/make_reference.py; tests/README.md).

    Decisions first: every change of the obstacle task's activity and of the excluded joint happens at the same
    period, and the run docks at the same time. A decision at the cone border that a rounding difference of
    another machine's BLAS flips is allowed only within the documented ranges: the activations within 2 % (312
    today: the paper's chattering), the first switch within one period, the docking time within 0.05 s; the rows
    are then compared up to that decision. The numbers: every sampled row within 1e-8 of each column's scale (the
    kernels of other processors and BLAS builds move them by about 1e-12 relative; a change of the model or the
    law by far more)."""
    ref = make_reference.load()
    config = load_scenario()
    assert config.contact.enabled and not config.controller.disturbance_observer
    run = simulate(config)
    s = summarize(run)
    assert sorted(run.trajectory.columns) == sorted(ref["columns"]) and len(run.trajectory) == ref["n_rows"]
    decisions = _decisions(run, ref)
    first_differing = len(run.trajectory)
    for column, expected in ref["decisions"].items():
        got = decisions[column]
        for (k, value), (k_ref, value_ref) in zip(got, expected):
            if (k, value) != (k_ref, value_ref):
                first_differing = min(first_differing, k, k_ref)
                break
        else:
            if len(got) != len(expected):
                first_differing = min(first_differing, (got if len(got) > len(expected) else expected)[
                    min(len(got), len(expected))][0])
    active = ref["decisions"]["obstacle_task_active"]
    rising = [k for k, v in active if v == 1.0]
    got_rising = [k for k, v in decisions["obstacle_task_active"] if v == 1.0]
    assert abs(got_rising[0] - rising[0]) <= 1, "the first activation moved by more than one period"
    assert abs(len(got_rising) - len(rising)) <= 0.02 * len(rising), (len(got_rising), len(rising))
    assert s["obstacle_activations"] == len(got_rising)
    assert s["docking_time_s"] == pytest.approx(ref["summary"]["docking_time_s"], abs=0.05)
    a = run.trajectory.take_columns(ref["columns"])
    rows = np.array(ref["rows"], dtype=float)
    scale = np.maximum(np.abs(rows).max(axis=0), 1e-3)
    compared = [i for i, k in enumerate(ref["row_index"]) if k < first_differing]
    np.testing.assert_allclose(a[np.array(ref["row_index"])[compared]] / scale, rows[compared] / scale, rtol=0,
                               atol=1e-8)
    bodies = [c for c in ref["columns"] if c.endswith("_contact_force_N")]
    assert bodies and np.all(a[:, [ref["columns"].index(c) for c in bodies]] == 0.0)  # nothing touches
    assert np.all(a[:, [ref["columns"].index(c.replace("_contact_force_N", "_clearance_m")) for c in bodies]] > 0.0)
    if first_differing == len(a):  # the same decisions: the same figures, to the rows' tolerance
        for key, value in ref["summary"].items():
            assert s[key] == pytest.approx(value, rel=1e-8, abs=1e-10), key


def test_state_speeds_and_the_base_origin_distance_of_a_log():
    finite, speed, rate = loop.state_speeds(np.array([0.0, 0, 0, 1, 0, 0, 0]), np.array([3.0, 4, 0, 0, 2, 0]))
    assert finite and speed == 5.0 and rate == 2.0
    assert not loop.state_speeds(np.array([np.nan, 0, 0, 1, 0, 0, 0]), np.zeros(6))[0]
    traj = Trajectory(["t_s", "base_x_m", "base_y_m", "base_z_m"])
    traj.extend(np.array([[0.0, 0.0, 0.0, 2.0], [0.01, 0.0, 0.0, 0.5], [0.02, 0.0, 0.0, 1.0]]))
    assert base_origin_distance(traj, np.zeros(3)) == 0.5


def test_the_log_names_its_columns_with_units():
    columns = state_columns(2)
    assert columns[:4] == ["t_s", "base_x_m", "base_y_m", "base_z_m"]
    assert columns[-2:] == expand("theta_dot", 2, "rad_s")
    sim = build(load_scenario(overrides=["simulation.duration_s=1"])).simulation()
    assert len(set(sim.columns)) == len(sim.columns)
    with pytest.raises(ValueError, match="duplicate"):
        Trajectory(["t_s", "t_s"])


def test_an_external_force_acts_on_the_plant_and_keeps_the_plant_in_python():
    """A source of τ_ext (here a constant surge force on the base) enters every RK4 substep; a plant with one
    runs in Python, the rest of the loop around it compiled: the same as the compiled plant under τ + τ_ext."""
    config = load_scenario(packaged_path("station-keeping.toml"), ["simulation.duration_s=2"])
    scenario = build(config)
    push = np.zeros(scenario.plant.nv)
    push[0] = 30.0

    class Push:
        def generalized_force(self, model, q, zeta, t):
            return push

    sim = scenario.simulation()
    pushed_plant = Plant(scenario.plant, sim.plant.dt_s, sim.plant.substeps, forces=(Push(),),
                         contact=sim.plant.contact)
    assert not pushed_plant.compiled and sim.plant.compiled
    pushed = Simulation(pushed_plant, sim.controller, sim.actuation, sim.mission, sim.q0, sim.zeta0, sim.period_s,
                        sim.sensors, sim.limits)
    assert not pushed.fast_path_ready()
    # one period, either plant: the Python plant with the source is the compiled plant under τ + τ_ext
    io = pushed._io
    io.applied[:] = 1.0
    pushed_plant.step_python(pushed.params.plant, pushed.state.plant, pushed.state.q, pushed.state.zeta, 0.0, io)
    with_source = io.zeta_next.copy()
    io.applied[:] = 1.0 + push
    plant_stage(sim.params.plant, sim.state.plant, sim.state.q, sim.state.zeta, io)
    np.testing.assert_array_equal(with_source, io.zeta_next)
    run = pushed.run_for(2.0)
    free = simulate(config)
    assert run.status == "ok" and run.periods_compiled == 0
    assert run.trajectory["camera_position_error_m"][-1] > 1.5 * free.trajectory["camera_position_error_m"][-1]


@pytest.mark.parametrize("name, overrides", [
    (None, ["camera.pixel_noise_px=0.5", "simulation.seed=5"]),  # the camera's noise stream
    ("docking-insertion.toml", []),  # the mission's phases
    ("docking-safety.toml", []),  # hull set tasks: the decision's mode and switch times
])
def test_a_snapshot_goes_on_as_the_run_it_was_taken_from(name, overrides):
    """restore(snapshot) then the same periods gives the same rows, bit for bit, also after a longer stretch of
    the run in between (the camera's noise buffer, sized by the chunks that drew it, has grown since)."""
    sim = Simulation.from_scenario(load_scenario(None if name is None else packaged_path(name), overrides))
    sim.run_for(2.0)
    snap = sim.snapshot()
    sim.run_for(1.5)
    first = np.vstack(list(sim.trajectory.chunks(sim.columns)))[-150:]  # (the log holds the run from t = 0)
    sim.run_for(45.0)  # (past the docking: the insertion then is in its next phase)
    for _ in range(2):
        sim.restore(snap)
        sim.run_for(1.5)
        np.testing.assert_array_equal(np.vstack(list(sim.trajectory.chunks(sim.columns))), first)

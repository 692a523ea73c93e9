"""The compiled docking loop (``uvms.scenarios.fastpath``) against the Python loop body, on whole runs.

The compiled chunks take over the periods in which the set-based layer has nothing to decide and hand every
other period back to the Python step, so both loops must log the same trajectory and reach the same summary:
with the obstacle task switching (paper and smooth policies, with its blend), with pixel noise from the run's
seeded stream, with a thruster lag, with and without the obstacle, and when the run stops once docked.
"""

from __future__ import annotations

import numpy as np
import pytest

from uvms.scenarios import fastpath
from uvms.scenarios.config import load_scenario
from uvms.scenarios.docking import DockingSimulation, build_docking
from uvms.scenarios.run import simulate, summarize

CASES = {
    "paper": ["simulation.duration_s=25"],
    "smooth, 2 ms plant step": ["simulation.duration_s=25", 'controller.activation="smooth"', "simulation.dt_s=0.002"],
    "pixel noise": ["simulation.duration_s=15", "camera.pixel_noise_px=0.5", "simulation.seed=3"],
    "no obstacle": ["simulation.duration_s=10", "obstacle.enabled=false"],
    "thruster lag": ["simulation.duration_s=15", "actuators.thruster_time_constant_s=0.1"],
    "stop when docked": ["simulation.duration_s=45", "simulation.stop_when_docked=true", "simulation.settle_time_s=0.5"],
}
SUMMARY_FIELDS = ("status", "docked", "docking_time_s", "obstacle_activations", "excluded_joint_switches",
                  "saturated_fraction", "sim_time_s")


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_loop_gives_the_python_loop_run(case):
    config = load_scenario(overrides=CASES[case])
    fast, python = simulate(config, fast=True), simulate(config, fast=False)
    a, b = fast.trajectory.array(), python.trajectory.array()
    assert a.shape == b.shape
    # the kernels are the same; inlined into the chunk they may contract a few operations differently (FMA),
    # which the acceleration prior (through M⁻¹) shows at 1e-11
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-10)
    sa, sb = summarize(fast), summarize(python)
    for key in SUMMARY_FIELDS:
        assert sa[key] == sb[key] or (sa[key] != sa[key] and sb[key] != sb[key]), key  # NaN: not docked
    assert sa["min_obstacle_distance_m"] == pytest.approx(sb["min_obstacle_distance_m"], rel=1e-13, nan_ok=True)
    if case == "stop when docked":
        assert sa["docked"] and "docked; stopped" in fast.reason and sa["sim_time_s"] < 45.0


def test_compiled_loop_runs_most_periods():
    """On the default scenario the chunks carry the periods without a decision (all but about 800 of 6000)."""
    config = load_scenario()
    sim = DockingSimulation(build_docking(config))
    sim.step(0.0)
    k, compiled, python = 1, 0, 1
    while k < 6000:
        if sim.fast_path_ready():
            done, why = sim.advance(k, min(100, 6000 - k))
            k, compiled = k + done, compiled + done
            if why == fastpath.COMPLETED:
                continue
        if k < 6000:
            sim.step(k * config.control_period_s)
            k, python = k + 1, python + 1
    assert compiled + python == 6000 == len(sim.trajectory)
    assert compiled > 0.8 * 6000

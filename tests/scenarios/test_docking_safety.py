"""docking-safety.toml, and several hull set tasks at once in closed loop (issue 14).

The packaged scenario: hull distance tasks against three spheres around the path (beside the base, under the
middle link, over link 2) and the seabed 1 m below the start; it docks, nothing penetrates, two tasks are active at
once for a while, and its d_min envelope covers the run. A variant adds a fourth sphere over link 4 so that three
set tasks are active at the same time: strict priority is checked on the hierarchy of such a period, the joint task
gives up one joint (or the camera a direction) per active task, and over the run nothing penetrates.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_hierarchy_properties
from uvms.scenarios import build, load_scenario, packaged_path
from uvms.scenarios.run import run_docking

BODIES = ("obstacle", "rock_below", "rock_above", "seabed")
THREE = ['bodies=[{name="rock_below", shape="sphere", position_m=[0.86, 0.92, 0.70], radius_m=0.25}, '
         '{name="rock_above", shape="sphere", position_m=[0.83, 0.18, -0.09], radius_m=0.25}, '
         '{name="rock_third", shape="sphere", position_m=[0.195, 1.461, -0.12], radius_m=0.25}, '
         '{name="seabed", shape="plane", position_m=[0.0, 0.0, 1.4], normal=[0.0, 0.0, -1.0]}]',
         'obstacle.avoid=["obstacle", "rock_below", "rock_above", "rock_third", "seabed"]', "simulation.duration_s=15"]


@pytest.fixture(scope="module")
def safety_run():
    return run_docking(load_scenario(packaged_path("docking-safety.toml")), None)


def active_matrix(trajectory, names):
    return np.column_stack([trajectory[f"{n}_task_active"] for n in names])


def test_docking_safety_docks_and_nothing_penetrates(safety_run):
    s = safety_run.summary
    assert s["status"] == "ok", s["reason"]
    assert s["docked"] and s["distance"] == "hull"
    assert not s["collision"] and s["min_hull_clearance_m"] > 0.1
    assert set(s["set_tasks"]) == set(BODIES)
    for name in ("obstacle", "rock_below", "rock_above"):
        assert s["set_tasks"][name]["activations"] >= 1, name
        assert s["bodies"][name]["min_hull_clearance_m"] > 0.0
    assert s["set_tasks"]["seabed"]["activations"] == 0  # 1 m below, the vehicle rising: never needed
    assert s["d_min_envelope_ok"] is True, s["d_min_envelope"]
    active = active_matrix(safety_run.run.trajectory, BODIES)
    assert active.sum(axis=1).max() >= 2, "two set tasks should be active at once for a while"


def test_docking_safety_excludes_one_joint_per_active_task(safety_run):
    traj = safety_run.run.trajectory
    active = active_matrix(traj, BODIES).sum(axis=1)
    excluded = np.column_stack([traj["excluded_joint" + ("" if i == 0 else f"_{i + 1}")] for i in range(4)])
    assert np.array_equal((excluded > 0).sum(axis=1), active)


def test_three_set_tasks_at_once_keep_priority_and_nothing_penetrates():
    scenario = build(load_scenario(packaged_path("docking-safety.toml"), THREE))
    ctl = scenario.controller
    seen = []
    compute = ctl.compute

    def recording(t, q, zeta, references=None):  # what each period applied, for the checks after the run
        out = compute(t, q, zeta, references)
        if len(out.active) == 3:
            seen.append((q.copy(), zeta.copy(), out.tau.copy(), *ctl.active_mode))
        return out

    ctl.compute = recording
    sim = scenario.simulation()
    run = sim.run_for(scenario.config.simulation.duration_s, fast=False)
    s = scenario.summarize(run)
    assert s["status"] == "ok", s["reason"]
    assert not s["collision"] and s["min_hull_clearance_m"] > 0.0, s["bodies"]
    assert len(seen) >= 50, f"three set tasks were active at once in only {len(seen)} periods"
    rng = np.random.default_rng(7)
    for q, zeta, tau, active, plan in seen[::max(1, len(seen) // 4)][:4]:
        mode = ctl.controller_for(active, plan)
        dims = dict(zip(mode.level_names, np.diff(mode.offsets)))
        given_up = sum(1 for e in plan if not isinstance(e, tuple))
        assert dims["joints"] == 8 - given_up and dims["camera"] == 6 - (3 - given_up)
        assert_hierarchy_properties(scenario.control_model, mode, q, zeta, tau, rng)

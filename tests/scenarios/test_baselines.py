"""``controller.kind`` in the scenarios: the baselines dock, insert and hold like the compliance controller, run
compiled with the Python loop's results, and the default stays the compliance controller."""

from __future__ import annotations

import numpy as np
import pytest

from uvms.control.osf import OperationalSpaceController, SetBasedOSF
from uvms.control.setbased import SetBasedController
from uvms.control.tpik import SetBasedTPIK, TaskPriorityIK
from uvms.errors import ConfigError
from uvms.scenarios import build, load_scenario, packaged_path
from uvms.scenarios.run import simulate, summarize

KINDS = ("compliance", "tpik", "osf")


def kind(name: str) -> str:
    return f'controller.kind="{name}"'


@pytest.mark.parametrize("name", KINDS)
def test_every_controller_docks_in_the_nominal_free_scenario(name):
    config = load_scenario(overrides=[kind(name), "simulation.stop_when_docked=true", "simulation.settle_time_s=1"])
    s = summarize(simulate(config))
    assert s["status"] == "ok" and s["docked"], s["reason"]
    assert s["controller"] == name
    assert s["final_feature_error"] < 1e-3 and s["final_position_error_m"] < 0.01
    assert not s["collision_base_origin"] and s["min_hull_clearance_m"] > 0.0
    assert s["saturated_fraction"] < 0.05


def test_the_default_is_the_compliance_controller():
    scenario = build(load_scenario())
    assert scenario.config.controller.kind == "compliance"
    assert type(scenario.controller) is SetBasedController


@pytest.mark.parametrize("name", ["tpik", "osf"])
def test_the_compiled_loop_gives_the_python_loop_run(name):
    """The obstacle task switches (TPIK: at velocity level) and the joint swap runs: both loops log the same."""
    config = load_scenario(overrides=[kind(name), "simulation.duration_s=40"])
    fast, python = simulate(config, fast=True), simulate(config, fast=False)
    a, b = fast.trajectory.array(), python.trajectory.array()
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-10)
    sa, sb = summarize(fast), summarize(python)
    assert sa["obstacle_activations"] == sb["obstacle_activations"] > 0


@pytest.mark.parametrize("name, expected", [("tpik", SetBasedTPIK), ("osf", SetBasedOSF)])
def test_the_insertion_phase_keeps_the_controller_kind(name, expected):
    """After docking the insertion swaps in the pose-mode hierarchy of the same kind, and the probe latches."""
    config = load_scenario(packaged_path("docking-insertion.toml"), [kind(name)])
    scenario = build(config)
    assert isinstance(scenario.controller, expected)
    sim = scenario.simulation()
    run = sim.run_for(config.simulation.duration_s)
    assert isinstance(sim.controller.controller, expected)
    top = sim.controller.controller.controller_for((), ())
    assert top.level_names == ("camera", "joints")
    run.scenario = scenario
    s = scenario.summarize(run)
    assert s["latched"], s["insertion_failure"]
    assert 0.5 * 20.0 < s["preload_force_N"] < 1.5 * 20.0


@pytest.mark.parametrize("name, expected", [("tpik", TaskPriorityIK), ("osf", OperationalSpaceController)])
def test_station_keeping_holds_with_the_baselines(name, expected):
    config = load_scenario(packaged_path("station-keeping.toml"), [kind(name), "simulation.duration_s=25"])
    assert isinstance(build(config).controller, expected)
    s = summarize(simulate(config))
    assert s["status"] == "ok" and s["held"]


def test_a_bad_kind_names_the_field():
    with pytest.raises(ConfigError, match="controller.kind"):
        load_scenario(overrides=['controller.kind="pid"'])
    with pytest.raises(ConfigError, match="controller.tpik.max_damping"):
        load_scenario(overrides=[kind("tpik"), "controller.tpik.max_damping=0"])


@pytest.mark.parametrize("kind", ["tpik", "osf"])
def test_a_baseline_with_the_disturbance_observer_is_a_config_error_naming_the_field(kind):
    with pytest.raises(ConfigError) as info:
        build(load_scenario(overrides=[f'controller.kind="{kind}"', "controller.disturbance_observer=true"]))
    assert info.value.field == "controller.disturbance_observer"
    assert "compliance" in str(info.value)

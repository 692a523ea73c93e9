"""The station-keeping scenario: a second kind on the same engine, with no loop code of its own.

The camera holds its starting pose (pose-mode camera task over the joint task) against a 0.2 m/s current that
the controller's model does not contain. Its periods run compiled, and the camera stays within 1 cm and 1° of
the held pose after 20 s.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from uvms.cli import main
from uvms.errors import ConfigError
from uvms.scenarios import build, load_scenario, packaged_path, simulate, summarize
from uvms.scenarios.station_keeping import StationKeepingScenario
from uvms.sim.engine import Simulation


@pytest.fixture(scope="module")
def held():
    config = load_scenario(packaged_path("station-keeping.toml"))
    run = simulate(config)
    return config, run, summarize(run)


def test_the_file_names_its_kind_and_builds_the_station_keeping_scenario(held):
    config, run, _ = held
    assert config.kind == "station_keeping" and config.vehicle.current_m_s == (0.2, 0.0, 0.0)
    assert isinstance(run.scenario, StationKeepingScenario)


def test_the_camera_holds_its_pose_in_the_current_after_20_s(held):
    config, run, s = held
    assert s["status"] == "ok", s["reason"]
    traj = run.trajectory
    assert len(traj) == 6000
    after = traj["t_s"] >= 20.0
    assert traj["camera_position_error_m"][after].max() < 0.01
    assert traj["camera_attitude_error_deg"][after].max() < 1.0
    assert s["held"] is True and s["max_position_error_after_m"] < 0.01
    # the current really acts: the camera is pushed off the pose before the stiffness balances the drag
    assert traj["camera_position_error_m"][after].min() > 1e-4
    assert s["saturated_fraction"] == 0.0


def test_without_the_current_the_pose_is_held_exactly():
    config = load_scenario(packaged_path("station-keeping.toml"),
                           ["vehicle.current_m_s=[0.0, 0.0, 0.0]", "simulation.duration_s=5"])
    traj = simulate(config).trajectory
    assert traj["camera_position_error_m"].max() < 1e-3  # only the arm settling in its C-shape disturbs it


def test_its_periods_run_compiled_through_the_engine(monkeypatch):
    """After its first period, every period of station keeping runs in the compiled chunk."""
    steps = []
    original = Simulation.step
    monkeypatch.setattr(Simulation, "step", lambda self: (steps.append(self.k), original(self))[1])
    run = simulate(load_scenario(packaged_path("station-keeping.toml"), ["simulation.duration_s=5"]))
    assert steps == [0] and len(run.trajectory) == 500


def test_a_held_pose_can_be_given():
    config = load_scenario(packaged_path("station-keeping.toml"), ["hold.position_m=[1.0, 0.0, 0.0]"])
    s = build(config)
    np.testing.assert_array_equal(s.T_hold[:3, 3], [1.0, 0.0, 0.0])


def test_a_wrong_gain_length_names_its_field():
    with pytest.raises(ConfigError) as info:
        build(load_scenario(packaged_path("station-keeping.toml"), ["controller.camera_stiffness=[1.0]"]))
    assert info.value.field == "controller.camera_stiffness"


def test_uvms_run_writes_its_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "station-keeping", "--out", str(out), "--quiet", "--3d", "--set", "simulation.duration_s=2"])
    assert code == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kind"] == "station_keeping" and summary["status"] == "ok"
    for name in ("config.resolved.toml", "trajectory.csv", "scene.json", "fig6_actuators.png", "trajectory_3d.png",
                 "replay.html"):
        assert (out / name).is_file(), name
    assert not (out / "fig3_feature_error.png").exists()  # no features: not a figure of this scenario
    assert load_scenario(out / "config.resolved.toml").kind == "station_keeping"

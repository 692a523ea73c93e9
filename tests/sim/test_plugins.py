"""Controllers and sensors of the user's in the loop (uvms.sim.plugins), with the examples of examples/plugins.

* A PD on the camera pose (examples/plugins/camera_pd.py) holds the camera in station keeping, from the scenario
  file's key, from ``--set``, from Python (``Simulation.from_scenario``) and in a sweep on 2 workers; its periods
  run in Python, around the compiled sensing, actuation and plant.
* A controller that raises, one that returns NaN after 2 s and one that returns the wrong shape end the run as
  failed, with a reason that names the plug-in and what it did, and a complete run folder, never a traceback.
* A sensor of the user's is logged under its name, routes an output into a task's references, and is checked.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uvms import Simulation, load_vehicle
from uvms.batch import SweepSpec, run_sweep
from uvms.cli import main
from uvms.errors import ConfigError
from uvms.scenarios import load_scenario, packaged_path, run_scenario
from uvms.scenarios.run import simulate, summarize

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "plugins"
sys.path.insert(0, str(EXAMPLES))
PD = f"{EXAMPLES / 'camera_pd.py'}:CameraPD"
FAULTY = EXAMPLES / "faulty.py"


def station_keeping(*overrides: str):
    return load_scenario("station-keeping", ["simulation.duration_s=30", *overrides])


def test_a_pd_of_the_users_holds_the_camera_in_station_keeping():
    run = simulate(station_keeping(f'controller.plugin="{PD}"'))
    s = summarize(run)
    assert s["status"] == "ok", s["reason"]
    assert s["controller"] == PD
    assert s["held"] and s["max_position_error_after_m"] < 0.01 and s["max_attitude_error_after_deg"] < 1.0, s
    assert s["periods_python"] == len(run.trajectory) == 3000 and s["periods_compiled"] == 0
    assert not any(c.startswith("sigma_min") for c in run.trajectory.columns)  # (a plug-in has no levels)


def test_the_same_pd_from_python_gives_the_same_run():
    from camera_pd import CameraPD

    config = station_keeping(f'controller.plugin="{PD}"')
    by_key = simulate(config)
    model = load_vehicle("aiauv")
    sim = Simulation.from_scenario("station-keeping", controller=CameraPD(model, {}),
                                   overrides=["simulation.duration_s=30"])
    run = sim.run_for(30.0)
    np.testing.assert_array_equal(run.trajectory.array(), by_key.trajectory.array())


def test_set_on_the_command_line_names_the_plugin(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "station-keeping", "--out", str(out), "--quiet", "--no-animation", "--set",
                 "simulation.duration_s=1", "--set", f'controller.plugin="{PD}"']) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["controller"] == PD
    assert f'plugin = "{PD}"' in (out / "config.resolved.toml").read_text()


@pytest.mark.parametrize("name, words", [
    ("Raises", "the controller {spec} raised at t = 0.500 s: RuntimeError: the thruster driver is not answering"),
    ("NaNAfter", "the controller {spec} returned NaN at t = 2.000 s (entries 3 of 14)"),
    ("WrongShape", "the controller {spec} returned an array of shape (6,) at t = 0.000 s (expected (14,)"),
], ids=["raises", "nan", "shape"])
def test_a_faulty_plugin_ends_the_run_as_failed_with_its_reason(name, words, tmp_path):
    spec = f"{FAULTY}:{name}"
    config = station_keeping("simulation.duration_s=3", f'controller.plugin="{spec}"')
    result = run_scenario(config, tmp_path / "run", figures=False)
    s = result.summary
    assert s["status"] == "failed"
    assert s["reason"].startswith("PluginError: " + words.format(spec=spec)), s["reason"]
    on_disk = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert on_disk["reason"] == s["reason"]
    for name_ in ("config.resolved.toml", "trajectory.csv", "scene.json", "replay.html"):
        assert (tmp_path / "run" / name_).is_file(), name_
    rows = len((tmp_path / "run" / "trajectory.csv").read_text().splitlines()) - 1
    assert rows == round(result.run.t_end_s / config.control_period_s)  # every period before the failing one


def test_a_faulty_plugin_on_the_command_line_is_one_line_and_no_traceback(tmp_path):
    spec = f"{FAULTY}:NaNAfter"
    proc = subprocess.run([sys.executable, "-m", "uvms.cli", "run", "station-keeping", "--out", str(tmp_path / "r"),
                           "--no-animation", "--set", "simulation.duration_s=3", "--set",
                           f'controller.plugin="{spec}"'], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "returned NaN at t = 2.000 s" in proc.stderr + proc.stdout


@pytest.mark.parametrize("spec, field", [("uvms_no_such_module:Controller", "controller.plugin"),
                                         (f"{EXAMPLES / 'camera_pd.py'}:Nothing", "controller.plugin")],
                         ids=["module", "class"])
def test_a_plugin_that_cannot_be_imported_stops_the_command_before_it_names_a_folder(spec, field, tmp_path,
                                                                                      capsys):
    out = tmp_path / "run"
    assert main(["run", "station-keeping", "--out", str(out), "--set", f'controller.plugin="{spec}"']) == 2
    printed = capsys.readouterr()
    assert printed.out == "" and printed.err.startswith(f"uvms run: configuration error: {field}: ")
    assert len(printed.err.splitlines()) == 1 and not out.exists()


def test_a_plugin_that_cannot_be_loaded_is_a_configuration_error_naming_the_field(tmp_path):
    with pytest.raises(ConfigError, match="controller.plugin"):
        station_keeping('controller.plugin="no/such/file.py:Controller"')
    with pytest.raises(ConfigError, match="has no 'Nothing'"):
        simulate(station_keeping(f'controller.plugin="{EXAMPLES / "camera_pd.py"}:Nothing"'))
    with pytest.raises(ConfigError, match="controller.plugin"):
        station_keeping('controller.plugin="not a spec"')


def test_the_pd_runs_in_a_sweep_on_two_workers(tmp_path):
    spec = SweepSpec(runs=2, config_path=str(packaged_path("station-keeping.toml")),
                     overrides=("simulation.duration_s=2", f'controller.plugin="{PD}"'),
                     variations=("vehicle.current_m_s=[[0.2, 0.0, 0.0], [0.0, 0.2, 0.0]]",))
    result = run_sweep(spec, tmp_path / "sweep", workers=2, progress=False, figures=False)
    assert result.complete and [r["status"] for r in result.rows] == ["ok", "ok"]
    assert all(float(r["periods_python"]) == 200 for r in result.rows)


def test_a_sensor_of_the_users_is_logged_and_routed():
    sensor = {"name": "depth", "plugin": f"{EXAMPLES / 'depth_sensor.py'}:DepthSensor",
              "options": {"noise_m": 0.0, "drift_m_s": [0.0, 0.0, 0.05]}}
    plain = station_keeping(f"sensors=[{_toml(sensor)}]")
    run = simulate(plain)
    s = summarize(run)
    assert s["status"] == "ok" and "depth_depth_m" in run.trajectory.columns
    np.testing.assert_array_equal(run.trajectory["depth_depth_m"], run.trajectory["base_z_m"])
    assert [c for c in run.trajectory.columns if c.startswith("depth_drift")] == [f"depth_drift_{i}" for i in
                                                                                 range(1, 7)]
    # the drift routed into the camera's velocity reference: the held camera yields to it (D v = K x̃ along z)
    routed = simulate(station_keeping(f"sensors=[{_toml({**sensor, 'route': {'task': 'camera', 'velocity': 'drift'}})}]"))
    assert summarize(routed)["final_position_error_m"] > 3.0 * s["final_position_error_m"]


def _toml(table: dict) -> str:
    """An inline TOML table (for --set)."""
    from uvms.scenarios.config import _toml_value

    return _toml_value(table)

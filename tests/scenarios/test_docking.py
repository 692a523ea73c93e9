"""The docking scenario end to end: the default run docks safely, runs are reproducible, failures and bad input
end cleanly (docs/architecture.md, design rules: "every run is reproducible and complete", "errors say what to do").

One default 60 s run (about 5 s of wall time) is shared by every test that only reads its results; the failure
cases use settings found numerically to fail within the first few simulated seconds:

* markers leave the image: the base starts with a yaw rate of 1 rad/s (``initial.velocity``), so the dock swings
  out of view at t ≈ 0.34 s (a static start rotated by ≥ 24° of yaw already fails at t = 0, with no rows logged);
* divergence: ``controller.joint_stiffness = 1e6`` (a huge gain; with the 10 ms zero-order hold the saturated
  joint servos chatter until a joint rate passes ``simulation.max_rate_rad_s`` at t ≈ 1.1 s); the coarse step
  ``simulation.dt_s = 0.05`` at ``control_rate_hz = 20`` fails too, with the markers out of view at t ≈ 0.55 s.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from uvms import dynamics, load_vehicle
from uvms.actuators import actuator_matrix
from uvms.cli import main
from uvms.errors import ConfigError, VisibilityError
from uvms.scenarios import load_scenario, run_docking
from uvms.scenarios.config import ScenarioConfig, to_toml
from uvms.scenarios.docking import DockingScenario, trajectory_columns
from uvms.scenarios.run import simulate
from uvms.sim.engine import Simulation
from uvms.sim.trajectory import Trajectory

RUN_FILES = ("config.resolved.toml", "summary.json", "trajectory.csv", "scene.json")
YAW_RATE_START = "initial.velocity=[0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0, 0]"  # r = 1 rad/s: the dock swings away


@dataclass
class FinishedRun:
    config: ScenarioConfig
    out: Path
    summary: dict  # as read back from summary.json
    trajectory: Trajectory  # as read back from trajectory.csv
    setup: object  # the DockingScenario the run used (plant, obstacle, station, ...)


def _run(config: ScenarioConfig, out: Path) -> FinishedRun:
    result = run_docking(config, out, figures=False)
    summary = json.loads((out / "summary.json").read_text())
    return FinishedRun(config, out, summary, Trajectory.from_csv(out / "trajectory.csv"), result.run.scenario)


@pytest.fixture(scope="module")
def default_run(tmp_path_factory) -> FinishedRun:
    """The packaged scenario as it is: 60 s, obstacle on, the paper's activation policy."""
    return _run(load_scenario(), tmp_path_factory.mktemp("default_run"))


@pytest.fixture(scope="module")
def obstacle_free_run(tmp_path_factory) -> FinishedRun:
    return _run(load_scenario(overrides=["obstacle.enabled=false"]), tmp_path_factory.mktemp("obstacle_free_run"))


def assert_complete_folder(out: Path, config: ScenarioConfig, status: str, n_rows: int) -> dict:
    """Every file of a run folder is there and readable; the config reloads to the one used; the log has
    ``n_rows`` rows and the scenario's columns."""
    for name in RUN_FILES:
        assert (out / name).is_file(), f"{name} missing from the run folder {out}: {sorted(p.name for p in out.iterdir())}"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == status, summary["reason"]
    assert load_scenario(out / "config.resolved.toml") == config
    traj = Trajectory.from_csv(out / "trajectory.csv")
    assert list(traj.columns) == trajectory_columns(config)
    assert len(traj) == n_rows
    return summary


# --- the default scenario ---------------------------------------------------------------------------------------
def test_default_scenario_docks(default_run):
    s, crit = default_run.summary, default_run.config.docking
    assert s["status"] == "ok", s["reason"]
    assert s["reason"] == "completed the configured duration"
    assert s["sim_time_s"] == pytest.approx(60.0)
    assert len(default_run.trajectory) == 6000
    assert s["docked"] is True
    assert s["final_feature_error"] < 1e-3
    assert s["final_position_error_m"] < 0.01
    assert s["final_attitude_error_deg"] < 1.0
    # the docking criteria of the scenario are those thresholds, and they hold from docking_time_s to the end
    assert (crit.feature_error, crit.position_error_m, crit.attitude_error_deg) == (1e-3, 0.01, 1.0)
    traj = default_run.trajectory
    after = traj["t_s"] >= s["docking_time_s"]
    assert 0.0 < s["docking_time_s"] < 60.0 and after.any()
    assert (traj["feature_error_norm"][after] < crit.feature_error).all()
    assert (traj["camera_position_error_m"][after] < crit.position_error_m).all()
    assert (traj["camera_attitude_error_deg"][after] < crit.attitude_error_deg).all()


def test_default_run_base_never_enters_the_obstacle(default_run):
    s, traj = default_run.summary, default_run.trajectory
    center = np.asarray(default_run.config.obstacle.center_m)
    assert s["obstacle_radius_m"] == default_run.config.obstacle.radius_m
    assert s["min_obstacle_distance_m"] >= s["obstacle_radius_m"], (
        f"the base entered the obstacle: min distance {s['min_obstacle_distance_m']:.4f} m < "
        f"radius {s['obstacle_radius_m']} m")
    assert s["collision"] is False
    # the summary's minimum is over every plant step, so it is at most the minimum over the logged control samples
    base = np.column_stack([traj["base_x_m"], traj["base_y_m"], traj["base_z_m"]])
    logged = np.linalg.norm(base - center, axis=1)
    np.testing.assert_allclose(traj["obstacle_distance_m"], logged, rtol=0, atol=1e-9)
    assert s["min_obstacle_distance_m"] <= logged.min() + 1e-12
    assert s["min_obstacle_distance_m"] > logged.min() - 0.01  # ... and close to it (base speed < 0.5 m/s, 10 ms)


def test_default_run_activates_the_obstacle_task_and_swaps_joints(default_run):
    s, traj = default_run.summary, default_run.trajectory
    assert s["obstacle_activations"] >= 1
    assert s["excluded_joint_switches"] >= 1
    # the counts agree with the logged channels: rising edges of the activity flag, changes of the excluded joint
    active = traj["obstacle_task_active"].astype(bool)
    rising = int(active[0]) + int(np.count_nonzero(active[1:] & ~active[:-1]))
    assert rising == s["obstacle_activations"]
    excluded = traj["excluded_joint"]
    assert ((excluded > 0) == active).all(), "a joint is excluded exactly while the obstacle task is active"
    chosen = excluded[excluded > 0]
    assert np.count_nonzero(np.diff(chosen)) == s["excluded_joint_switches"]
    assert set(np.unique(chosen)) <= set(range(1, 9))


def test_default_run_commands_stay_within_the_actuator_limits(default_run):
    plant, traj, s = default_run.setup.plant, default_run.trajectory, default_run.summary
    thrust, torque = traj.group("thrust"), traj.group("joint_torque")
    assert thrust.shape == (6000, plant.n_thrusters) == (6000, 7)
    assert torque.shape == (6000, plant.n_joints) == (6000, 8)
    thrust_limit, torque_limit = plant.thrust_limits_N, plant.joint_torque_limits_Nm
    assert np.all(np.abs(thrust) <= thrust_limit + 1e-9), np.abs(thrust).max(axis=0) - thrust_limit
    assert np.all(np.abs(torque) <= torque_limit + 1e-9), np.abs(torque).max(axis=0) - torque_limit
    assert s["max_thrust_N"] == pytest.approx(np.abs(thrust).max(), rel=1e-12)
    assert s["max_joint_torque_Nm"] == pytest.approx(np.abs(torque).max(), rel=1e-12)
    assert s["saturated_fraction"] == pytest.approx(traj["saturated"].mean(), abs=1e-12)


def test_obstacle_free_commands_are_within_their_limits_before_saturation(obstacle_free_run):
    """No period of the obstacle-free run saturated: the compiled allocation's flag is 0 in every row. As an
    independent check, the Python allocator, given each logged period's force B(q)u back, returns that command
    again, unclipped and within every actuator's limit (a clipped command is not the allocation of its own force,
    so this fails if the flag were wrong; the logged u alone is within the limits whatever was asked)."""
    traj, setup = obstacle_free_run.trajectory, obstacle_free_run.setup
    assert not traj["saturated"].any()
    allocator = setup.simulation().actuation.allocator
    plant = setup.plant
    n = plant.n_joints
    u_log = traj.take_columns([c for c in traj.columns if c.startswith(("thrust_", "joint_torque_"))])
    state = traj.array()
    limits = np.concatenate([plant.thrust_limits_N, plant.joint_torque_limits_Nm])
    worst = 0.0
    for k in range(0, len(traj), 25):
        q = np.concatenate([state[k, 1:4], state[k, 7:11 + n]])
        tau = actuator_matrix(plant, q) @ u_log[k]
        again = allocator.allocate(q, tau)
        np.testing.assert_allclose(again.u_requested, u_log[k], atol=1e-9 * max(1.0, np.abs(u_log[k]).max()))
        worst = max(worst, float(np.max(np.abs(again.u_requested) / limits)))
    assert worst < 1.0, f"a command asked {worst:.3f} × its limit"


def test_obstacle_free_run_docks_without_saturating(obstacle_free_run):
    s, traj, plant = obstacle_free_run.summary, obstacle_free_run.trajectory, obstacle_free_run.setup.plant
    assert s["status"] == "ok", s["reason"]
    assert s["docked"] is True
    assert s["final_feature_error"] < 1e-3
    assert s["final_position_error_m"] < 0.01
    assert s["final_attitude_error_deg"] < 1.0
    assert s["obstacle_activations"] == 0 and s["excluded_joint_switches"] == 0
    assert s["min_obstacle_distance_m"] is None  # NaN without an obstacle, written as null
    assert s["collision"] is False
    assert s["saturated_fraction"] == 0
    assert np.all(traj["saturated"] == 0)
    assert "obstacle_task_active" not in traj.columns  # no set task: no set-task channels
    assert np.abs(traj.group("thrust")).max() < plant.thrust_limits_N.min()
    assert np.abs(traj.group("joint_torque")).max() < plant.joint_torque_limits_Nm.min()
    assert s["max_thrust_N"] < 60.0 and s["max_joint_torque_Nm"] < 20.0


# --- reproducibility --------------------------------------------------------------------------------------------
def test_same_seed_gives_an_identical_trajectory_file(tmp_path):
    noisy = ["simulation.duration_s=5", "camera.pixel_noise_px=0.5"]
    paths = {}
    for name, seed in (("a", 3), ("b", 3), ("other_seed", 4)):
        out = tmp_path / name
        result = run_docking(load_scenario(overrides=noisy + [f"simulation.seed={seed}"]), out, figures=False)
        assert result.summary["status"] == "ok", result.summary["reason"]
        paths[name] = out / "trajectory.csv"
    a, b, other = (paths[k].read_bytes() for k in ("a", "b", "other_seed"))
    assert len(a) > 100_000  # 500 rows of 100+ columns
    assert a == b, "two runs with the same seed wrote different trajectory.csv files"
    assert a != other, "the seed has no effect on a run with pixel noise"
    # the noise reaches the features: they differ between seeds from the very first sample
    ta, to = Trajectory.from_csv(paths["a"]), Trajectory.from_csv(paths["other_seed"])
    assert ta["feature_u_1"][0] != to["feature_u_1"][0]
    assert ta["t_s"].tolist() == to["t_s"].tolist()


# --- bad input ------------------------------------------------------------------------------------------------
BAD_OVERRIDES = [
    ("obstacle.radius_m=-1", "obstacle.radius_m", "> 0"),
    ("obstacle.radius_m=abc", "obstacle.radius_m", "number"),
    ("obstacle.colour=1", "obstacle.colour", "unknown key"),
    ("sonar.range_m=3", "sonar", "unknown key"),
    ('controller.activation="fast"', "controller.activation", "robust"),
    ("simulation.duration_s.x=1", "simulation.duration_s.x", "not a section"),
]


@pytest.mark.parametrize(("override", "field", "hint"), BAD_OVERRIDES)
def test_bad_override_is_a_config_error_naming_the_field(override, field, hint):
    with pytest.raises(ConfigError) as info:
        load_scenario(overrides=["simulation.duration_s=3", override])
    assert info.value.field == field
    assert str(info.value).startswith(f"{field}:")
    assert hint in str(info.value)


@pytest.mark.parametrize(("override", "field", "hint"), BAD_OVERRIDES)
def test_cli_reports_a_bad_override_with_exit_code_2(override, field, hint, tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["dock", "--out", str(out), "--quiet", "--no-animation", "--set", override])
    captured = capsys.readouterr()
    assert code == 2
    assert f"configuration error: {field}:" in captured.err
    assert hint in captured.err
    assert len(captured.err.strip().splitlines()) == 1, "one clear line, no traceback"
    assert not out.exists(), "nothing is run (or written) for bad input"


MALFORMED_SETS = ["obstacle.radius_m", "=0.4", "obstacle..radius_m=0.4", ".radius_m=0.4"]


@pytest.mark.parametrize("item", MALFORMED_SETS)
def test_malformed_set_item_is_a_config_error(item, capsys):
    with pytest.raises(ConfigError) as info:
        load_scenario(overrides=[item])
    assert info.value.field == "--set"
    assert "KEY=VALUE" in str(info.value) or "dotted key" in str(info.value)
    assert main(["dmin", "--samples", "4", "--set", item]) == 2
    assert "configuration error: --set" in capsys.readouterr().err


def test_bad_value_in_a_config_file(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\n\n[ibvs]\ngain = -0.3\n\n[obstacle]\nradius_m = 0.4\n')
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.field == "ibvs.gain"
    assert "-0.3" in str(info.value)
    out = tmp_path / "run"
    assert main(["dock", "--config", str(path), "--out", str(out), "--quiet", "--no-animation"]) == 2
    assert "configuration error: ibvs.gain:" in capsys.readouterr().err
    assert not out.exists()
    # a file that is not TOML, and a file that does not exist, are named too
    broken = tmp_path / "broken.toml"
    broken.write_text("[ibvs\ngain = 0.3\n")
    for bad in (broken, tmp_path / "missing.toml"):
        assert main(["dock", "--config", str(bad), "--out", str(out), "--quiet"]) == 2
        assert str(bad) in capsys.readouterr().err


def test_a_good_config_file_is_read(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text('name = "short"\n[simulation]\nduration_s = 2.5\n[obstacle]\nradius_m = 0.25\n')
    config = load_scenario(path, ["obstacle.radius_m=0.35"])
    assert config.name == "short"
    assert config.simulation.duration_s == 2.5
    assert config.obstacle.radius_m == 0.35  # --set wins over the file
    assert config.dock == load_scenario().dock  # keys absent from the file keep their defaults


# --- --set syntax -----------------------------------------------------------------------------------------------
def test_set_syntax_lists_booleans_strings_numbers():
    config = load_scenario(overrides=[
        "obstacle.center_m=[-1.2, 0.1, 0.2]",
        "obstacle.enabled=false",
        'controller.activation="robust"',
        "ibvs.depth=mean",  # a bare word is read as a string
        "simulation.duration_s=5",  # a TOML integer for a float field
        "camera.pixel_noise_px=2.5e-1",
        "controller.camera_damping=[1, 2, 3, 4, 5, 6]",
        "simulation.stop_when_docked=true",
        "simulation.seed=11",
        "simulation.seed=12",  # the last one wins
    ])
    assert config.obstacle.center_m == (-1.2, 0.1, 0.2)
    assert config.obstacle.enabled is False
    assert config.controller.activation == "robust"
    assert config.ibvs.depth == "mean"
    assert config.simulation.duration_s == 5.0 and isinstance(config.simulation.duration_s, float)
    assert config.camera.pixel_noise_px == 0.25
    assert config.controller.camera_damping == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert config.simulation.stop_when_docked is True
    assert config.simulation.seed == 12
    untouched = load_scenario()
    assert config.dock == untouched.dock and config.vehicle == untouched.vehicle


# --- failures end with a complete run folder -------------------------------------------------------------------
def test_markers_leaving_the_image_end_the_run_with_a_complete_folder(tmp_path):
    config = load_scenario(overrides=[YAW_RATE_START])
    result = run_docking(config, tmp_path, figures=False)
    s = result.summary
    assert s["status"] == "failed"
    match = re.match(r"VisibilityError: marker (\d+) left the image .* at t = (\d+\.\d+) s", s["reason"])
    assert match, s["reason"]
    marker, t_fail = int(match.group(1)), float(match.group(2))
    assert 1 <= marker <= 4
    assert 0.1 < t_fail < 1.0
    period = config.control_period_s
    n_rows = round(t_fail / period)  # one row per control period before the failing one
    on_disk = assert_complete_folder(tmp_path, config, "failed", n_rows)
    assert on_disk["reason"] == s["reason"]
    traj = Trajectory.from_csv(tmp_path / "trajectory.csv")
    assert traj["t_s"][-1] == pytest.approx(t_fail - period)
    assert on_disk["sim_time_s"] == pytest.approx(t_fail)
    assert on_disk["docked"] is False
    # the reason is right: from the final state the same marker is out of view
    setup = result.run.scenario
    T_wc = dynamics.frame_pose(setup.plant, result.run.q, "camera")
    with pytest.raises(VisibilityError) as info:
        setup.camera.observe(T_wc, setup.station.markers_world(), t=t_fail)
    assert info.value.marker == marker


@pytest.mark.parametrize(("overrides", "errors"), [
    (["controller.joint_stiffness=1e6"], ("DivergenceError",)),
    # a 50 ms step and control period: the swings take the markers out of view before the divergence check trips
    (["simulation.dt_s=0.05", "simulation.control_rate_hz=20"], ("DivergenceError", "VisibilityError")),
], ids=["huge-joint-stiffness", "coarse-step"])
def test_a_diverging_run_ends_failed_with_a_complete_folder(overrides, errors, tmp_path):
    config = load_scenario(overrides=overrides + ["simulation.duration_s=10"])
    result = run_docking(config, tmp_path, figures=False)
    s = result.summary
    assert s["status"] == "failed"
    match = re.match(r"(\w+): .*t = (\d+\.\d+) s", s["reason"])
    assert match and match.group(1) in errors, s["reason"]
    t_fail = float(match.group(2))
    if match.group(1) == "DivergenceError":
        rate = float(re.search(r"largest rate ([0-9.]+) rad/s", s["reason"]).group(1))
        assert rate > config.simulation.max_rate_rad_s and "max_rate_rad_s = 10.0" in s["reason"]
    # the log holds every control period up to the failure (a diverging step is logged before it is integrated)
    n_rows = round(t_fail / config.control_period_s)
    assert 0 < n_rows < round(10.0 * config.simulation.control_rate_hz)
    assert assert_complete_folder(tmp_path, config, "failed", n_rows)["reason"] == s["reason"]
    # these runs saturate the actuators: the logged commands are the saturated ones, within the plant's limits
    traj = Trajectory.from_csv(tmp_path / "trajectory.csv")
    plant = result.run.scenario.plant
    thrust, torque = np.abs(traj.group("thrust")), np.abs(traj.group("joint_torque"))
    assert s["saturated_fraction"] > 0.5
    assert s["saturated_fraction"] == pytest.approx(traj["saturated"].mean(), abs=1e-12)
    assert np.all(thrust <= plant.thrust_limits_N + 1e-9) and np.all(torque <= plant.joint_torque_limits_Nm + 1e-9)
    # clip mode: every step flagged as saturated has a command exactly at its limit
    at_limit = np.hstack([np.isclose(thrust, plant.thrust_limits_N, rtol=0, atol=1e-9),
                          np.isclose(torque, plant.joint_torque_limits_Nm, rtol=0, atol=1e-9)]).any(axis=1)
    assert at_limit[traj["saturated"] == 1].all()


def test_ctrl_c_ends_the_run_with_a_complete_folder(tmp_path, monkeypatch):
    original = Simulation.step
    calls = []

    def interrupted_step(self):
        calls.append(self.k)
        if len(calls) == 10:
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(Simulation, "step", interrupted_step)
    monkeypatch.setattr(Simulation, "fast_path_ready", lambda self: False)
    config = load_scenario()
    result = run_docking(config, tmp_path, figures=False)
    assert len(calls) == 10
    s = result.summary
    assert s["status"] == "failed"
    assert "interrupted" in s["reason"] and "t = 0.090 s" in s["reason"]
    assert assert_complete_folder(tmp_path, config, "failed", 9)["sim_time_s"] == pytest.approx(0.09)


def test_ctrl_c_between_compiled_chunks_ends_the_run_with_a_complete_folder(tmp_path, monkeypatch):
    original = Simulation.advance
    calls = []

    def interrupted_advance(self, n_max):
        if n_max > 0:
            calls.append(self.k)
            if len(calls) == 3:
                raise KeyboardInterrupt
        return original(self, n_max)

    monkeypatch.setattr(Simulation, "advance", interrupted_advance)
    config = load_scenario()
    result = run_docking(config, tmp_path, figures=False)
    assert len(calls) == 3
    s = result.summary
    k = calls[-1]  # periods 0 … k − 1 were committed
    assert s["status"] == "failed" and "interrupted" in s["reason"] and f"t = {k * 0.01:.3f} s" in s["reason"]
    assert assert_complete_folder(tmp_path, config, "failed", k)["sim_time_s"] == pytest.approx(k * 0.01)


def test_a_failed_factorization_ends_the_run_with_a_complete_folder(tmp_path, monkeypatch):
    """A numerical failure mid-run (here raised from a Python part of the controller's step, as a factorization
    that finds the actuators or a level rank-deficient would) is a failed run with its reason, not a lost one."""
    from uvms.sim.control import BuiltinController

    calls = []

    def failing_before_control(self, q, zeta, refs):
        calls.append(1)
        if len(calls) == 5:
            raise np.linalg.LinAlgError("matrix is not positive definite")

    monkeypatch.setattr(BuiltinController, "needs_python", property(lambda self: True))
    monkeypatch.setattr(BuiltinController, "before_control", failing_before_control)
    monkeypatch.setattr(Simulation, "fast_path_ready", lambda self: False)
    config = load_scenario()
    result = run_docking(config, tmp_path, figures=False)
    s = result.summary
    assert s["status"] == "failed"
    assert "a factorization failed at t = 0.040 s: matrix is not positive definite" in s["reason"]
    assert_complete_folder(tmp_path, config, "failed", 4)


# --- config.resolved.toml -------------------------------------------------------------------------------------
def _without_none(value):
    if isinstance(value, dict):
        return {k: _without_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_without_none(v) for v in value]
    return value


def test_resolved_config_round_trips(default_run):
    path = default_run.out / "config.resolved.toml"
    assert load_scenario(path) == default_run.config
    # every value is written, not left to the defaults: the file alone holds the whole scenario
    with path.open("rb") as f:
        written = tomllib.load(f)
    assert written == _without_none(default_run.config.model_dump())


def test_resolved_config_round_trips_non_default_values(tmp_path):
    config = load_scenario(overrides=[
        'description = "a \\"quoted\\" name, a back\\\\slash and unicode: θ_C, σ ≥ d_min"',
        "initial.velocity=[0.1, 0, 0, 0, 0, 0.01, 0, 0, 0, 0, 0, 0, 0, 0.2]",
        "obstacle.d_min_m=0.9", "vehicle.current_m_s=[0.05, -0.02, 0.0]", 'controller.activation="smooth"',
        "simulation.seed=7", 'ibvs.depth="mean"', "camera.pixel_noise_px=0.25", "docking.feature_error=1e-06",
        "simulation.max_speed_m_s=inf", "vehicle.added_mass_error=-0.1", 'actuators.saturation="scale"',
    ])
    path = tmp_path / "config.resolved.toml"
    path.write_text(to_toml(config))
    assert load_scenario(path) == config
    with path.open("rb") as f:
        assert tomllib.load(f) == _without_none(config.model_dump())


# --- the command line ------------------------------------------------------------------------------------------
def test_cli_dock_writes_the_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["dock", "--out", str(out), "--quiet", "--no-animation", "--set", "simulation.duration_s=3",
                 "--seed", "5"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.out == "", "--quiet prints nothing"
    config = load_scenario(overrides=["simulation.duration_s=3", "simulation.seed=5"])
    s = assert_complete_folder(out, config, "ok", 300)  # the folder's config is the one with --seed applied
    assert s["sim_time_s"] == pytest.approx(3.0)
    assert s["seed"] == 5
    assert not (out / "animation.gif").exists() and not (out / "animation.mp4").exists()


def test_cli_dock_writes_png_figures_and_the_replay_page_and_more_on_request(tmp_path):
    """By default the PNG figures and replay.html (drawn by the figure workers); --pdf, --video and --3d add the PDF
    copies, the GIF and the static 3-D view; --figure-workers 0 draws the same files in the command's own
    process."""
    figures = {f"{name}.png" for name in DockingScenario.figures}
    results = {"config.resolved.toml", "summary.json", "trajectory.csv", "scene.json", "replay.html", ".uvms-run"}
    more = {f"{name}.pdf" for name in (*DockingScenario.figures, "trajectory_3d")}
    more |= {"animation.gif", "trajectory_3d.png"}
    for args, extra in (((), set()), (("--pdf", "--video", "--3d"), more), (("--figure-workers", "0"), set())):
        out = tmp_path / "-".join(args or ("default",))
        assert main(["dock", "--out", str(out), "--quiet", "--set", "simulation.duration_s=2", *args]) == 0
        assert {p.name for p in out.iterdir()} == results | figures | extra, args
        summary = json.loads((out / "summary.json").read_text())
        assert summary["figures_missing"] == [] and "figures_error" not in summary
        assert set(summary["figures"]) == {"replay", *DockingScenario.figures} | (
            {"animation", "trajectory_3d"} if extra else set())
    default, serial = tmp_path / "default", tmp_path / "--figure-workers-0"
    for name in figures:
        assert (default / name).read_bytes() == (serial / name).read_bytes(), name


@pytest.mark.parametrize("empty", [True, False])
def test_cli_dock_says_when_it_starts_by_compiling(empty, tmp_path, capsys, monkeypatch):
    from uvms import _numba_cache

    monkeypatch.setattr(_numba_cache, "cache_is_empty", lambda: empty)
    code = main(["dock", "--out", str(tmp_path / "run"), "--no-animation", "--set", "simulation.duration_s=1"])
    out = capsys.readouterr().out
    assert code == 0
    assert ("first run of this version: compiling the kernels this run uses" in out) == empty
    assert str(_numba_cache.cache_dir()) in out or not empty
    assert ("kernel signatures in" in out) == empty  # and, after the run, how many and how long


def test_cli_describe_lists_links_and_thrusters(capsys):
    assert main(["describe"]) == 0
    text = capsys.readouterr().out
    model = load_vehicle("aiauv")
    lines = text.splitlines()
    link_table = lines[:lines.index("", 4)]  # the link table ends at the first blank line after it (shapes follow)
    link_rows = [ln for ln in link_table if ln.split() and ln.split()[0] in model.link_names]
    shape_rows = [ln for ln in lines if ln.split()[:1] and ln.split()[0] in model.link_names and "capsule" in ln]
    assert len(shape_rows) == len(model.link_names)  # the default hull: one capsule per link
    thruster_names = [t.name for t in model.description.thrusters]
    thruster_rows = [ln for ln in lines if ln.split() and ln.split()[0] in thruster_names]
    assert len(model.link_names) == 9 and [ln.split()[0] for ln in link_rows] == list(model.link_names)
    assert len(thruster_names) == 7 and [ln.split()[0] for ln in thruster_rows] == thruster_names
    assert "9 bodies, 8 joints" in text and "7 thrusters" in text


@pytest.mark.parametrize("args", [["describe"], ["scenarios"]])
def test_cli_output_into_a_closed_pipe_ends_quietly(args):
    """``uvms describe | head``: a reader that goes away before the output is written ends the command with
    status 0 and nothing on stderr (no BrokenPipeError traceback)."""
    import os
    import subprocess
    import sys

    read, write = os.pipe()
    os.close(read)  # the reader is gone before the command writes
    try:
        done = subprocess.run([sys.executable, "-m", "uvms.cli", *args], stdout=write, stderr=subprocess.PIPE,
                              text=True, timeout=120)
    finally:
        os.close(write)
    assert done.returncode == 0 and done.stderr == ""


def test_the_command_exits_with_its_status_after_freezing_the_heap(monkeypatch):
    """The ``uvms`` console script is ``uvms.cli.entry``: main's status is the exit status, and the heap is
    frozen first, so that the interpreter's teardown does not walk every object numba made."""
    import gc
    from importlib.metadata import entry_points

    from uvms import cli

    assert entry_points(group="console_scripts")["uvms"].value == "uvms.cli:entry"
    monkeypatch.setattr(cli, "main", lambda: 3)
    frozen = gc.get_freeze_count()
    try:
        with pytest.raises(SystemExit) as exited:
            cli.entry()
        assert exited.value.code == 3 and gc.get_freeze_count() > frozen
    finally:
        gc.unfreeze()


def test_cli_dmin_prints_the_estimate(default_run, capsys):
    assert main(["dmin"]) == 0
    text = capsys.readouterr().out
    match = re.search(r"^\s*d_min\s+([0-9.]+) m$", text, flags=re.MULTILINE)
    assert match, text
    d_min = float(match.group(1))
    assert d_min == pytest.approx(default_run.summary["d_min_m"], abs=5e-4)  # the run used the same estimate
    assert d_min > default_run.config.obstacle.radius_m
    assert math.isfinite(d_min)


def test_resolved_config_escapes_control_characters():
    import tomllib

    from uvms.scenarios.config import scenario_from_dict, to_toml

    config = scenario_from_dict({"description": 'two\nlines\twith "quotes", a \\ and \x01'})
    assert tomllib.loads(to_toml(config))["description"] == config.description


def test_unbounded_d_min_names_the_fields_to_change():
    from uvms.errors import ConfigError
    from uvms.scenarios import build_docking, load_scenario

    with pytest.raises(ConfigError) as info:
        build_docking(load_scenario(overrides=["ibvs.max_angular_rad_s=5"]))
    assert info.value.field == "obstacle.d_min_m" and "controller.obstacle_damping" in str(info.value)


def test_thruster_lag_filters_the_commands():
    import math as _math

    from uvms.scenarios import load_scenario, simulate

    base = ["simulation.duration_s=0.5", "obstacle.enabled=false"]
    ideal = simulate(load_scenario(overrides=base)).trajectory.group("thrust")
    lagged = simulate(load_scenario(overrides=base + ["actuators.thruster_time_constant_s=0.15"])).trajectory.group("thrust")
    alpha = 1.0 - _math.exp(-0.01 / 0.15)  # one control period through the first-order lag, from rest
    np.testing.assert_allclose(lagged[0], alpha * ideal[0], rtol=1e-9, atol=1e-12)
    assert np.abs(lagged).max() < np.abs(ideal).max()


def test_the_default_plant_step_is_converged():
    """The default RK4 step (10 ms, one per control period) against 2 ms: the base path agrees to 1e-6 m."""
    runs = [simulate(load_scenario(overrides=["simulation.duration_s=15", f"simulation.dt_s={dt}"]))
            for dt in (0.01, 0.002)]
    a, b = (np.c_[r.trajectory["base_x_m"], r.trajectory["base_y_m"], r.trajectory["base_z_m"]] for r in runs)
    assert a.shape == b.shape == (1500, 3)
    assert np.abs(a - b).max() < 1e-6

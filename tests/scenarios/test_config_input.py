"""Bad scenario input ends in one line naming the field and what is allowed (issue #12, items 11-13 and 15):
config paths that are no readable TOML, NaN and inf in any number, errors blamed on the field that is wrong,
durations and steps that cannot run, and the checks that need the vehicle (:func:`check_against_vehicle`).

Every case here is decided before a simulation starts; the one run (a duration of one control period) lasts
10 ms of simulated time.
"""

from __future__ import annotations

import pathlib

import pytest

from uvms import load_vehicle
from uvms.cli import main
from uvms.configfile import read_toml
from uvms.errors import ConfigError
from uvms.scenarios.config import MAX_SUBSTEPS, check_against_vehicle, load_scenario, to_toml

CLI_TAIL = ["--quiet", "--no-animation"]


def config_error(overrides: list[str]) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_scenario(overrides=overrides)
    return info.value


def cli_error(argv: list[str], capsys) -> str:
    """The one line that ``uvms ...`` writes for bad input (exit status 2)."""
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, f"not one line: {captured.err!r}"
    return lines[0]


# --- item 11: config paths --------------------------------------------------------------------------------------
def _directory(tmp_path):
    return tmp_path


def _not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "Bodø"\n'.encode("latin-1"))
    return path


def _missing(tmp_path):
    return tmp_path / "absent.toml"


def _not_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[ibvs\ngain = 0.3\n")
    return path


def _unreadable(tmp_path, monkeypatch):
    """A file that cannot be opened (chmod does not stop root, so the open is refused instead)."""
    path = tmp_path / "locked.toml"
    path.write_text('name = "locked"\n')
    original = pathlib.Path.open

    def refuse(self, *args, **kwargs):
        if self == path:
            raise PermissionError(13, "Permission denied", str(self))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "open", refuse)
    return path


BAD_PATHS = {  # kind: (make it, what the message says)
    "directory": (_directory, "is a directory"),
    "not UTF-8": (_not_utf8, "not UTF-8 text (byte 0xf8 at offset 11)"),
    "missing": (_missing, "file not found"),
    "not TOML": (_not_toml, "not valid TOML"),
    "unreadable": (_unreadable, "permission denied"),
}


def bad_path(kind, tmp_path, monkeypatch):
    make, _ = BAD_PATHS[kind]
    return make(tmp_path, monkeypatch) if kind == "unreadable" else make(tmp_path)


@pytest.mark.parametrize("kind", BAD_PATHS)
def test_read_toml_names_the_file_and_the_problem(kind, tmp_path, monkeypatch):
    path = bad_path(kind, tmp_path, monkeypatch)
    with pytest.raises(ConfigError) as info:
        read_toml(path)
    assert info.value.field == str(path)
    assert BAD_PATHS[kind][1] in str(info.value)


@pytest.mark.parametrize("command", ["dock", "dmin", "describe"])
@pytest.mark.parametrize("kind", BAD_PATHS)
def test_cli_reports_a_bad_config_path_in_one_line(kind, command, tmp_path, monkeypatch, capsys):
    """``--config`` (or the vehicle of ``uvms describe``) naming a directory or a non-UTF-8 file gave a
    traceback; every unreadable path is one line naming the file, exit status 2."""
    path = bad_path(kind, tmp_path, monkeypatch)
    out = tmp_path / "run"
    argv = {"dock": ["dock", "--config", str(path), "--out", str(out), *CLI_TAIL],
            "dmin": ["dmin", "--config", str(path), "--samples", "4"],
            "describe": ["describe", str(path)]}[command]
    line = cli_error(argv, capsys)
    assert line.startswith(f"uvms {command}: configuration error: {path}: ")
    assert BAD_PATHS[kind][1] in line
    assert not out.exists()


# --- item 12: NaN and inf in any number ---------------------------------------------------------------------------
NON_FINITE = [  # (override, field named with its index)
    ("obstacle.center_m=[-1.2, nan, 0.25]", "obstacle.center_m[1]"),
    ("initial.position_m=[inf, -0.3, 0.4]", "initial.position_m[0]"),
    ("initial.rpy_deg=[0, -inf, 10]", "initial.rpy_deg[1]"),
    ("initial.joint_angles_deg=[45, 0, 45, 0, nan, 0, 45, 0]", "initial.joint_angles_deg[4]"),
    ("initial.velocity=[0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, nan]", "initial.velocity[13]"),
    ("vehicle.current_m_s=[0.1, 0, nan]", "vehicle.current_m_s[2]"),
    ("dock.position_m=[-3, inf, 0]", "dock.position_m[1]"),
    ("controller.joint_reference_deg=[45, 0, 45, 0, 45, 0, 45, inf]", "controller.joint_reference_deg[7]"),
    ("controller.camera_damping=[300, 300, 300, 60, nan, 60]", "controller.camera_damping[4]"),
    ("controller.look_ahead_s=inf", "controller.look_ahead_s"),
    ("camera.pixel_noise_px=nan", "camera.pixel_noise_px"),
    ("docking.position_error_m=inf", "docking.position_error_m"),
    ("simulation.settle_time_s=nan", "simulation.settle_time_s"),
]


@pytest.mark.parametrize(("override", "field"), NON_FINITE)
def test_non_finite_numbers_are_rejected_by_index(override, field):
    err = config_error([override])
    assert err.field == field
    assert err.problem in ("got nan", "got inf", "got -inf") and err.allowed == "a finite number"
    assert str(err) == f"{field}: {err.problem} (allowed: a finite number)"


def test_a_non_finite_vector_entry_stops_the_cli(tmp_path, capsys):
    """It used to run and fail with a misleading reason (a singular level, a marker behind the camera)."""
    out = tmp_path / "run"
    line = cli_error(["dock", "--set", "obstacle.center_m=[nan, 0, 0]", "--out", str(out), *CLI_TAIL], capsys)
    assert line == "uvms dock: configuration error: obstacle.center_m[0]: got nan (allowed: a finite number)"
    assert not out.exists()


def test_the_divergence_limits_accept_inf_but_not_nan(tmp_path):
    config = load_scenario(overrides=["simulation.max_speed_m_s=inf", "simulation.max_rate_rad_s=inf"])
    assert config.simulation.max_speed_m_s == config.simulation.max_rate_rad_s == float("inf")
    resolved = tmp_path / "config.resolved.toml"
    resolved.write_text(to_toml(config))
    assert load_scenario(resolved) == config  # the resolved config writes inf and reads it back
    for key in ("max_speed_m_s", "max_rate_rad_s"):
        for value in ("nan", "-inf", "0"):
            err = config_error([f"simulation.{key}={value}"])
            assert err.field == f"simulation.{key}"
            assert err.allowed == "a number > 0, or inf to switch the check off"


@pytest.mark.parametrize(("override", "field", "allowed"), [
    ("obstacle.radius_m=true", "obstacle.radius_m", "a number"),  # a boolean is no number
    ('dock.standoff_m="0.5"', "dock.standoff_m", "a number"),  # nor is a string
    ("simulation.seed=1.0", "simulation.seed", "an integer"),
    ("simulation.seed=true", "simulation.seed", "an integer"),
    ("obstacle.center_m=[1, 2]", "obstacle.center_m", "exactly 3"),
    ("obstacle.center_m=1", "obstacle.center_m", "a list of 3 numbers"),
    ("controller.camera_damping=[300, 300, 300]", "controller.camera_damping", "exactly 6"),
    ("controller.camera_damping=[300, 300, 300, 60, 60, -1]", "controller.camera_damping[5]", "a number >= 0"),
    ("initial.joint_angles_deg=45", "initial.joint_angles_deg", "a list of numbers"),
    ("obstacle.center_m=[-1.2, 1e8, 0.25]", "obstacle.center_m[1]", "a coordinate of a local NED frame"),
    ("controller.obstacle_stiffness=1e16", "controller.obstacle_stiffness", "magnitude at most 1e+15"),
    ("vehicle.mass_error=11", "vehicle.mass_error", "a number <= 10"),
    ("vehicle.name=no_such_vehicle", "vehicle.name", "a TOML, URDF or xacro file, or one of ['aiauv', "),
    ("vehicle.name='absent.toml'", "vehicle.name", "a vehicle TOML file or one of ['aiauv', "),
    ("obstacle=3", "obstacle", "a table of keys"),
])
def test_a_value_of_the_wrong_kind_names_the_field_and_what_is_allowed(override, field, allowed):
    err = config_error([override])
    assert err.field == field, str(err)
    assert allowed in err.allowed


# --- item 13: the error names the field that is wrong ------------------------------------------------------------
@pytest.mark.parametrize(("override", "field"), [
    ("dock.yaw_deg=nan", "dock.yaw_deg"),  # was "dock.rotation ... got shape (3, 3)"
    ("controller.joint_stiffness=inf", "controller.joint_stiffness"),  # was "levels[1].stiffness"
    ("controller.joint_damping=nan", "controller.joint_damping"),  # was "levels[1].damping"
    ("controller.camera_damping=[nan, 300, 300, 60, 60, 60]", "controller.camera_damping[0]"),  # "levels[0].damping"
    ("vehicle.added_mass_error=inf", "vehicle.added_mass_error"),  # was an unbounded obstacle.d_min_m
    ("vehicle.damping_error=nan", "vehicle.damping_error"),
])
def test_the_error_names_the_field_that_is_wrong(override, field, tmp_path, capsys):
    assert config_error([override]).field == field
    line = cli_error(["dock", "--set", override, "--out", str(tmp_path / "run"), *CLI_TAIL], capsys)
    assert line.startswith(f"uvms dock: configuration error: {field}: ")


def test_a_nan_joint_axis_of_the_vehicle_is_blamed_on_the_axis(tmp_path, capsys):
    """It was blamed on obstacle.d_min_m (the d_min estimate saw NaN)."""
    text = read_toml_text("aiauv").replace("axis = [0.0, 1.0, 0.0]", "axis = [0.0, nan, 0.0]", 1)
    path = tmp_path / "vehicle.toml"
    path.write_text(text)
    line = cli_error(["dock", "--set", f"vehicle.name='{path}'", "--out", str(tmp_path / "run"), *CLI_TAIL], capsys)
    assert line == "uvms dock: configuration error: joints[1].axis[1]: got nan (allowed: a finite number)"


def read_toml_text(vehicle: str) -> str:
    from uvms.model.loader import resolve_vehicle_path

    return resolve_vehicle_path(vehicle).read_text()


@pytest.mark.parametrize(("override", "field", "also_named"), [
    ("obstacle.d_min_m=0.25", "obstacle.d_min_m", "obstacle.radius_m"),
    ("simulation.dt_s=0.3", "simulation.dt_s", "simulation.control_rate_hz"),
    ("simulation.control_rate_hz=1000", "simulation.dt_s", "simulation.control_rate_hz"),
    ("simulation.dt_s=0.003", "simulation.dt_s", "simulation.control_rate_hz"),
])
def test_a_rule_between_fields_names_every_field_involved(override, field, also_named):
    """It named the section (``simulation: Value error, ...``) and left the other field unnamed."""
    err = config_error([override])
    assert err.field == field
    assert also_named in str(err)


# --- item 15: durations and steps -----------------------------------------------------------------------------
def test_a_duration_shorter_than_one_control_period_is_a_config_error(tmp_path, capsys):
    """``duration_s=1e-9`` ran zero steps and reported "ok"."""
    err = config_error(["simulation.duration_s=1e-9"])
    assert err.field == "simulation.duration_s"
    assert str(err) == ("simulation.duration_s: 1e-09 s is shorter than the control period 1/simulation."
                        "control_rate_hz = 0.01 s: the run would take no step (allowed: at least 0.01 s)")
    assert config_error(["simulation.control_rate_hz=10", "simulation.duration_s=0.05"]).allowed == "at least 0.1 s"
    out = tmp_path / "run"
    line = cli_error(["dock", "--set", "simulation.duration_s=1e-9", "--out", str(out), *CLI_TAIL], capsys)
    assert line.startswith("uvms dock: configuration error: simulation.duration_s: ")
    assert not out.exists()


def test_a_duration_of_one_control_period_runs_one_step():
    from uvms.scenarios.run import simulate

    run = simulate(load_scenario(overrides=["simulation.duration_s=0.01", "obstacle.d_min_m=0.9"]))
    assert (run.status, run.control_steps, run.t_end_s) == ("ok", 1, pytest.approx(0.01))


def test_a_step_needing_too_many_substeps_names_dt_s():
    err = config_error(["simulation.dt_s=1e-9"])
    assert err.field == "simulation.dt_s"
    assert "1e+07 plant steps" in err.problem and f"at most {MAX_SUBSTEPS} steps per period" in err.allowed
    limit = load_scenario(overrides=[f"simulation.dt_s={0.01 / MAX_SUBSTEPS!r}"])  # the limit itself is allowed
    assert limit.substeps == MAX_SUBSTEPS
    assert config_error([f"simulation.dt_s={0.01 / (2 * MAX_SUBSTEPS)!r}"]).field == "simulation.dt_s"


# --- what depends on the vehicle: check_against_vehicle -------------------------------------------------------
@pytest.fixture(scope="module")
def plant():
    return load_vehicle("aiauv")


def vehicle_error(overrides: list[str], plant) -> ConfigError:
    config = load_scenario(overrides=overrides)
    with pytest.raises(ConfigError) as info:
        check_against_vehicle(config, plant)
    return info.value


def test_the_packaged_scenario_fits_its_vehicle(plant):
    check_against_vehicle(load_scenario(), plant)


@pytest.mark.parametrize(("override", "field", "fragment"), [
    ("initial.joint_angles_deg=[45, 0, 45]", "initial.joint_angles_deg", "exactly 8 (the joints of vehicle 'aiauv')"),
    ("initial.joint_angles_deg=[]", "initial.joint_angles_deg", "exactly 8"),
    ("initial.joint_angles_deg=[45, 0, 45, 0, 95, 0, 45, 0]", "initial.joint_angles_deg[4]",
     "95 deg is outside the limits of joint 'joint5'"),
    ("controller.joint_reference_deg=[45, 0, 45, 0, 45, 0, 45, -1e6]", "controller.joint_reference_deg[7]",
     "[-90, 90] deg"),
    ("initial.velocity=[0, 0, 0]", "initial.velocity", "exactly nv = 14"),
    ("camera.margin_px=240", "camera.margin_px", "less than 240 px"),
    ("camera.pixel_noise_px=1e12", "camera.pixel_noise_px", "less than 240 px"),
    ("dock.marker_side_m=7", "dock.marker_side_m", "falls outside the 640x480 px image"),
    ("dock.standoff_m=0.01", "dock.marker_side_m", "dock.standoff_m = 0.01 m"),
    ("camera.margin_px=200", "dock.marker_side_m", "camera.margin_px = 200 px"),
])
def test_what_depends_on_the_vehicle_is_checked_against_it(override, field, fragment, plant):
    err = vehicle_error([override], plant)
    assert err.field == field, str(err)
    assert fragment in str(err)


def test_a_vehicle_without_a_camera_is_named(tmp_path, plant):
    text = read_toml_text("aiauv")
    path = tmp_path / "blind.toml"
    path.write_text(text[: text.index("[camera]")])
    err = vehicle_error([f"vehicle.name='{path}'"], load_vehicle(path))
    assert err.field == "vehicle.name" and "has no camera" in str(err)


# --- issue 14: the set tasks' keys ---------------------------------------------------------------------------
ROCK = 'bodies=[{name="rock", shape="sphere", position_m=[0.0, 0.0, 0.0], radius_m=0.2}, {name="floor", ' \
       'shape="plane", position_m=[0.0, 0.0, 3.0]}]'


@pytest.mark.parametrize(("overrides", "field", "fragment"), [
    (['obstacle.avoid=["nothing"]'], "obstacle.avoid[0]", "no body named 'nothing'"),
    (['obstacle.avoid=["station"]'], "obstacle.avoid[0]", "the docking target"),
    (['obstacle.avoid=["obstacle", "obstacle"]'], "obstacle.avoid[1]", "listed twice"),
    ([ROCK, 'obstacle.avoid=["floor"]'], "obstacle.avoid[0]", "a base-point task needs a sphere"),
    ([ROCK, 'obstacle.avoid=["obstacle", "rock"]', "obstacle.d_min_m=0.25"], "obstacle.d_min_m", "of 'obstacle'"),
    (['obstacle.distance="surface"'], "obstacle.distance", "'base' or 'hull'"),
    (['obstacle.d_min_method="worst"'], "obstacle.d_min_method", "'corners' or 'energy'"),
    (["obstacle.hull_softness_m=-0.1"], "obstacle.hull_softness_m", ">= 0"),
    (["controller.swap_relative=1.0"], "controller.swap_relative", "< 1"),
])
def test_bad_set_task_keys_name_the_field(overrides, field, fragment):
    err = config_error(overrides)
    assert err.field == field, str(err)
    assert fragment in str(err), str(err)


def test_good_set_task_keys_are_read():
    from uvms.scenarios.config import load_scenario

    config = load_scenario(overrides=[ROCK, 'obstacle.avoid=["obstacle", "rock", "floor"]', 'obstacle.distance="hull"',
                                      "obstacle.d_min_fixed_point=true", "obstacle.hull_softness_m=0"])
    assert config.obstacle.avoid == ["obstacle", "rock", "floor"] and config.obstacle.d_min_fixed_point
    assert load_scenario(overrides=["obstacle.d_min_evaluated_at_m=0.8"]).obstacle.d_min_evaluated_at_m == 0.8

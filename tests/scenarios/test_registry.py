"""Scenario kinds: a file names its kind (none: docking), the registry builds it, the CLI lists and runs it."""

from __future__ import annotations

import pytest

from uvms.cli import main
from uvms.errors import ConfigError
from uvms.scenarios import SCENARIOS, ScenarioConfig, load_scenario, packaged_path, scenario_from_dict
from uvms.scenarios.station_keeping import StationKeepingConfig


def test_a_file_without_kind_is_docking(tmp_path):
    path = tmp_path / "old.toml"
    path.write_text('name = "old"\n[obstacle]\nradius_m = 0.4\n')
    config = load_scenario(path)
    assert isinstance(config, ScenarioConfig) and config.kind == "docking" and config.obstacle.radius_m == 0.4


def test_kind_selects_the_schema_and_rejects_the_other_kinds_keys():
    assert isinstance(scenario_from_dict({"kind": "station_keeping"}), StationKeepingConfig)
    with pytest.raises(ConfigError) as info:
        scenario_from_dict({"kind": "station_keeping", "ibvs": {"gain": 0.3}})
    assert "ibvs" in str(info.value)


def test_an_unknown_kind_names_the_field_and_the_kinds():
    with pytest.raises(ConfigError) as info:
        scenario_from_dict({"kind": "swimming"})
    assert info.value.field == "kind" and "docking" in str(info.value) and "station_keeping" in str(info.value)


def test_every_packaged_scenario_file_validates_to_its_kind():
    for kind, cls in SCENARIOS.items():
        assert load_scenario(packaged_path(cls.packaged_file)).kind == kind


def test_uvms_scenarios_lists_one_line_each(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for cls in SCENARIOS.values():
        assert sum(cls.packaged_file in line and cls.kind in line for line in lines) == 1
    assert sum("docking-current.toml" in line and "'docking'" in line for line in lines) == 1


def test_every_packaged_file_validates():
    for path in packaged_path("").glob("*.toml"):
        assert load_scenario(path).name == path.stem


def test_uvms_dock_refuses_another_kind(capsys):
    assert main(["dock", "--config", str(packaged_path("station-keeping.toml")), "--quiet"]) == 2
    assert "kind" in capsys.readouterr().err

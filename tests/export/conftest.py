"""A real run folder for the exporter's tests: a 1 s docking run (100 rows), simulated once per session, without
figures."""

from __future__ import annotations

import pytest

pytest.importorskip("rosbags", reason="the ROS 2 export needs the extra 'ros'")


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory):
    from uvms.scenarios import load_scenario, run_scenario

    out = tmp_path_factory.mktemp("run")
    result = run_scenario(load_scenario(overrides=["simulation.duration_s=1"]), out, figures=False, replay=False)
    assert result.summary["status"] == "ok"
    return out

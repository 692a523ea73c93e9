"""Scenarios: one module per kind (a config schema and a small class that builds the parts of the loop), the
registry that finds a kind by the ``kind`` key of its file, and the runner that writes run folders.

Importing this package registers the packaged kinds: ``docking`` (the paper's case study),
``station_keeping`` and ``intervention``.
"""

from uvms.scenarios.base import (
    SCENARIOS,
    Scenario,
    build,
    kind_of,
    load_config,
    packaged_path,
    register,
    scenario_class,
)
from uvms.scenarios.config import ScenarioConfig, load_scenario, scenario_from_dict
from uvms.scenarios.docking import DockingScenario, build_docking
from uvms.scenarios.intervention import InterventionConfig, InterventionScenario
from uvms.scenarios.run import RunResult, run_docking, run_scenario, simulate, summarize, write_run_folder
from uvms.scenarios.station_keeping import StationKeepingConfig, StationKeepingScenario
from uvms.sim.engine import Simulation

__all__ = [
    "SCENARIOS",
    "DockingScenario",
    "InterventionConfig",
    "InterventionScenario",
    "RunResult",
    "Scenario",
    "ScenarioConfig",
    "Simulation",
    "StationKeepingConfig",
    "StationKeepingScenario",
    "build",
    "build_docking",
    "kind_of",
    "load_config",
    "load_scenario",
    "packaged_path",
    "register",
    "run_docking",
    "run_scenario",
    "scenario_class",
    "scenario_from_dict",
    "simulate",
    "summarize",
    "write_run_folder",
]

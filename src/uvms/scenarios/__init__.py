"""The docking scenario: configuration schema, builder, simulation and run folder."""

from uvms.scenarios.config import ScenarioConfig, load_scenario, scenario_from_dict
from uvms.scenarios.docking import DockingSimulation, build_docking
from uvms.scenarios.run import RunResult, run_docking, simulate, summarize, write_run_folder

__all__ = [
    "DockingSimulation",
    "RunResult",
    "ScenarioConfig",
    "build_docking",
    "load_scenario",
    "run_docking",
    "scenario_from_dict",
    "simulate",
    "summarize",
    "write_run_folder",
]

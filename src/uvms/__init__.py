"""uvms: underwater vehicle-manipulator systems.

Exact multibody hydrodynamics (added mass inside the mass matrix), the hierarchical compliance controller with
set-based tasks, image-based visual servoing, and the AIAUV docking case study.

The curated API: ``load_vehicle`` and ``VehicleModel``; ``uvms.dynamics`` (mass_matrix, coriolis_matrix,
damping_matrix, restoring_forces, forward_dynamics, frame_pose, frame_jacobian, ...); ``uvms.control``
(HierarchicalComplianceController, Level, the tasks, SetBasedController); ``load_scenario``, ``run_docking``
(loaded on first use); the errors.
"""

from uvms.errors import ConfigError, DivergenceError, SingularityError, UVMSError, VisibilityError
from uvms.model.vehicle import VehicleModel, load_vehicle

__version__ = "0.1.0"

_LAZY = {"load_scenario": "uvms.scenarios", "run_docking": "uvms.scenarios", "ScenarioConfig": "uvms.scenarios",
         "Simulation": "uvms.scenarios"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'uvms' has no attribute {name!r}")


__all__ = [
    "ConfigError",
    "DivergenceError",
    "ScenarioConfig",
    "Simulation",
    "SingularityError",
    "UVMSError",
    "VehicleModel",
    "VisibilityError",
    "load_scenario",
    "load_vehicle",
    "run_docking",
]

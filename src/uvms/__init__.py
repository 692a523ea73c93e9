"""uvms: underwater vehicle-manipulator systems.

Exact multibody hydrodynamics (added mass inside the mass matrix), the hierarchical compliance controller with
set-based tasks, image-based visual servoing, and the AIAUV docking case study.
"""

from uvms.errors import ConfigError, DivergenceError, SingularityError, UVMSError, VisibilityError
from uvms.model.vehicle import VehicleModel, load_vehicle

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "DivergenceError",
    "SingularityError",
    "UVMSError",
    "VehicleModel",
    "VisibilityError",
    "load_vehicle",
]

"""The hierarchical compliance controller, its tasks and its core numerics (CONTROLLER.md §2-7)."""

from uvms.control.controller import ControlOutput, HierarchicalComplianceController, Level
from uvms.control.hierarchy import (
    Decomposition,
    compact_torque,
    decompose,
    extended_jacobian,
    textbook_extended_jacobian,
    textbook_torque,
)
from uvms.control.tasks import CameraTask, JointTask, SphereDistanceTask, Task, TaskReference

__all__ = [
    "CameraTask",
    "ControlOutput",
    "Decomposition",
    "HierarchicalComplianceController",
    "JointTask",
    "Level",
    "SphereDistanceTask",
    "Task",
    "TaskReference",
    "compact_torque",
    "decompose",
    "extended_jacobian",
    "textbook_extended_jacobian",
    "textbook_torque",
]

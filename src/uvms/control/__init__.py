"""The hierarchical compliance controller, its tasks and its core numerics (docs/controller.md §2–8)."""

from uvms.control.activation import PaperPolicy, RobustPolicy, SmoothPolicy, make_policy
from uvms.control.controller import ControlOutput, HierarchicalComplianceController, Level
from uvms.control.hierarchy import (
    Decomposition,
    compact_torque,
    decompose,
    extended_jacobian,
    textbook_extended_jacobian,
    textbook_torque,
)
from uvms.control.setbased import SetBasedController, SetBasedOutput, SetBasedTask
from uvms.control.tasks import CameraTask, JointTask, RollPitchTask, SphereDistanceTask, Task, TaskReference

__all__ = [
    "PaperPolicy",
    "RobustPolicy",
    "SetBasedController",
    "SetBasedOutput",
    "SetBasedTask",
    "SmoothPolicy",
    "make_policy",
    "CameraTask",
    "ControlOutput",
    "Decomposition",
    "HierarchicalComplianceController",
    "JointTask",
    "Level",
    "RollPitchTask",
    "SphereDistanceTask",
    "Task",
    "TaskReference",
    "compact_torque",
    "decompose",
    "extended_jacobian",
    "textbook_extended_jacobian",
    "textbook_torque",
]

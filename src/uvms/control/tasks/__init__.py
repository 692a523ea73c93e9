"""Tasks of the hierarchy: one per file, on the small :class:`Task` base."""

from uvms.control.tasks.attitude import RollPitchTask
from uvms.control.tasks.base import Task, TaskReference
from uvms.control.tasks.camera import CameraTask
from uvms.control.tasks.distance import SphereDistanceTask
from uvms.control.tasks.joints import JointTask

__all__ = ["CameraTask", "JointTask", "RollPitchTask", "SphereDistanceTask", "Task", "TaskReference"]

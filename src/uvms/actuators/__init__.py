"""The actuator layer: thruster matrix, allocation, saturation, lag."""

from uvms.actuators.allocation import Allocation, FirstOrderLag, ThrusterAllocator
from uvms.actuators.thrusters import actuator_bounds, actuator_limits, actuator_matrix, thruster_wrenches

__all__ = [
    "Allocation", "FirstOrderLag", "ThrusterAllocator", "actuator_bounds", "actuator_limits", "actuator_matrix",
    "thruster_wrenches",
]

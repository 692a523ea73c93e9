"""The whole hull's clearance to a spherical obstacle over a run's log (the paper's measure is the base origin).

Each logged control period's configuration is put through :class:`uvms.geometry.DistanceQuery` with the vehicle's
collision shapes (its file's hull and extra shapes; ``uvms.model.shapes``) against the obstacle sphere: the
smallest signed distance over the run, negative when a shape entered the sphere. About 0.1 s for a 60 s run once
the geometry kernels are compiled; a scenario reports it when asked (``obstacle.report_hull_clearance``).
"""

from __future__ import annotations

import math

import numpy as np

from uvms.geometry import DistanceQuery
from uvms.model.shapes import PlacedShape, Sphere
from uvms.model.vehicle import VehicleModel

STATE_COLUMNS = ("base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz")


def hull_clearance_m(plant: VehicleModel, trajectory, center_m, radius_m: float) -> float:
    """The smallest signed distance of the vehicle's collision shapes to the sphere (``center_m``, ``radius_m``)
    over the logged periods of ``trajectory`` [m]; NaN for a vehicle without shapes or an empty log. Read block
    by block."""
    shapes = tuple(plant.description.shapes)
    if not shapes or len(trajectory) == 0:
        return math.nan
    obstacle = PlacedShape("obstacle", Sphere(float(radius_m)), None, np.eye(3), np.asarray(center_m, dtype=float))
    query = DistanceQuery(plant, shapes, [obstacle])
    columns = STATE_COLUMNS + tuple(f"theta_{i + 1}_rad" for i in range(plant.n_joints))
    closest = math.inf
    for block in trajectory.chunks(columns):
        for row in block:
            closest = min(closest, float(np.min(query(np.ascontiguousarray(row)).distance_m)))
    return closest

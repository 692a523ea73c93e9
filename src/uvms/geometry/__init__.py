"""Geometry: signed distances between the vehicle's shapes and the environment's, with witness points, normals,
Jacobian rows and J̇ζ (docs/geometry.md §1). The shapes themselves are data in :mod:`uvms.model.shapes`.

* :class:`DistanceQuery` — every (vehicle shape, environment shape) pair at one state, with a broad phase;
* :func:`shape_distance` — one pair; :func:`world_distance` — two shapes placed in the world (no vehicle);
* the compiled kernels: :mod:`uvms.geometry.distance` (``pair_distances``, the point Jacobian, J̇ζ) and
  :mod:`uvms.geometry.narrow` (closest features of two shapes).
"""

from uvms.geometry.api import DistanceQuery, PairDistances, ShapeDistance, shape_distance, world_distance

__all__ = ["DistanceQuery", "PairDistances", "ShapeDistance", "shape_distance", "world_distance"]

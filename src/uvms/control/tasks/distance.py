"""The scalar distance task to a sphere (CONTROLLER.md §7): the obstacle-avoidance task of the paper."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvms.control.tasks.base import Task
from uvms.spatial import quat_to_rotation


@dataclass(eq=False)
class SphereDistanceTask(Task):
    """σ = ‖p_o − p_b‖, the distance from the base origin p_b to the centre p_o of a sphere (eq. 23).

    With n̂ = (p_o − p_b)/σ: J = [−n̂ᵀR_b, 0_{1×3}, 0] and J̇ζ = ‖(I − n̂n̂ᵀ)ṗ_b‖²/σ − n̂ᵀR_b(ω × v), ṗ_b = R_b v.
    """

    name: str = "obstacle"
    center_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius_m: float = 0.5

    def __post_init__(self):
        self._center = np.asarray(self.center_m, dtype=float)

    @property
    def dim(self) -> int:
        return 1

    def _geometry(self, q):
        q = np.asarray(q)
        d = self._center - q[0:3]
        sigma = float(np.sqrt(d @ d))
        return sigma, d / sigma, quat_to_rotation(q[3:7])

    def value(self, model, q):
        return np.array([self._geometry(q)[0]])

    def jacobian(self, model, q):
        _, n, R = self._geometry(q)
        J = np.zeros((1, model.nv))
        J[0, 0:3] = -n @ R
        return J

    def compiled(self, model):
        from uvms.control.compiled import SPHERE

        return SPHERE, [], list(self._center)

    def jdot_zeta(self, model, q, zeta):
        sigma, n, R = self._geometry(q)
        v, w = np.asarray(zeta[0:3]), np.asarray(zeta[3:6])
        p_dot = R @ v
        tangential = p_dot - n * (n @ p_dot)
        return np.array([tangential @ tangential / sigma - n @ (R @ np.cross(w, v))])

    def rate(self, model, q, zeta) -> float:
        """σ̇ = J ζ."""
        return float((self.jacobian(model, q) @ zeta)[0])

"""The scalar distance task to a sphere (docs/controller.md §7): the obstacle-avoidance task of the paper."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvms.control.tasks.base import ScalarDistanceTask
from uvms.spatial import jit, quat_to_rotation


@jit
def sphere_distance_kinematics(center, q, zeta):
    """(σ, J (nv,), J̇ζ) of the distance from the base origin to ``center`` (docs/controller.md §7)."""
    d0, d1, d2 = center[0] - q[0], center[1] - q[1], center[2] - q[2]
    sigma = (d0 * d0 + d1 * d1 + d2 * d2) ** 0.5
    n = np.empty(3)
    n[0], n[1], n[2] = d0 / sigma, d1 / sigma, d2 / sigma
    R = quat_to_rotation(q[3:7])
    J = np.zeros(zeta.shape[0])
    for c in range(3):
        J[c] = -(n[0] * R[0, c] + n[1] * R[1, c] + n[2] * R[2, c])
    v0, v1, v2, w0, w1, w2 = zeta[0], zeta[1], zeta[2], zeta[3], zeta[4], zeta[5]
    x0, x1, x2 = w1 * v2 - w2 * v1, w2 * v0 - w0 * v2, w0 * v1 - w1 * v0  # ω × v
    pd = np.empty(3)  # ṗ_b = R_b v
    along = 0.0  # n̂ᵀṗ_b
    rotated = 0.0  # n̂ᵀR_b(ω × v)
    for r in range(3):
        pd[r] = R[r, 0] * v0 + R[r, 1] * v1 + R[r, 2] * v2
        along += n[r] * pd[r]
        rotated += n[r] * (R[r, 0] * x0 + R[r, 1] * x1 + R[r, 2] * x2)
    t0, t1, t2 = pd[0] - n[0] * along, pd[1] - n[1] * along, pd[2] - n[2] * along
    jdz = (t0 * t0 + t1 * t1 + t2 * t2) / sigma - rotated
    return sigma, J, jdz


@dataclass(eq=False)
class SphereDistanceTask(ScalarDistanceTask):
    """σ = ‖p_o − p_b‖, the distance from the base origin p_b to the centre p_o of a sphere (eq. 23).

    With n̂ = (p_o − p_b)/σ: J = [−n̂ᵀR_b, 0_{1×3}, 0] and J̇ζ = ‖(I − n̂n̂ᵀ)ṗ_b‖²/σ − n̂ᵀR_b(ω × v), ṗ_b = R_b v.
    """

    quantity = ("distance", "m")
    name: str = "obstacle"
    center_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius_m: float = 0.5

    def __post_init__(self):
        self._center = np.asarray(self.center_m, dtype=float)

    def kinematics(self, model, q, zeta):
        sigma, J, jdz = sphere_distance_kinematics(self._center, np.asarray(q, dtype=float),
                                                   np.asarray(zeta, dtype=float))
        return np.array([sigma]), J.reshape(1, -1), np.array([jdz])

    def compiled(self, model):
        from uvms.control.compiled import SPHERE

        return SPHERE, [], list(self._center)

    def rate(self, model, q, zeta) -> float:
        """σ̇ = J ζ."""
        return float((self.jacobian(model, q) @ zeta)[0])

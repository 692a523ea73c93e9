"""The camera (end-effector) task: 6-D, camera-frame body Jacobian (docs/controller.md §8)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvms import dynamics
from uvms.control.tasks.base import Task, TaskReference
from uvms.spatial import rotation_log


@dataclass(eq=False)
class CameraTask(Task):
    """x_c: the pose of the camera frame; ẋ_c = J_c ζ is the camera twist **in the camera frame** (v, ω).

    The task is the body Jacobian of the camera frame, J_c = [Ad_{T_bc⁻¹}, J^c_arm(θ)], so an IBVS velocity
    ν_c (camera frame) is directly its velocity reference (the frame gap of the paper, §8).

    * velocity-reference mode (the paper's IBVS use): K = 0 and no position reference, so x̃_c ≡ 0.
    * pose-regulation mode: give ``TaskReference(position=T_world_camera_des (4×4))``; the error is the body-frame
      pose error x̃ = [R_cᵀ(p_c − p_d); log(R_dᵀ R_c)], whose derivative is J_c ζ to first order at x̃ = 0.
    """

    name: str = "camera"
    frame: str = "camera"

    @property
    def dim(self) -> int:
        return 6

    def value(self, model, q):
        """Camera position (world) and rotation vector of R_world_camera."""
        T = dynamics.frame_pose(model, q, self.frame)
        return np.concatenate([T[:3, 3], rotation_log(T[:3, :3])])

    def jacobian(self, model, q):
        return dynamics.frame_jacobian(model, q, self.frame)

    def compiled(self, model):
        from uvms.control.compiled import FRAME

        return FRAME, [model.frame_index(self.frame)], []

    def jdot_zeta(self, model, q, zeta):
        return dynamics.frame_jacobian_derivative(model, q, zeta, self.frame)[1]

    def error(self, model, q, reference: TaskReference | None):
        if reference is None or reference.position is None:
            return np.zeros(6)
        T = dynamics.frame_pose(model, q, self.frame)
        T_des = np.asarray(reference.position, dtype=float)
        R, p, R_d, p_d = T[:3, :3], T[:3, 3], T_des[:3, :3], T_des[:3, 3]
        return np.concatenate([R.T @ (p - p_d), rotation_log(R_d.T @ R)])

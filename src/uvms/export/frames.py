"""uvms's frames (NED world, FRD bodies) as ROS's (ENU world, FLU bodies; REP 103), for arrays of poses.

REP 103 ("Standard Units of Measure and Coordinate Conventions") puts a world frame x east, y north, z up (ENU) and
a body frame x forward, y left, z up (FLU); uvms uses NED and FRD (Fossen 2021, §2.1). Two proper rotations map
one onto the other, each its own inverse:

* the world: ``R_ENU_NED`` swaps x and y and flips z, so p_enu = R_ENU_NED p_ned;
* a body: ``R_FRD_FLU`` = Rx(π) = diag(1, −1, −1), the map of :mod:`uvms.model.urdf_frames` (the URDF's link
  frames are uvms's turned by π about x).

A pose of a body in the world therefore converts as T_enu_flu = T_ENU_NED · T_ned_frd · T_FRD_FLU: R_enu_flu =
R_ENU_NED R_ned_frd R_FRD_FLU, p_enu = R_ENU_NED p_ned. A pose between two bodies (a joint's) as R_flu = F R_frd F,
p_flu = F p_frd. A frame that is neither (the camera's optical frame, an environment shape's own frame) keeps its
axes: only the world side changes, R_enu_x = R_ENU_NED R_ned_x.

Every function takes stacks of poses, (..., 3, 3) and (..., 3), so a whole log converts at once.
"""

from __future__ import annotations

import numpy as np

from uvms.model.urdf_frames import F as R_FRD_FLU

R_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""NED to ENU coordinates: x_enu = y_ned (east), y_enu = x_ned (north), z_enu = −z_ned (up); its own inverse."""

__all__ = [
    "R_ENU_NED",
    "R_FRD_FLU",
    "body_pose_enu_flu",
    "frame_pose_enu",
    "quaternions_xyzw",
    "relative_pose_flu",
    "vector_enu",
]


def vector_enu(v_ned) -> np.ndarray:
    """Points or directions (..., 3) in the NED world, in ENU coordinates."""
    return np.asarray(v_ned, dtype=float) @ R_ENU_NED.T


def frame_pose_enu(R_ned_x, p_ned) -> tuple[np.ndarray, np.ndarray]:
    """Poses (..., 3, 3), (..., 3) of a frame x in the NED world, in the ENU world (x's own axes kept)."""
    return R_ENU_NED @ np.asarray(R_ned_x, dtype=float), vector_enu(p_ned)


def body_pose_enu_flu(R_ned_frd, p_ned) -> tuple[np.ndarray, np.ndarray]:
    """Poses of an FRD body in the NED world as poses of its FLU frame in the ENU world: T_enu_flu."""
    return R_ENU_NED @ np.asarray(R_ned_frd, dtype=float) @ R_FRD_FLU, vector_enu(p_ned)


def relative_pose_flu(R_ned_a, p_ned_a, R_ned_b, p_ned_b) -> tuple[np.ndarray, np.ndarray]:
    """T_a_b of two FRD bodies a and b given in the NED world, between their FLU frames: R = F Rₐᵀ R_b F,
    p = F Rₐᵀ (p_b − pₐ)."""
    R_a_T = np.swapaxes(np.asarray(R_ned_a, dtype=float), -1, -2)
    R_frd = R_a_T @ np.asarray(R_ned_b, dtype=float)
    p_frd = (R_a_T @ (np.asarray(p_ned_b, dtype=float) - np.asarray(p_ned_a, dtype=float))[..., None])[..., 0]
    return R_FRD_FLU @ R_frd @ R_FRD_FLU, p_frd @ R_FRD_FLU.T


def quaternions_xyzw(R) -> np.ndarray:
    """Unit quaternions (..., 4) as (x, y, z, w), ROS's ``geometry_msgs/Quaternion`` order, of rotation matrices
    (..., 3, 3), each from the largest of w², x², y², z² (no division by a small number), with w ≥ 0."""
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    trace = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    case = np.stack([trace, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1).argmax(axis=1)
    q = np.empty((len(R), 4))
    w = case == 0
    s = 2.0 * np.sqrt(np.maximum(1.0 + trace[w], 0.0))
    q[w] = np.stack([(R[w, 2, 1] - R[w, 1, 2]) / s, (R[w, 0, 2] - R[w, 2, 0]) / s, (R[w, 1, 0] - R[w, 0, 1]) / s,
                     0.25 * s], axis=1)
    for i in range(3):  # x, y or z the largest
        j, k = (i + 1) % 3, (i + 2) % 3
        c = case == i + 1
        s = 2.0 * np.sqrt(np.maximum(1.0 + R[c, i, i] - R[c, j, j] - R[c, k, k], 0.0))
        q[c, i] = 0.25 * s
        q[c, j] = (R[c, j, i] + R[c, i, j]) / s
        q[c, k] = (R[c, k, i] + R[c, i, k]) / s
        q[c, 3] = (R[c, k, j] - R[c, j, k]) / s
    q *= np.where(q[:, 3:] < 0.0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(*shape, 4)

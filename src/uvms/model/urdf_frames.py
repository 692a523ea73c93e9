"""URDF's frames and uvms's, and the conversion between them (both directions are the same map).

URDF, ROS and Gazebo use FLU body frames (x forward, y left, z up; REP 103) and a z-up world; uvms uses FRD body
frames (x forward, y right, z down) and NED (Fossen 2021, §2.1). Every link frame of uvms is the URDF link frame
turned by π about its x axis, F = Rx(π) = diag(1, −1, −1), a proper rotation that is its own inverse:

* a point or a direction: p = F p';
* a rotation between two converted frames (a joint's origin, a fixed frame): R = F R' F;
* a 3×3 inertia: I = F I' F;
* a 6×6 matrix on twists and wrenches (added mass, damping): A = T A' T with T = diag(F, F) =
  diag(1, −1, −1, 1, −1, −1) (the similarity transform of the frame change);
* per-DOF quadratic damping −d_k |ν_k| ν_k: unchanged (each ν_k and its force change sign together);
* a joint angle: unchanged (its axis is converted, a = F a').

URDF's roll-pitch-yaw is about fixed axes, R = Rz(yaw) Ry(pitch) Rx(roll).
"""

from __future__ import annotations

import math

import numpy as np

F = np.diag([1.0, -1.0, -1.0])
T6 = np.diag([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


def point(p) -> np.ndarray:
    """A point or direction, FLU ↔ FRD."""
    return F @ np.asarray(p, dtype=float)


def rotation(R) -> np.ndarray:
    """A rotation between two converted frames, FLU ↔ FRD."""
    return F @ np.asarray(R, dtype=float) @ F


def inertia(I) -> np.ndarray:
    """A 3×3 inertia, FLU ↔ FRD."""
    return F @ np.asarray(I, dtype=float) @ F


def matrix6(A) -> np.ndarray:
    """A 6×6 matrix on (linear, angular) twists and wrenches, FLU ↔ FRD."""
    return T6 @ np.asarray(A, dtype=float) @ T6


def rpy_to_rotation(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's ``<origin rpy>``)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def rotation_to_rpy(R) -> tuple[float, float, float]:
    """(roll, pitch, yaw) with :func:`rpy_to_rotation` (rpy) = R; at pitch = ±π/2 the yaw is 0."""
    R = np.asarray(R, dtype=float)
    cos_pitch = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cos_pitch)
    if cos_pitch < 1e-12:
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def twist_map(R, p) -> np.ndarray:
    """Ad_{T⁻¹} for T = (R, p), the pose of a frame in its parent: a parent twist (linear, angular) to the frame's,
    [[Rᵀ, −Rᵀ S(p)], [0, Rᵀ]]."""
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    S = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    X = np.zeros((6, 6))
    X[:3, :3] = R.T
    X[:3, 3:] = -R.T @ S
    X[3:, 3:] = R.T
    return X

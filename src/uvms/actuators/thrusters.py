"""The configuration-dependent actuator matrix: thruster forces and joint torques to generalized forces.

A thruster k on body b at r_k with unit direction d_k (body frame) applies the wrench B_k = [d_k; r_k × d_k]
f_k on body b, i.e. the generalized force J_bᵀ B_k f_k (docs/vehicle-model.md §2.3). Joint servos act on their own
coordinate. Stacking: τ = B(q) u with u = [f_1 … f_7, τ_joint,1 … τ_joint,8].
"""

from __future__ import annotations

import numpy as np

from uvms.dynamics.kernels import body_jacobians, relative_rotations_into
from uvms.model.vehicle import VehicleModel
from uvms.spatial import jit


def thruster_wrenches(model: VehicleModel) -> tuple[np.ndarray, np.ndarray]:
    """(bodies (n_thrusters,), unit wrenches (n_thrusters, 6)) of every thruster in its body frame."""
    ts = model.description.thrusters
    bodies = np.array([t.link for t in ts], dtype=np.int64)
    wrenches = np.array([np.concatenate([t.direction, np.cross(t.position_m, t.direction)]) for t in ts])
    return bodies, wrenches.reshape(len(ts), 6)


@jit
def actuator_matrix_kernel(body, ints, q, thruster_body, thruster_wrench):
    nv = q.shape[0] - 1
    n_thr = thruster_body.shape[0]
    n_joints = nv - 6
    R_rel = np.empty((ints[0], 3, 3))
    relative_rotations_into(body, ints, q, R_rel)
    J, _ = body_jacobians(body, ints, R_rel, np.zeros(nv), False)
    B = np.zeros((nv, n_thr + n_joints))
    for k in range(n_thr):
        b = thruster_body[k]
        for c in range(nv):
            s = 0.0
            for r in range(6):
                s += J[b, c, r] * thruster_wrench[k, r]
            B[c, k] = s
    for j in range(n_joints):
        B[6 + j, n_thr + j] = 1.0
    return B


def actuator_matrix(model: VehicleModel, q) -> np.ndarray:
    """B(q) (nv × (n_thrusters + n_joints)) with τ = B(q) u."""
    body, _, ints, _ = model.arrays
    bodies, wrenches = thruster_wrenches(model)
    return actuator_matrix_kernel(body, ints, np.ascontiguousarray(q, dtype=float), bodies, wrenches)


def actuator_bounds(model: VehicleModel) -> np.ndarray:
    """(2, n_actuators): row 0 the largest positive command, row 1 the magnitude of the most negative one, so that
    −bounds[1] ≤ u ≤ bounds[0]: a thruster's forward and reverse thrust limits [N] (equal when symmetric), then
    the joint torque limits [N m] (symmetric)."""
    torque = model.joint_torque_limits_Nm
    return np.vstack([np.concatenate([model.thrust_limits_N, torque]),
                      np.concatenate([model.reverse_thrust_limits_N, torque])])


def actuator_limits(model: VehicleModel) -> np.ndarray:
    """One bound per actuator, the smaller of its two directions: |u| ≤ this is feasible in both (the scale of
    the allocation's weights W = diag(1/u_max²)); thrust limits [N] then joint torque limits [N m]."""
    return actuator_bounds(model).min(axis=0)

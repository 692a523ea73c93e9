"""The log's columns: their names (units in the names) and the small writers that fill a row's slices.

Each part of the loop declares the columns it logs (its ``columns``) and writes them into
its slice of the period's row; the row is the parts' slices in the loop's order. The names are built here, so
that every part names the same quantity the same way; the writers are the jitted pieces the parts' log stages
share (the state, a frame's pose against a target, image features, a twist).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uvms.dynamics.kernels import frame_pose_kernel
from uvms.spatial import jit, quat_to_rotation, rotation_log, rotation_to_rpy

TWIST_AXES = ("vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s", "wz_rad_s")


def expand(prefix: str, n: int, unit: str = "") -> list[str]:
    """[prefix_1_unit, …, prefix_n_unit]."""
    suffix = f"_{unit}" if unit else ""
    return [f"{prefix}_{i + 1}{suffix}" for i in range(n)]


def state_columns(n_joints: int) -> list[str]:
    """Time, base pose (position, roll-pitch-yaw, quaternion), joint angles, base twist, joint rates."""
    return (["t_s", "base_x_m", "base_y_m", "base_z_m", "base_roll_rad", "base_pitch_rad", "base_yaw_rad",
             "base_qw", "base_qx", "base_qy", "base_qz"] + expand("theta", n_joints, "rad")
            + ["base_u_m_s", "base_v_m_s", "base_w_m_s", "base_p_rad_s", "base_q_rad_s", "base_r_rad_s"]
            + expand("theta_dot", n_joints, "rad_s"))


def frame_pose_columns(name: str) -> list[str]:
    """A frame's position and its position and attitude error against a target pose."""
    return [f"{name}_x_m", f"{name}_y_m", f"{name}_z_m", f"{name}_position_error_m", f"{name}_attitude_error_deg"]


def feature_columns(n_points: int) -> list[str]:
    """‖p − p*‖ and the image features (normalized coordinates) of ``n_points`` points."""
    out = ["feature_error_norm"]
    for i in range(n_points):
        out += [f"feature_u_{i + 1}", f"feature_v_{i + 1}"]
    return out


def detection_columns(n_points: int) -> list[str]:
    """What a camera sampled by frames logs beside the exact projection: ‖p_m − p*‖ of its measurement, the last
    frame's detected features (NaN where missed), how many markers it found, and the measurement's age [s]."""
    out = ["measured_error_norm"]
    for i in range(n_points):
        out += [f"detected_u_{i + 1}", f"detected_v_{i + 1}"]
    return out + ["markers_detected", "frame_age_s"]


def twist_columns(name: str) -> list[str]:
    return [f"{name}_{axis}" for axis in TWIST_AXES]


def set_task_columns(names: Sequence[str], quantities: Sequence[tuple[str, str]]) -> list[str]:
    """Per set task its value, rate, acceleration prior and activity; the excluded joint of each slot; the blend."""
    out = []
    for name, (quantity, unit) in zip(names, quantities):
        u = f"_{unit}" if unit else ""
        rate = f"_{unit}_s" if unit else "_per_s"
        acc = f"_{unit}_s2" if unit else "_per_s2"
        out += [f"{name}_{quantity}{u}", f"{name}_{quantity}_rate{rate}", f"{name}_prior_acceleration{acc}",
                f"{name}_task_active"]
    out += ["excluded_joint" + ("" if i == 0 else f"_{i + 1}") for i in range(len(names))]
    return out + ["blend_alpha"] if names else out


def observer_columns(n_joints: int) -> list[str]:
    """τ̂_ext of a momentum observer (base wrench in the base frame, joint torques) and the freeze flag."""
    base = [f"tau_ext_{c}" for c in ("fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm")]
    return base + expand("tau_ext_joint", n_joints, "Nm") + ["compensation_frozen"]


def actuator_columns(n_thrusters: int, n_joints: int) -> list[str]:
    return expand("thrust", n_thrusters, "N") + expand("joint_torque", n_joints, "Nm") + ["saturated"]


def contact_columns(bodies: Sequence[str]) -> list[str]:
    """Per environment body: the hull's smallest distance to it, the magnitude of its contact force on the
    vehicle, the force (world NED) and its centre of pressure (world NED; NaN without contact): the contact
    points weighted by their normal forces."""
    out = []
    for name in bodies:
        out += [f"{name}_clearance_m", f"{name}_contact_force_N"]
        out += [f"{name}_contact_f{a}_N" for a in "xyz"] + [f"{name}_contact_{a}_m" for a in "xyz"]
    return out


def probe_columns() -> list[str]:
    return ["probe_axial_m", "probe_y_m", "probe_z_m", "probe_radial_m", "latch_force_error_N"]


# --- writers (jitted) ------------------------------------------------------------------------------------------
@jit
def state_into(row, o, t, q, zeta):
    """The state columns at ``row[o:]``; returns the next offset."""
    nq, nv = q.shape[0], zeta.shape[0]
    row[o] = t
    rpy = rotation_to_rpy(quat_to_rotation(q[3:7]))
    for j in range(3):
        row[o + 1 + j] = q[j]
        row[o + 4 + j] = rpy[j]
    for j in range(3, nq):  # the quaternion, then the joint angles
        row[o + 4 + j] = q[j]
    o += 4 + nq
    for j in range(nv):
        row[o + j] = zeta[j]
    return o + nv


@jit
def frame_pose_into(row, o, body, frames, ints, q, frame, T_target):
    """Position of ``frame`` at q, ‖p − p_target‖ [m] and the angle of R_targetᵀR [deg] at ``row[o:o+5]``."""
    R, pf = frame_pose_kernel(body, frames, ints, q, frame)
    d = 0.0
    for j in range(3):
        row[o + j] = pf[j]
        d += (pf[j] - T_target[j, 3]) ** 2
    row[o + 3] = math.sqrt(d)
    E = np.empty((3, 3))  # R_targetᵀ R
    for r in range(3):
        for c in range(3):
            E[r, c] = T_target[0, r] * R[0, c] + T_target[1, r] * R[1, c] + T_target[2, r] * R[2, c]
    phi = rotation_log(E)
    row[o + 4] = math.degrees(math.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2))
    return o + 5


@jit
def distance_into(row, o, x, x_ref):
    """‖x − x_ref‖ at ``row[o]``; returns the next offset."""
    e = 0.0
    for j in range(x.shape[0]):
        e += (x[j] - x_ref[j]) ** 2
    row[o] = math.sqrt(e)
    return o + 1


@jit
def features_into(row, o, p, p_star):
    """‖p − p*‖ and p at ``row[o:]``; returns the next offset."""
    return copy_into(row, distance_into(row, o, p, p_star), p)


@jit
def copy_into(row, o, x):
    """x at ``row[o:]``; returns the next offset."""
    for j in range(x.shape[0]):
        row[o + j] = x[j]
    return o + x.shape[0]


@jit
def criteria_met(row, columns, thresholds):
    """Whether every logged value ``row[columns[i]]`` is below ``thresholds[i]`` (the events of a mission, e.g.
    docked)."""
    for i in range(columns.shape[0]):
        if not row[columns[i]] < thresholds[i]:
            return False
    return True

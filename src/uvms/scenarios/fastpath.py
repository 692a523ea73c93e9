"""The docking loop in compiled code, for the control periods that need no decision of the set-based layer.

Most control periods of a docking run keep the hierarchy as it is: the obstacle task stays inactive (Algorithm 1
says so), no blend is in progress, the markers stay in the image. :func:`inactive_chunk_kernel` runs a chunk of
such periods in one call, with the same kernels that the Python step of
:class:`~uvms.scenarios.docking.DockingSimulation` calls one by one: the camera pose and projection, IBVS and its
filtered derivative, the compiled controller step of the inactive mode, the acceleration prior and the shared
activation test (:func:`uvms.control.activation.may_be_inactive`), allocation, the RK4 substeps, the log row
(:func:`fill_log_row`), the divergence and docking checks.

The kernel stops *before* any period that needs more: the policy wants the set task active, a marker leaves the
image, the interaction matrix is rank deficient, a level is singular, or the state diverges. Nothing of that period
is committed; the Python step redoes it (and switches the mode, or raises the error with its message), so both
paths take the same decisions. ``tests/scenarios/test_fastpath.py`` compares them on whole runs.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.actuators.allocation import allocate_kernel, lag_step
from uvms.actuators.thrusters import actuator_matrix_kernel
from uvms.control.activation import may_be_inactive
from uvms.control.compiled import controller_step_kernel
from uvms.control.linalg import dot, matvec
from uvms.control.tasks.distance import sphere_distance_kinematics
from uvms.dynamics.kernels import forward_dynamics_kernel, frame_pose_kernel
from uvms.sim.integrator import rk4_rollout_path_kernel
from uvms.spatial import jit, quat_to_rotation, rotation_log, rotation_to_rpy
from uvms.vision.camera import _project_and_check
from uvms.vision.ibvs import _ibvs_twist, filtered_derivative_step

COMPLETED, NEEDS_PYTHON, DOCKED = 0, 1, 2  # why a chunk ended


@jit
def fill_log_row(row, t, q, zeta, R_wc, p_wc, T_docked, p, p_star, nu_c, obstacle, active, excluded, blend, u,
                 saturated, sigma_camera, sigma_joints):
    """One row of ``trajectory.csv`` in the order of :func:`~uvms.scenarios.docking.trajectory_columns` (both
    loops log through it)."""
    nq, nv, m, nu = q.shape[0], zeta.shape[0], p.shape[0], u.shape[0]
    row[0] = t
    rpy = rotation_to_rpy(quat_to_rotation(q[3:7]))
    for j in range(3):
        row[1 + j] = q[j]
        row[4 + j] = rpy[j]
    for j in range(3, nq):  # quaternion, then the joint angles
        row[4 + j] = q[j]
    k = 4 + nq
    for j in range(nv):
        row[k + j] = zeta[j]
    k += nv
    d = 0.0
    for j in range(3):
        row[k + j] = p_wc[j]
        d += (p_wc[j] - T_docked[j, 3]) ** 2
    row[k + 3] = math.sqrt(d)  # camera position error [m]
    E = np.empty((3, 3))  # R_dockedᵀ R_wc
    for r in range(3):
        for c in range(3):
            E[r, c] = T_docked[0, r] * R_wc[0, c] + T_docked[1, r] * R_wc[1, c] + T_docked[2, r] * R_wc[2, c]
    phi = rotation_log(E)
    row[k + 4] = math.degrees(math.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2))  # attitude error [deg]
    e = 0.0
    for j in range(m):
        e += (p[j] - p_star[j]) ** 2
        row[k + 6 + j] = p[j]
    row[k + 5] = math.sqrt(e)  # feature error norm
    k += 6 + m
    for j in range(6):
        row[k + j] = nu_c[j]
    for j in range(3):
        row[k + 6 + j] = obstacle[j]
    row[k + 9] = active
    row[k + 10] = excluded
    row[k + 11] = blend
    k += 12
    for j in range(nu):
        row[k + j] = u[j]
    k += nu
    row[k] = saturated
    row[k + 1] = sigma_camera
    row[k + 2] = sigma_joints


@jit
def docking_criteria_met(row, columns, criteria):
    """Whether a logged row meets the docking criteria: the values in ``columns`` (feature error, camera position
    error, camera attitude error) below ``criteria`` (both loops check through it)."""
    return row[columns[0]] < criteria[0] and row[columns[1]] < criteria[1] and row[columns[2]] < criteria[2]


@jit
def state_speeds(q, zeta):
    """(finite, base speed ‖v‖ [m/s], largest rate max|ζ_{3:}|): what the divergence check compares."""
    finite = True
    for j in range(q.shape[0]):
        finite = finite and math.isfinite(q[j])
    rate = 0.0
    for j in range(zeta.shape[0]):
        finite = finite and math.isfinite(zeta[j])
        if j >= 3:
            rate = max(rate, abs(zeta[j]))
    return finite, math.sqrt(zeta[0] ** 2 + zeta[1] ** 2 + zeta[2] ** 2), rate


@jit
def closest_distance(center, q, path):
    """The smallest distance from ``center`` to the base position of q and to the positions of ``path``."""
    closest = math.sqrt((q[0] - center[0]) ** 2 + (q[1] - center[1]) ** 2 + (q[2] - center[2]) ** 2)
    for s in range(path.shape[0]):
        closest = min(closest, math.sqrt((path[s, 0] - center[0]) ** 2 + (path[s, 1] - center[1]) ** 2
                                         + (path[s, 2] - center[2]) ** 2))
    return closest


@jit
def inactive_chunk_kernel(k0, n_max, period, dt, substeps,
                          plant_body, plant_frames, plant_ints, plant_vc, camera_frame,
                          body, frames, ints, vc,
                          intrinsics, markers_world, noise, noise_scale,
                          ibvs_code, ibvs_floats, p_star, Z_star,
                          filter_state, filter_last, filter_y,
                          kinds, args, joint_list, task_floats, offsets, x_des, pose_des, has_position,
                          K, D_K, fd_step, exact, sigma_bound, camera_rows, sigma_columns,
                          set_task, policy, switch_time,
                          thruster_body, thruster_wrench, w_inv, limits, scale, lag_alpha, lag_state,
                          limits_divergence, stop_when_docked, criteria, settle, criteria_columns, counters,
                          T_docked, q, zeta, rows):
    """Up to ``n_max`` control periods from step ``k0`` with the set task inactive; see the module docstring.

    ``set_task`` = [has task, centre (3), lower, upper]; ``policy`` = the activation parameters;
    ``filter_state`` = [τ, t of the last sample]; ``lag_state`` the actuator outputs of a thruster lag (an empty
    ``lag_alpha``: no lag); ``counters`` = [saturated steps, control steps, docked-for
    count, closest base-obstacle distance]. q, ζ, the filter and the counters are updated in place for every
    committed period; the rows go to ``rows``. Returns (committed periods, COMPLETED | NEEDS_PYTHON | DOCKED).
    """
    nv = zeta.shape[0]
    r = offsets.shape[0] - 1
    fx, fy, cx, cy, width, height, margin, min_depth = (intrinsics[0], intrinsics[1], intrinsics[2],
                                                         intrinsics[3], intrinsics[4], intrinsics[5],
                                                         intrinsics[6], intrinsics[7])
    n_markers = markers_world.shape[0]
    xd_des = np.zeros(nv)
    xdd_des = np.zeros(nv)
    out = np.empty(5 * nv + r + 1)
    nu_c = np.empty(6)
    y_new = np.empty(6)
    last_new = np.empty(6)
    obstacle = np.full(3, np.nan)
    T_wc = np.eye(4)
    center = set_task[1:4]
    for i in range(n_max):
        t = (k0 + i) * period
        # sense: camera pose, markers, IBVS and its filtered derivative
        R_wc, p_wc = frame_pose_kernel(plant_body, plant_frames, plant_ints, q, camera_frame)
        for r in range(3):
            for c in range(3):
                T_wc[r, c] = R_wc[r, c]
            T_wc[r, 3] = p_wc[r]
        _, xy, _, depth, kind, _ = _project_and_check(T_wc, markers_world, fx, fy, cx, cy, width, height, margin,
                                                      min_depth)
        if kind != 0:
            return i, NEEDS_PYTHON
        p = xy.reshape(-1).copy()
        if noise_scale[0] > 0.0 or noise_scale[1] > 0.0:
            for m in range(n_markers):
                p[2 * m] += noise_scale[0] * noise[i, m, 0]
                p[2 * m + 1] += noise_scale[1] * noise[i, m, 1]
        solved, _ = _ibvs_twist(ibvs_code, p, depth, p_star, Z_star, ibvs_floats[0], ibvs_floats[1] != 0.0,
                                ibvs_floats[2], ibvs_floats[3], ibvs_floats[4], ibvs_floats[5], ibvs_floats[6],
                                nu_c)
        if not solved:
            return i, NEEDS_PYTHON
        h = t - filter_state[1]
        for j in range(6):
            y_new[j] = filter_y[j]
            last_new[j] = filter_last[j]
        if h > 0.0:
            filtered_derivative_step(y_new, last_new, h, filter_state[0], nu_c)
        # control: the inactive hierarchy, then the activation test on its acceleration prior
        for j in range(6):
            xd_des[camera_rows[0] + j] = nu_c[j]
            xdd_des[camera_rows[0] + j] = y_new[j]
        controller_step_kernel(body, frames, ints, vc, q, zeta, kinds, args, joint_list, task_floats, offsets,
                               x_des, pose_des, has_position, xd_des, xdd_des, K, D_K, fd_step, exact,
                               sigma_bound, out)
        if out[5 * nv + r] >= 0.0:
            return i, NEEDS_PYTHON
        tau = out[0:nv].copy()
        if set_task[0] != 0.0:
            sigma, J, jdz = sphere_distance_kinematics(center, q, zeta)
            zeta_dot = forward_dynamics_kernel(body, ints, vc, q, zeta, tau)
            sd = dot(J, zeta)
            sdd = dot(J, zeta_dot) + jdz
            if not may_be_inactive(int(policy[0]), policy[1], policy[2], policy[3], policy[4], sigma, sd, sdd,
                                   False, t - switch_time, set_task[4], set_task[5]):
                return i, NEEDS_PYTHON
            obstacle[0], obstacle[1], obstacle[2] = sigma, sd, sdd
        # actuate and integrate
        B = actuator_matrix_kernel(plant_body, plant_ints, q, thruster_body, thruster_wrench)
        _, u, applied, saturated, _ = allocate_kernel(B, tau, w_inv, limits, scale)
        if lag_alpha.shape[0] > 0:  # the actuators follow the command through the lag: B(q) u_lagged
            u_cmd = u
            u = lag_state.copy()
            lag_step(u, u_cmd, lag_alpha)
            applied = matvec(B, u)
        q_next, zeta_next, path = rk4_rollout_path_kernel(plant_body, plant_ints, plant_vc, q, zeta, applied, dt,
                                                          substeps)
        finite, speed, rate = state_speeds(q_next, zeta_next)
        if not finite or speed > limits_divergence[0] or rate > limits_divergence[1]:
            return i, NEEDS_PYTHON
        # commit the period
        any_saturated = False
        for j in range(saturated.shape[0]):
            any_saturated = any_saturated or saturated[j]
        row = rows[i]
        fill_log_row(row, t, q, zeta, R_wc, p_wc, T_docked, p, p_star, nu_c, obstacle, 0.0, 0.0, 1.0, u,
                     1.0 if any_saturated else 0.0,
                     out[5 * nv + sigma_columns[0]] if sigma_columns[0] >= 0 else np.nan,
                     out[5 * nv + sigma_columns[1]] if sigma_columns[1] >= 0 else np.nan)
        if set_task[0] != 0.0:
            counters[3] = min(counters[3], closest_distance(center, q, path))
        for j in range(6):
            filter_y[j] = y_new[j]
            filter_last[j] = last_new[j]
        if lag_alpha.shape[0] > 0:
            for j in range(u.shape[0]):
                lag_state[j] = u[j]
        filter_state[1] = t
        counters[0] += 1.0 if any_saturated else 0.0
        counters[1] += 1.0
        for j in range(q.shape[0]):
            q[j] = q_next[j]
        for j in range(nv):
            zeta[j] = zeta_next[j]
        if stop_when_docked:
            counters[2] = counters[2] + 1.0 if docking_criteria_met(row, criteria_columns, criteria) else 0.0
            if counters[2] > settle:
                return i + 1, DOCKED
    return n_max, COMPLETED

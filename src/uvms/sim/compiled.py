"""The closed loop in compiled code: one kernel that interprets a loop described as data.

Most control periods of a run need no decision: the set-based layer keeps the hierarchy as it is (every set task
may stay inactive, no blend in progress), the markers stay in the image, nothing diverges. :func:`run_chunk` runs
a chunk of such periods in one call for any loop built from the built-in parts, each given as a small tuple of
arrays (:meth:`uvms.sim.engine.Simulation.compiled_loop` assembles them from the parts' ``compiled`` forms):

* ``plant`` = (body, frames, ints, current, dt, substeps, contact): the plant model, its RK4 substeps and its
  contact with the environment (:func:`uvms.geometry.contact.plant_period`; ``contact_acc`` accumulates it);
* ``model`` = (body, frames, ints, current): the controller's model;
* ``sensor`` = (code, frame, intrinsics, markers, noise scale, IBVS code, IBVS floats, p*, Z*, route row,
  options [T_f, κ]): ``NO_SENSOR``, or ``CAMERA_IBVS`` — the camera on ``frame`` projects the markers, IBVS
  (with integral action when κ = k_I/λ > 0) turns the features into a twist and its filtered derivative, which are
  added to the velocity and acceleration references of the rows from ``route row`` on, and the features are
  low-passed with T_f for the log; ``sensor_state`` = (filter [τ, t_last, t of the last measurement], last sample,
  estimate, [p_f; ∫(p* − p) dt]) and ``noise`` the standard-normal pixel noise of the chunk's periods;
* ``ramp`` = a pose ramp of the mission (:data:`RAMP_WIDTH` floats, :func:`apply_ramp`) or empty;
* ``program`` = the controller's task program (:attr:`~uvms.control.HierarchicalComplianceController.
  kernel_program` with its constant references, see :func:`uvms.control.compiled.controller_step_kernel`), then
  the controller's (code, params): the compliance controller, or a baseline that
  :func:`uvms.control.baseline_kernels.controller_step` runs (chosen by the type of params, so each loop compiles
  only its controller);
* ``sets`` = the set-based layer as :func:`uvms.control.setbased_kernel.set_based_step` takes it: the set tasks
  (table (n_set, 7) = [kind, centre (3) of a sphere, lower, upper, offset of a hull task in the floats], the floats),
  the policy, switch times, gains, the modes in Python's order, and the mode applied now with its joints; the
  period continues that mode (inactive or active) when the decision keeps it (a baseline: its inactive mode,
  TPIK's set tasks tested at velocity level, on σ̇ = J_σζ_ref);
* ``observer`` = (parameters, state, flags) of the controller's momentum observer
  (:func:`uvms.control.observer.observer_step`; its compensation is subtracted from τ, its estimate enters the
  acceleration prior), or disabled;
* ``actuation`` = (thruster bodies, thruster wrenches, W⁻¹, limits, scale, lag α) and ``lag_state``;
* ``log`` = (program, frames, targets, params, logged levels): :func:`uvms.sim.channels.write_row`;
* ``checks`` = (divergence limits [m/s, rad/s], watch events, criteria columns, thresholds, settle periods).

The kernel stops *before* any period that needs more: the set-based decision changes (a task in or out, a joint
swapped), a marker leaves the image, the interaction matrix is rank deficient, a level is singular, or the state
diverges. Nothing of that period is
committed; the Python step redoes it (and switches the mode, or raises the error with its message), so both
paths take the same decisions. A new built-in part extends its stage here, in one place.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.actuators.allocation import allocate_kernel, lag_step
from uvms.actuators.thrusters import actuator_matrix_kernel
from uvms.control.observer import APPLIED, ESTIMATE, FROZEN, P_DELIVERED, P_ENABLED
from uvms.control.setbased_kernel import CONTINUED, set_based_step
from uvms.dynamics.kernels import frame_pose_kernel
from uvms.geometry.contact import STATS_WIDTH, contact_state_workspace, plant_period
from uvms.linalg import matvec
from uvms.sim.channels import criteria_met, write_row
from uvms.spatial import jit
from uvms.vision.camera import _project_and_check
from uvms.vision.ibvs import _ibvs_twist, filtered_derivative_step, ibvs_integral_twist, low_pass_step

COMPLETED, NEEDS_PYTHON, EVENT = 0, 1, 2  # why a chunk ended
NO_SENSOR, CAMERA_IBVS = 0, 1  # sensor codes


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


# a pose ramp (uvms.sim.parts.PoseRamp.program): [level, reference row, p0 (3), direction (3), speed, t0, length,
# the velocity of the reference in the task's frame per unit speed (3)]
RAMP_WIDTH = 14


@jit
def ramp_state(ramp, t):
    """(position (3), velocity in the task frame (3)) of a pose ramp at time t: p0 + s·dir with
    s = clip(speed·(t − t0), 0, length), moving (velocity ≠ 0) while 0 ≤ s < length."""
    speed, t0, length = ramp[8], ramp[9], ramp[10]
    s = min(max(speed * (t - t0), 0.0), length)
    moving = t >= t0 and s < length
    p = np.empty(3)
    v = np.zeros(3)
    for r in range(3):
        p[r] = ramp[2 + r] + s * ramp[5 + r]
        if moving:
            v[r] = speed * ramp[11 + r]
    return p, v


@jit
def apply_ramp(ramp, t, pose_des, xd_des):
    """The ramp's reference at t into the controller's reference arrays: the position of its level's pose, and
    its velocity added to the level's rows."""
    p, v = ramp_state(ramp, t)
    level, row = int(ramp[0]), int(ramp[1])
    for r in range(3):
        pose_des[level, r, 3] = p[r]
        xd_des[row + r] += v[r]


@jit
def run_chunk(k0, n_max, period, plant, model, sensor, sensor_state, noise, program, ramp, sets, observer,
              actuation, lag_state, log, checks, counters, closest, contact_acc, q, zeta, rows):
    """Up to ``n_max`` control periods from period ``k0``; see the module docstring for the parts.

    ``counters`` = [saturated steps, control steps, consecutive periods meeting the criteria], ``closest`` the
    smallest base distance to each set task's sphere so far (one entry per set task; others are left as they are), ``contact_acc`` the plant's contact accumulators
    (:meth:`uvms.sim.parts.Plant.new_accumulators`). q, ζ, the sensor state, the lag state, the counters,
    ``closest`` and ``contact_acc`` are updated in place for every committed period; the rows go to ``rows``. Returns (committed
    periods, COMPLETED | NEEDS_PYTHON | EVENT).
    """
    p_body, p_frames, p_ints, p_vc, dt, substeps, contact = plant
    body, frames, ints, vc = model
    (s_code, s_frame, intrinsics, markers_world, noise_scale, ibvs_code, ibvs_floats, p_star, Z_star, route,
     s_options) = sensor
    filter_state, filter_last, filter_y, s_extra = sensor_state
    obs_params, obs_state, obs_flags = observer
    (kinds, args, joint_list, task_floats, offsets, x_des, pose_des, has_position, xd_base, xdd_base, K, D_K,
     fd_step, exact, sigma_bound, ctl_code, ctl_params) = program
    set_table = sets[0]
    thruster_body, thruster_wrench, w_inv, limits, scale, lag_alpha = actuation
    log_program, log_frames, log_targets, log_params, sigma_levels = log
    limits_divergence, watch_events, criteria_columns, thresholds, settle = checks

    nv = zeta.shape[0]
    r = offsets.shape[0] - 1
    n_set = set_table.shape[0]
    n_markers = markers_world.shape[0]
    xd_des = np.empty(nv)
    xdd_des = np.empty(nv)
    tau = np.empty(nv)
    level_sigma = np.empty(r)
    set_active = np.zeros(n_set)
    excluded = np.zeros(n_set)
    twist = np.zeros(6)
    y_new = np.zeros(6)
    last_new = np.empty(6)
    p = np.empty(2 * n_markers)
    p_filtered = np.empty(2 * n_markers)
    integral = np.empty(2 * n_markers)
    observing = obs_params[P_ENABLED] != 0.0
    obs_new = np.empty(obs_state.shape)
    obs_flags_new = np.empty(2)
    obs_row = np.zeros(nv + 1)
    observer_update = (obs_params, obs_state, obs_flags, obs_new, obs_flags_new)  # obs_new: this period's update
    set_values = np.full((n_set, 3), np.nan)
    sigma_logged = np.empty(sigma_levels.shape[0])
    stats = np.empty((contact[1].shape[0], STATS_WIDTH))
    contact_ws = contact_state_workspace(p_ints[0], nv)
    acc = contact_acc.copy()  # committed with the period
    for i in range(n_max):
        t = (k0 + i) * period
        for j in range(nv):
            xd_des[j] = xd_base[j]
            xdd_des[j] = xdd_base[j]
        # sense: camera pose, markers, IBVS and its filtered derivative into the routed references
        if s_code == CAMERA_IBVS:
            R_wc, p_wc = frame_pose_kernel(p_body, p_frames, p_ints, q, s_frame)
            T_wc = np.eye(4)
            for a in range(3):
                for c in range(3):
                    T_wc[a, c] = R_wc[a, c]
                T_wc[a, 3] = p_wc[a]
            _, xy, _, depth, kind, _ = _project_and_check(T_wc, markers_world, intrinsics[0], intrinsics[1],
                                                          intrinsics[2], intrinsics[3], intrinsics[4],
                                                          intrinsics[5], intrinsics[6], intrinsics[7])
            if kind != 0:
                return i, NEEDS_PYTHON
            for m in range(n_markers):
                p[2 * m] = xy[m, 0]
                p[2 * m + 1] = xy[m, 1]
            if noise_scale[0] > 0.0 or noise_scale[1] > 0.0:
                for m in range(n_markers):
                    p[2 * m] += noise_scale[0] * noise[i, m, 0]
                    p[2 * m + 1] += noise_scale[1] * noise[i, m, 1]
            h_s = t - filter_state[2]
            for j in range(2 * n_markers):
                p_filtered[j] = s_extra[0, j]
                integral[j] = s_extra[1, j]
            if s_options[0] > 0.0:
                low_pass_step(p_filtered, p, math.exp(-h_s / s_options[0]))
            else:
                for j in range(2 * n_markers):
                    p_filtered[j] = p[j]
            if s_options[1] > 0.0:
                solved, _ = ibvs_integral_twist(ibvs_code, p, depth, p_star, Z_star, integral, h_s, s_options[1],
                                                ibvs_floats[0], ibvs_floats[1] != 0.0, ibvs_floats[2],
                                                ibvs_floats[3], ibvs_floats[4], ibvs_floats[5], ibvs_floats[6],
                                                twist)
            else:
                solved, _ = _ibvs_twist(ibvs_code, p, depth, p_star, Z_star, ibvs_floats[0], ibvs_floats[1] != 0.0,
                                        ibvs_floats[2], ibvs_floats[3], ibvs_floats[4], ibvs_floats[5],
                                        ibvs_floats[6], twist)
            if not solved:
                return i, NEEDS_PYTHON
            h = t - filter_state[1]
            for j in range(6):
                y_new[j] = filter_y[j]
                last_new[j] = filter_last[j]
            if h > 0.0:
                filtered_derivative_step(y_new, last_new, h, filter_state[0], twist)
            for j in range(6):
                xd_des[route + j] += twist[j]
                xdd_des[route + j] += y_new[j]
        else:  # no camera (or one switched off): no features
            for j in range(p.shape[0]):
                p[j] = np.nan
                p_filtered[j] = np.nan
        if ramp.shape[0] > 0:
            apply_ramp(ramp, t, pose_des, xd_des)
        # control: the set-based decision with the observer (the applied mode continues, or Python takes the period)
        if set_based_step(body, frames, ints, vc, q, zeta, t, program, xd_des, xdd_des, sets, observer_update,
                          tau, set_values, level_sigma, set_active, excluded) != CONTINUED:
            return i, NEEDS_PYTHON
        if observing:
            for j in range(nv):
                obs_row[j] = obs_new[ESTIMATE, j]
            obs_row[nv] = obs_flags_new[FROZEN]
        # actuate and integrate
        B = actuator_matrix_kernel(p_body, p_ints, q, thruster_body, thruster_wrench)
        _, u, applied, saturated, _ = allocate_kernel(B, tau, w_inv, limits, scale)
        allocated = applied  # what the observer takes as τ (before any lag)
        if lag_alpha.shape[0] > 0:  # the actuators follow the command through the lag: B(q) u_lagged
            u_cmd = u
            u = lag_state.copy()
            lag_step(u, u_cmd, lag_alpha)
            applied = matvec(B, u)
            if obs_params[P_DELIVERED] != 0.0:
                allocated = applied
        for j in range(acc.shape[0]):
            for c in range(acc.shape[1]):
                acc[j, c] = contact_acc[j, c]
        q_next, zeta_next, path = plant_period(p_body, p_ints, p_vc, dt, substeps, contact, period, q, zeta,
                                               applied, stats, acc, contact_ws)
        finite, speed, rate = state_speeds(q_next, zeta_next)
        if not finite or speed > limits_divergence[0] or rate > limits_divergence[1]:
            return i, NEEDS_PYTHON
        # commit the period
        any_saturated = False
        for j in range(saturated.shape[0]):
            any_saturated = any_saturated or saturated[j]
        for j in range(sigma_levels.shape[0]):
            sigma_logged[j] = level_sigma[sigma_levels[j]] if sigma_levels[j] >= 0 else np.nan
        row = rows[i]
        write_row(row, log_program, log_frames, log_targets, log_params, p_body, p_frames, p_ints, t, q, zeta, p,
                  p_star, twist, set_values, set_active, excluded, 1.0, u, 1.0 if any_saturated else 0.0,
                  sigma_logged, p_filtered, obs_row, stats)
        for j in range(acc.shape[0]):
            for c in range(acc.shape[1]):
                contact_acc[j, c] = acc[j, c]
        for s in range(n_set):
            if not math.isnan(set_table[s, 1]):  # a sphere: the base origin's distance to its centre
                closest[s] = min(closest[s], closest_distance(set_table[s, 1:4], q, path))
        if s_code == CAMERA_IBVS:
            for j in range(6):
                filter_y[j] = y_new[j]
                filter_last[j] = last_new[j]
            filter_state[1] = t
            filter_state[2] = t
            for j in range(2 * n_markers):
                s_extra[0, j] = p_filtered[j]
                s_extra[1, j] = integral[j]
        if observing:
            for a in range(obs_state.shape[0]):
                for j in range(nv):
                    obs_state[a, j] = obs_new[a, j]
            for j in range(nv):
                obs_state[APPLIED, j] = allocated[j]
            obs_flags[0] = obs_flags_new[0]
            obs_flags[1] = obs_flags_new[1]
        if lag_alpha.shape[0] > 0:
            for j in range(u.shape[0]):
                lag_state[j] = u[j]
        counters[0] += 1.0 if any_saturated else 0.0
        counters[1] += 1.0
        for j in range(q.shape[0]):
            q[j] = q_next[j]
        for j in range(nv):
            zeta[j] = zeta_next[j]
        if watch_events:
            counters[2] = counters[2] + 1.0 if criteria_met(row, criteria_columns, thresholds) else 0.0
            if counters[2] > settle:
                return i + 1, EVENT
    return n_max, COMPLETED

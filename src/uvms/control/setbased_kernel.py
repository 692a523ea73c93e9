"""The set-based layer's decision in compiled code, for the compiled loop (:func:`uvms.sim.compiled.run_chunk`).

:class:`~uvms.control.setbased.SetBasedController` decides each period which set tasks are active: it tries the
modes (combinations of set tasks that may be active) in priority order and applies the first one in which every
inactive set task may stay inactive (Algorithm 1 with the policy's test), the joint task giving up one joint per
active set task (eqs. 26-28 with the s_k test, joints kept per task). :func:`set_based_step` takes the same
decision with the same kernels, for the hierarchy [set tasks; a FRAME level (the camera); a JOINTS level] of the
compiled task programs: the program of each mode is assembled from the inactive one (the set tasks on top, the
frame level's reference rows moved below them, the joint level without the joints given up).

It only *continues* a mode: when the decision is the mode and the joints already applied (inactive, or active
with the same plan), it returns its torque; when the decision would change anything (a task in or out, a joint
swapped, a direction yielded, a singular hierarchy, a task whose kept entry is a yielded direction), it returns
NEEDS_DECISION and the Python step takes the period (and the decision, with its bookkeeping). Both give the same
numbers: same kernels, same inputs, the same |det| (:func:`uvms.linalg.abs_determinant`) for the s_k test.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.control.activation import PAPER, may_be_inactive
from uvms.control.baseline_kernels import COMPLIANCE, TPIK, controller_step
from uvms.control.compiled import (
    FRAME,
    HULL,
    JOINTS,
    SPHERE,
    controller_step_kernel,
    set_task_kinematics,
    step_output_size,
)
from uvms.control.observer import COMPENSATION, ESTIMATE, P_COMPENSATE, P_ENABLED, P_PRIOR, observer_step
from uvms.control.tasks.hull import HULL_HEADER
from uvms.model.layout import SHAPE_WIDTH
from uvms.dynamics.kernels import forward_dynamics_kernel, frame_jacobian_and_derivative_kernel
from uvms.linalg import abs_determinant, dot
from uvms.spatial import jit

CONTINUED, NEEDS_DECISION = 0, 1
NO_JOINT, YIELDED = -1, -2  # entries of the kept table: no joint kept, a yielded direction kept (Python's)


@jit
def setpoint(policy, lower, upper, sigma):
    """x^d of an active set task (the policies' ``setpoint``): the violated boundary, moved inward by the
    hysteresis for the robust family."""
    h = 0.0 if int(policy[0]) == PAPER else policy[3]
    if math.isinf(upper) or sigma <= 0.5 * (lower + upper):
        return lower + h
    return upper - h


@jit
def _encoding_size(table, set_floats, i):
    """The floats of set task i in a task program: a sphere's centre, or a hull task's encoding."""
    if int(table[i, 0]) == SPHERE:
        return 3
    o = int(table[i, 6])
    return HULL_HEADER + SHAPE_WIDTH * (int(set_floats[o + 1]) + int(set_floats[o + 2]))


@jit
def mode_program(program, xd, xdd, table, set_floats, gains, mode, k, plan, sigma, policy):
    """The task program (as :func:`~uvms.control.compiled.controller_step_kernel` takes it) of the mode whose
    active set tasks are ``mode[:k]`` on top of the inactive program [FRAME; JOINTS], the joint level without the
    joints ``plan[:k]``, the set tasks regulated to their ``setpoint``."""
    args0, joints0, x_des0, pose_des0, has_position0 = program[1], program[2], program[5], program[6], program[7]
    K0, D0 = program[10], program[11]
    nv = xd.shape[0]
    r = k + 2
    kinds = np.empty(r, dtype=np.int64)
    args = np.empty(r, dtype=np.int64)
    offsets = np.empty(r + 1, dtype=np.int64)
    n_floats = 0
    for s in range(k):
        n_floats += _encoding_size(table, set_floats, mode[s])
    floats = np.zeros(n_floats + 1)
    at = 0
    for s in range(k):
        i = mode[s]
        offsets[s] = s
        args[s] = at
        if int(table[i, 0]) == SPHERE:
            kinds[s] = SPHERE
            for c in range(3):
                floats[at + c] = table[i, 1 + c]
            at += 3
        else:
            kinds[s] = HULL
            o = int(table[i, 6])
            size = _encoding_size(table, set_floats, i)
            for c in range(size):
                floats[at + c] = set_floats[o + c]
            at += size
    kinds[k], args[k], offsets[k] = FRAME, args0[0], k
    kinds[k + 1], offsets[k + 1] = JOINTS, k + 6
    offsets[k + 2] = nv
    n_keep = nv - 6 - k
    joint_list = np.zeros(n_keep + 1, dtype=np.int64)
    keep_rows = np.empty(n_keep, dtype=np.int64)  # rows of the inactive program's joint level that stay
    m = 0
    for row in range(nv - 6):
        j = joints0[args0[1] + row]
        dropped = False
        for s in range(k):
            dropped = dropped or plan[s] == j
        if not dropped:
            joint_list[m] = j
            keep_rows[m] = 6 + row
            m += 1
    args[k + 1] = 0
    # references: the set tasks at their setpoints (ẋ^d = ẍ^d = 0), the frame rows and the kept joint rows moved
    x_des = np.zeros(nv)
    xd_m = np.zeros(nv)
    xdd_m = np.zeros(nv)
    has_position = np.zeros(r, dtype=np.int64)
    pose_des = np.zeros((r, 4, 4))
    K = np.zeros((nv, nv))
    D = np.zeros((nv, nv))
    for s in range(k):
        i = mode[s]
        x_des[s] = setpoint(policy, table[i, 4], table[i, 5], sigma[i])
        has_position[s] = 1
        K[s, s] = gains[i, 0]
        D[s, s] = gains[i, 1]
    rows = np.empty(nv - k, dtype=np.int64)  # the inactive program's rows, in the mode's order below the set tasks
    for c in range(6):
        rows[c] = c
    for c in range(n_keep):
        rows[6 + c] = keep_rows[c]
    for a in range(nv - k):
        x_des[k + a] = x_des0[rows[a]]
        xd_m[k + a] = xd[rows[a]]
        xdd_m[k + a] = xdd[rows[a]]
        for b in range(nv - k):
            K[k + a, k + b] = K0[rows[a], rows[b]]
            D[k + a, k + b] = D0[rows[a], rows[b]]
    has_position[k], has_position[k + 1] = has_position0[0], has_position0[1]
    for a in range(4):
        for b in range(4):
            pose_des[k, a, b] = pose_des0[0, a, b]
    return kinds, args, joint_list, floats, offsets, x_des, pose_des, has_position, xd_m, xdd_m, K, D


@jit
def _sorted_joints(distance, joints):
    """The joints by increasing distance, ties in joint order (Python's stable ``sorted``)."""
    n = joints.shape[0]
    order = joints.copy()
    for a in range(1, n):
        j = order[a]
        b = a - 1
        while b >= 0 and distance[order[b]] > distance[j]:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = j
    return order


@jit
def _measure(top, rows, done, n_done, j):
    """|det| of the s_k test: the first ``rows`` rows of ``top`` on the base and the joints done + j."""
    n = 6 + n_done + 1
    M = np.empty((n, n))
    for a in range(rows):
        for c in range(6):
            M[a, c] = top[a, c]
        for c in range(n_done):
            M[a, 6 + c] = top[a, 6 + done[c]]
        M[a, n - 1] = top[a, 6 + j]
    return abs_determinant(M)


@jit
def choose_plan(set_rows, frame_rows, mode, k, kept, theta, theta_C, joints, options, plan):
    """The joints given up by the mode ``mode[:k]`` into ``plan`` (:meth:`~uvms.control.setbased.
    SetBasedController._choose_plan` for joints only); False when Python must decide (a kept yielded direction,
    or no valid joint with a yielding task)."""
    theta_delta, tolerance, relative, yielding = options[0], options[1], options[2], options[3] != 0.0
    nv = frame_rows.shape[1]
    n_j = joints.shape[0]
    distance = np.zeros(nv - 6)
    for c in range(n_j):
        distance[joints[c]] = abs(theta[c] - theta_C[c])
    order = _sorted_joints(distance, joints)
    top = np.empty((k + 6, nv))
    candidates = np.empty(n_j, dtype=np.int64)
    measure = np.empty(nv - 6)
    for slot in range(k):
        kept_j = kept[mode[slot]]
        if kept_j == YIELDED:
            return False
        rows = slot + 7
        for c in range(nv):
            for s in range(slot + 1):
                top[s, c] = set_rows[mode[s], c]
            for a in range(6):
                top[slot + 1 + a, c] = frame_rows[a, c]
        n_c = 0
        for a in range(n_j):
            j = order[a]
            taken = False
            for s in range(slot):
                taken = taken or plan[s] == j
            if not taken:
                candidates[n_c] = j
                n_c += 1
        kp = NO_JOINT
        for a in range(n_c):
            if candidates[a] == kept_j:
                kp = kept_j
        bound = tolerance
        kept_bound = tolerance
        if relative > 0.0:
            best = 0.0
            for a in range(n_c):
                measure[candidates[a]] = _measure(top, rows, plan, slot, candidates[a])
                best = max(best, measure[candidates[a]])
            bound = max(tolerance, relative * best)
            kept_bound = max(tolerance, 0.5 * relative * best)
        other = NO_JOINT
        kp_valid = False
        kp_tested = kp == NO_JOINT
        for a in range(n_c):
            j = candidates[a]
            if relative > 0.0:
                value = measure[j]
            elif j == kp or other == NO_JOINT:
                value = _measure(top, rows, plan, slot, j)
            else:
                value = 0.0
            if j == kp:
                kp_valid = value > (kept_bound if relative > 0.0 else tolerance)
                kp_tested = True
            elif other == NO_JOINT and value > bound:
                other = j
            if other != NO_JOINT and kp_tested:
                break
        if other == NO_JOINT and not kp_valid:
            if yielding:
                return False
            for a in range(n_c):
                if candidates[a] != kp:
                    other = candidates[a]
                    break
            kp_valid = kp != NO_JOINT
        keep = kp_valid and (other == NO_JOINT or distance[kp] <= theta_delta + distance[other])
        plan[slot] = kp if keep else other
    return True


@jit
def set_based_step(body, frames, ints, vc, q, zeta, t, program, xd, xdd, sets, observer, tau_out, values,
                   sigma_min_out, active_out, excluded_out):
    """The set-based decision of one period (module docstring) for the inactive task ``program`` (with the
    controller's (code, params) at its end, :func:`~uvms.control.baseline_kernels.controller_step`) and the
    references ``xd``, ``xdd`` of this period. ``observer`` = (parameters, state, flags, new state, new flags) of
    the momentum observer: when enabled it is updated once, from the first hierarchy computed (p and β are the
    model's), into the new state and flags; its compensation is subtracted from the torque of every mode and its
    estimate τ̂_ext enters the acceleration prior when the parameters say so (as
    :meth:`~uvms.control.setbased.SetBasedController.compute`). A baseline continues its inactive mode only, and
    TPIK tests its set tasks at velocity level (σ̇ = J_σζ_ref, σ̈ = 0; :class:`~uvms.control.tpik.SetBasedTPIK`).
    ``sets`` ``sets`` = (table (n_set, 7), policy, switch times, floats,
    gains (n_set, 2) = [K, D], options [θ_δ, s_k tolerance, relative tolerance, yielding], the modes' tasks
    (n_modes, n_set, −1 padded) in Python's order and their sizes, the current mode's tasks (n_set, −1 padded),
    its plan (n_set), the kept joint of every task (−1 none, −2 a direction), θ_C and the joints of the joint
    level). Returns CONTINUED or NEEDS_DECISION; on CONTINUED: τ in ``tau_out``, [σ, σ̇, σ̈_prior] per task in
    ``values`` (NaN where Python logs none), the applied mode's σ_min of every inactive-program level (they sit k
    levels lower) in ``sigma_min_out``, the activity flags and the excluded joints (1-based per slot) in
    ``active_out``, ``excluded_out``."""
    (table, policy, switch_times, set_floats, gains, options, mode_tasks, mode_sizes, current, current_plan, kept,
     theta_C, joints) = sets
    nv = zeta.shape[0]
    n_set = table.shape[0]
    r0 = program[0].shape[0]
    n_current = 0
    for s in range(n_set):
        if current[s] >= 0:
            n_current += 1
    sigma = np.empty(n_set)
    sd = np.empty(n_set)
    jdz = np.empty(n_set)
    set_rows = np.empty((max(n_set, 1), nv))
    for i in range(n_set):
        sg, J, jd = set_task_kinematics(body, ints, table, set_floats, i, q, zeta)
        sigma[i] = sg
        sd[i] = dot(J, zeta)
        jdz[i] = jd
        for c in range(nv):
            set_rows[i, c] = J[c]
        values[i, 0], values[i, 1], values[i, 2] = sg, sd[i], math.nan
    candidate = np.empty(n_set, dtype=np.bool_)
    for i in range(n_set):
        active_now = False
        for s in range(n_current):
            active_now = active_now or current[s] == i
        candidate[i] = active_now or not (table[i, 4] < sigma[i] < table[i, 5])
    structured = r0 == 2 and program[0][0] == FRAME and program[0][1] == JOINTS  # [camera; joints]
    frame_rows = np.zeros((6, nv))
    have_frame_rows = False  # (computed with the first active mode tried)
    theta = np.empty(joints.shape[0])
    for c in range(joints.shape[0]):
        theta[c] = q[7 + joints[c]]
    plan = np.full(max(n_set, 1), -1, dtype=np.int64)
    mode = np.empty(max(n_set, 1), dtype=np.int64)
    fd_step, exact, sigma_bound, ctl_code, ctl_params = program[12], program[13], program[14], program[15], \
        program[16]
    obs_params, obs_state, obs_flags, obs_new, obs_flags_new = observer
    observing = obs_params[P_ENABLED] != 0.0
    observed = False
    tau = np.empty(nv)
    tau_prior = np.empty(nv)
    for m in range(mode_tasks.shape[0]):
        k = mode_sizes[m]
        ok = True
        for s in range(k):
            mode[s] = mode_tasks[m, s]
            ok = ok and candidate[mode[s]]
        if not ok:
            continue
        r = k + r0
        out = np.empty(step_output_size(nv, r))
        if k == 0:  # the inactive hierarchy: its own program
            controller_step(ctl_code, ctl_params, body, frames, ints, vc, q, zeta, program[0], program[1],
                            program[2], program[3], program[4], program[5], program[6], program[7], xd, xdd,
                            program[10], program[11], fd_step, exact, sigma_bound, out)
        else:
            if not structured or ctl_code != COMPLIANCE or theta_C.shape[0] != joints.shape[0]:
                return NEEDS_DECISION  # (a baseline's active modes, θ_C from the state: the Python step)
            if not have_frame_rows:
                frame_rows = frame_jacobian_and_derivative_kernel(body, frames, ints, q, np.zeros(nv),
                                                                  program[1][0])[0]
                have_frame_rows = True
            if not choose_plan(set_rows, frame_rows, mode, k, kept, theta, theta_C, joints, options, plan):
                return NEEDS_DECISION
            kinds, args, joint_list, floats, offsets, x_des, pose_des, has_position, xd_m, xdd_m, K, D = \
                mode_program(program, xd, xdd, table, set_floats, gains, mode, k, plan, sigma, policy)
            controller_step_kernel(body, frames, ints, vc, q, zeta, kinds, args, joint_list, floats, offsets, x_des,
                                   pose_des, has_position, xd_m, xdd_m, K, D, fd_step, exact, sigma_bound, out)
        if out[5 * nv + r] >= 0.0:  # a singular level: Python skips the mode or raises
            return NEEDS_DECISION
        m_out = 5 * nv + r + 1  # p and β in the step's output
        if observing and not observed:
            observer_step(obs_state, obs_flags, obs_params, out[m_out:m_out + nv], out[m_out + nv:m_out + 2 * nv],
                          obs_new, obs_flags_new)
            observed = True
        compensate = observing and obs_params[P_COMPENSATE] != 0.0
        for c in range(nv):
            tau[c] = out[c] - obs_new[COMPENSATION, c] if compensate else out[c]
            tau_prior[c] = tau[c] + obs_new[ESTIMATE, c] if observing and obs_params[P_PRIOR] != 0.0 else tau[c]
        passes = True
        if n_set > k:
            zeta_dot = forward_dynamics_kernel(body, ints, vc, q, zeta, tau_prior)
            for i in range(n_set):
                in_mode = False
                for s in range(k):
                    in_mode = in_mode or mode[s] == i
                if in_mode:
                    continue
                sdd = dot(set_rows[i], zeta_dot) + jdz[i]
                if k == 0:
                    values[i, 2] = sdd
                active_now = False
                for s in range(n_current):
                    active_now = active_now or current[s] == i
                sd_test, sdd_test = sd[i], sdd
                if ctl_code == TPIK:  # the velocity-level cone on the reference velocity
                    sd_test, sdd_test = dot(set_rows[i], out[nv:2 * nv]), 0.0
                if not may_be_inactive(int(policy[0]), policy[1], policy[2], policy[3], policy[4], sigma[i], sd_test,
                                       sdd_test, active_now, t - switch_times[i], table[i, 4], table[i, 5]):
                    passes = False
                    break
        if not passes:
            continue
        # the decision: the mode applied now, with its joints, continues; anything else is Python's to take
        if k != n_current:
            return NEEDS_DECISION
        for s in range(k):
            if mode[s] != current[s] or plan[s] != current_plan[s]:
                return NEEDS_DECISION
        for c in range(nv):
            tau_out[c] = tau[c]
        for lvl in range(r0):
            sigma_min_out[lvl] = out[5 * nv + k + lvl]
        for i in range(n_set):
            active_out[i] = 0.0
            excluded_out[i] = 0.0
        for s in range(k):
            active_out[mode[s]] = 1.0
            excluded_out[s] = plan[s] + 1.0
        return CONTINUED
    return NEEDS_DECISION

"""The set-based layer's decision in compiled code: which set tasks are active, which joints the joint task gives
up, the torque (the paper's Section IV, Algorithm 1, eqs. 26-28; docs/controller.md §7).

One implementation, for the compiled loop and for :meth:`~uvms.control.setbased.SetBasedController.compute`:

1. σ, σ̇, J and J̇ζ of every set task at (q, ζ).
2. The modes (combinations of active set tasks) in priority order; a set task may be active only on or beyond its
   boundary, or while it is active. For each mode: the joints the joint task gives up (eqs. 26-28 with the s_k
   test, :func:`choose_plan`; a direction that the ``yield_level`` gives up when no joint passes it), the mode's
   hierarchy (:func:`mode_program`: the set tasks on top, the joint level without those joints, the yield level
   without those directions), its torque (the compliance law or a baseline's), and the activation test of every
   set task it leaves inactive on the acceleration prior (TPIK: at velocity level). The first mode whose inactive
   tasks all pass is applied; if none does, the most active one evaluated. A mode (but the inactive one) that
   leaves out a task which must stay active whatever the torque (:func:`~uvms.control.activation.
   must_stay_active`: within its dwell time, or short of the hysteresis band) is not evaluated: it would fail.
3. The bookkeeping: switch times, the joint each task kept (eq. 28's k_p), a torque blend after a switch, the
   momentum observer (updated once, from the first hierarchy computed; its compensation subtracted from every
   mode's torque, its estimate in the prior).

A singular hierarchy in an active mode skips that mode (counted in ``Mode.skipped``, the caller logs it); a
singular inactive hierarchy, or the last mode left, is an error the caller raises with its level and σ_min
(:data:`SINGULAR_INACTIVE`, :data:`SINGULAR`). The decision writes the new mode into ``state.next``; the caller
keeps it with the period (:func:`commit`).
"""

from __future__ import annotations

import math

import numpy as np

from uvms.control.activation import PAPER, may_be_inactive, must_stay_active
from uvms.control.baseline_kernels import baseline_kind, controller_step
from uvms.control.compiled import model_terms, step_output_size, tasks_at
from uvms.control.observer import APPLIED, COMPENSATION, ESTIMATE, FROZEN, observer_step, observing
from uvms.control.program import (
    EXTERNAL,
    HULL,
    JOINTS,
    PROJECTED,
    SPHERE,
    References,
    TaskProgram,
)
from uvms.control.tasks.distance import sphere_distance_kinematics
from uvms.control.tasks.hull import HULL_HEADER, hull_task_floats_kinematics
from uvms.dynamics.kernels import forward_dynamics_kernel
from uvms.linalg import abs_determinant, dot, least_squares_qr
from uvms.model.layout import SHAPE_WIDTH
from uvms.records import by_part, by_type, copy_matrix, copy_vector, is_none, record
from uvms.spatial import FALSE, inlined, jit

OK, SINGULAR_INACTIVE, SINGULAR = 0, 1, 2  # what a decision reports
NO_JOINT, YIELDED = -1, -2  # entries of a plan and of the kept joints: none, a yielded direction

Policy = record("Policy", "family look_ahead_s velocity_tolerance hysteresis min_dwell_s blend_time_s", """An
activation policy (:mod:`uvms.control.activation`): its family (PAPER or ROBUST), look-ahead [s], velocity
tolerance, hysteresis, minimum dwell time [s] and torque blend time [s] (0: none).""")

Options = record("Options", "theta_delta swap_tolerance swap_relative yield_cos", """The joint swap: θ_δ of eq. 28
[rad], the s_k tolerance [m/rad] and the relative one, and the |cos| above which a yielded direction is kept.""")

SetTasks = record("SetTasks", "kinds args table floats stiffness damping tpik_gains inertias policy options modes "
                  "mode_sizes joint_level yield_level hull", """The set tasks of a set-based controller in priority
order: their kinds (SPHERE, HULL, JOINTS of one joint, EXTERNAL) and arguments (an offset into ``floats``, the
joint, the EXTERNAL row), one row each [centre (3) of a sphere, or of a hull task's sphere body, else NaN; lower;
upper], the hull tasks' floats, their stiffness [N/m] and damping [N s/m] while active (TPIK: their CLIK gains
[1/s]; the OSF: their desired inertias, NaN for the natural one), the :data:`Policy` and :data:`Options`, the
modes in the order they are tried (n_modes × n, −1 padded) and their sizes, and the levels of the regular
hierarchy that give up a joint and (−1: none) a direction, and the marker of HULL set tasks (None: none, and
numba compiles no hull kernel for them).""")

Mode = record("Mode", "active n_active plan directions kept kept_directions switch_times blend_t0 blend_active "
              "blend_n blend_plan blend_directions skipped", """The set-based mode: the active tasks in order and
how many, the plan of each slot (the joint given up, or YIELDED with its direction (6)), the entry each task kept
(eq. 28's k_p: a joint, NO_JOINT, or YIELDED with its direction), when each task last changed state [s], a blend
in progress (its start [s], NaN: none, and the mode it blends from), and how many singular modes were skipped.""")

Controller = record("Controller", "model program baseline sets observer dynamics", """A built-in controller: its
model's :class:`~uvms.model.vehicle.ModelArrays`, the :data:`~uvms.control.program.TaskProgram` of its regular
hierarchy (the inactive mode), its baseline's parameters record (None: the compliance controller;
:mod:`uvms.control.baseline_kernels`), its :data:`SetTasks` (None: a plain hierarchy), its
:data:`~uvms.control.observer.ObserverParams` (:data:`~uvms.control.observer.NO_OBSERVER`: none) and whether its
step reads M, C, D and g (:func:`~uvms.control.baseline_kernels.reads_dynamics`).""")

ControllerState = record("ControllerState", "mode next observer observer_flags observer_next observer_flags_next",
                         """What a controller carries from period to period: its :data:`Mode`, the mode its last
decision chose (kept by :func:`commit`), the observer's state (5 × nv: τ̂_ext, τ_c, p, β, τ) and flags [has a
sample, frozen], and their new values.""")

Decision = record("Decision", "tau set_values active excluded blend switched level_sigma estimate frozen problem "
                  "step offsets n_levels", """What a decision gives: τ (nv), per set task [σ, σ̇, σ̈_prior] and its
activity, the excluded joint of each slot (1-based; n_joints + 1 for a yielded direction), the blend's α, whether
the mode switched, σ_min of the regular levels in the applied mode, the observer's τ̂_ext and freeze flag, and,
for an error, the singular level (1-based in its mode) and its σ_min; then the applied mode's step (the kernels'
``out``), its level offsets and its number of levels.""")


@jit
def setpoint(policy, lower, upper, sigma):
    """x^d of an active set task: the violated boundary, moved inward by the hysteresis for the robust family."""
    h = 0.0 if policy.family == PAPER else policy.hysteresis
    if math.isinf(upper) or sigma <= 0.5 * (lower + upper):
        return lower + h
    return upper - h


@jit
def smoothstep(x):
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


@jit
def set_tasks_kinematics(model, sets, external, q, zeta, sigma, jdz, rows):
    """(σ, J̇ζ) of every set task into ``sigma`` and ``jdz``, its Jacobian row into ``rows`` (zeros on entry).
    One call for all of them: a call per task would pass the model and the set table, array by array, again."""
    for i in range(sigma.shape[0]):
        J = rows[i]
        kind = sets.kinds[i]
        if kind == HULL:
            sigma[i], jdz[i] = _hull_set_task(sets.hull, model, sets, i, q, zeta, J)
        elif kind == JOINTS:
            J[6 + sets.args[i]] = 1.0
            sigma[i], jdz[i] = q[7 + sets.args[i]], 0.0
        elif kind == EXTERNAL:
            sigma[i], jdz[i] = _external_set_task(external, sets.args[i], J)
        else:
            s, row, d = sphere_distance_kinematics(sets.table[i, 0:3], q, zeta)
            for c in range(J.shape[0]):
                J[c] = row[c]
            sigma[i], jdz[i] = s, d


@jit
def _hull_set_task(hull, model, sets, i, q, zeta, J):
    if hull is None:
        return math.nan, math.nan
    sigma, jdz, _ = hull_task_floats_kinematics(model.body, model.ints, sets.floats, sets.args[i], q, zeta, J, J, FALSE)
    return sigma, jdz


@jit
def _external_set_task(external, row, J):
    if external is None:
        return math.nan, math.nan
    for c in range(J.shape[0]):
        J[c] = external.rows[row, c]
    return external.values[row], external.jdz[row]


# --- the hierarchy of a mode ----------------------------------------------------------------------------------------
@jit
def _complement(directions, n_dirs, m):
    """Orthonormal rows spanning the complement of the unit ``directions[:n_dirs]`` in R^m (Gram-Schmidt of the
    unit vectors against them, in order)."""
    basis = np.zeros((m, m))
    for a in range(n_dirs):
        for c in range(m):
            basis[a, c] = directions[a, c]
    n = n_dirs
    out = np.zeros((m - n_dirs, m))
    found = 0
    for e in range(m):
        if found == m - n_dirs:
            break
        w = np.zeros(m)
        w[e] = 1.0
        for _ in range(2):
            for a in range(n):
                s = 0.0
                for c in range(m):
                    s += w[c] * basis[a, c]
                for c in range(m):
                    w[c] -= s * basis[a, c]
        norm = math.sqrt(dot(w, w))
        if norm > 1e-8:
            for c in range(m):
                basis[n, c] = w[c] / norm
                out[found, c] = w[c] / norm
            n += 1
            found += 1
    return out


@jit
def _row_map(program, sets, plan, directions, k):
    """S (rows of the mode's regular levels × rows of the regular hierarchy): the joint level without the joints
    of ``plan``, the yield level on the complement of the yielded ``directions``, the others as they are; and the
    rows of each regular level in the mode."""
    offsets = program.offsets
    r0 = offsets.shape[0] - 1
    nv = offsets[r0]
    S = np.zeros((nv - k, nv))
    dims = np.empty(r0, dtype=np.int64)
    n_dirs = 0
    dirs = np.zeros((max(k, 1), 6))
    for s in range(k):
        if plan[s] == YIELDED:
            for c in range(6):
                dirs[n_dirs, c] = directions[s, c]
            n_dirs += 1
    row = 0
    for lvl in range(r0):
        a, b = offsets[lvl], offsets[lvl + 1]
        start = row
        if lvl == sets.joint_level:
            for i in range(b - a):
                j = program.joint_list[program.args[lvl] + i]
                dropped = False
                for s in range(k):
                    dropped = dropped or plan[s] == j
                if not dropped:
                    S[row, a + i] = 1.0
                    row += 1
        elif lvl == sets.yield_level and n_dirs > 0:
            P = _complement(dirs, n_dirs, b - a)
            for i in range(P.shape[0]):
                for c in range(b - a):
                    S[row, a + c] = P[i, c]
                row += 1
        else:
            for i in range(b - a):
                S[row, a + i] = 1.0
                row += 1
        dims[lvl] = row - start
    return S, dims


@jit
def reduced(S, G):
    """S G Sᵀ: the matrix G on the rows and columns that the selection S (n × m) keeps, as a mode reduces the
    regular levels' gains."""
    n, m = S.shape
    T = np.zeros((n, m))  # S G, over the non-zero entries of S only (mostly a selection: one per row)
    for i in range(n):
        for c in range(m):
            s_ic = S[i, c]
            if s_ic != 0.0:
                for j in range(m):
                    T[i, j] += s_ic * G[c, j]
    out = np.zeros((n, n))  # T Sᵀ, likewise (each entry summed over c in order, as the dense product)
    for j in range(n):
        for c in range(m):
            s_jc = S[j, c]
            if s_jc != 0.0:
                for i in range(n):
                    out[i, j] += T[i, c] * s_jc
    return out


@jit
def _apply(S, x):
    out = np.zeros(S.shape[0])
    for i in range(S.shape[0]):
        s = 0.0
        for c in range(S.shape[1]):
            s += S[i, c] * x[c]
        out[i] = s
    return out


@jit
def _encoding_size(sets, i):
    if sets.kinds[i] == SPHERE:
        return 3
    if sets.kinds[i] == HULL:
        o = sets.args[i]
        return HULL_HEADER + SHAPE_WIDTH * (int(sets.floats[o + 1]) + int(sets.floats[o + 2]))
    return 0


@jit
def mode_program(base, refs, sets, choice, sigma):
    """(program, references) of a mode: its set tasks on top (regulated to their setpoints, ẋ^d = ẍ^d = 0, with
    their stiffness and damping), then the regular levels through the row map of :func:`_row_map`. ``choice`` =
    (tasks, k, plan, directions) (:data:`Choice`)."""
    tasks, k, plan, directions = choice.tasks, choice.k, choice.plan, choice.directions
    offsets0 = base.offsets
    r0 = offsets0.shape[0] - 1
    nv = offsets0[r0]
    S, dims = _row_map(base, sets, plan, directions, k)
    r = k + r0
    kinds = np.empty(r, dtype=np.int64)
    args = np.empty(r, dtype=np.int64)
    offsets = np.empty(r + 1, dtype=np.int64)
    # floats: the regular ones, then the set tasks', then the yield level's rows P; joints: likewise
    n_floats = base.floats.shape[0]
    for s in range(k):
        n_floats += _encoding_size(sets, tasks[s])
    n_yield = 0
    if sets.yield_level >= 0:
        n_yield = 2 + 6 * dims[sets.yield_level]
    floats = np.zeros(n_floats + n_yield + 1)
    copy_vector(floats, base.floats)  # (element by element: a slice assignment compiles numba's shape check)
    n_joint = base.joint_list.shape[0] + k + nv
    joint_list = np.zeros(n_joint, dtype=np.int64)
    copy_vector(joint_list, base.joint_list)
    at, at_joint = base.floats.shape[0], base.joint_list.shape[0]
    for s in range(k):
        i = tasks[s]
        kinds[s] = sets.kinds[i]
        offsets[s] = s
        if sets.kinds[i] == SPHERE:
            args[s] = at
            for c in range(3):
                floats[at + c] = sets.table[i, c]
            at += 3
        elif sets.kinds[i] == HULL:
            args[s] = at
            size = _encoding_size(sets, i)
            for c in range(size):
                floats[at + c] = sets.floats[sets.args[i] + c]
            at += size
        elif sets.kinds[i] == JOINTS:
            args[s] = at_joint
            joint_list[at_joint] = sets.args[i]
            at_joint += 1
        else:
            args[s] = sets.args[i]
    row = k
    for lvl in range(r0):
        m = k + lvl
        kinds[m], args[m], offsets[m] = base.kinds[lvl], base.args[lvl], row
        if lvl == sets.joint_level:
            args[m] = at_joint
            for i in range(offsets0[lvl + 1] - offsets0[lvl]):
                j = base.joint_list[base.args[lvl] + i]
                dropped = False
                for s in range(k):
                    dropped = dropped or plan[s] == j
                if not dropped:
                    joint_list[at_joint] = j
                    at_joint += 1
        elif lvl == sets.yield_level and dims[lvl] < offsets0[lvl + 1] - offsets0[lvl]:
            kinds[m] = PROJECTED
            a = offsets0[lvl]
            floats[at] = float(base.args[lvl])
            floats[at + 1] = float(dims[lvl])
            for i in range(dims[lvl]):
                for c in range(6):
                    floats[at + 2 + 6 * i + c] = S[row - k + i, a + c]
            args[m] = at
            at += 2 + 6 * dims[lvl]
        row += dims[lvl]
    offsets[r] = row
    K = np.zeros((nv, nv))
    D = np.zeros((nv, nv))
    K_r, D_r = reduced(S, base.K), reduced(S, base.D)
    x_des = np.zeros(nv)
    xd = np.zeros(nv)
    xdd = np.zeros(nv)
    x_r, xd_r, xdd_r = _apply(S, refs.x_des), _apply(S, refs.xd), _apply(S, refs.xdd)
    for s in range(k):
        i = tasks[s]
        x_des[s] = setpoint(sets.policy, sets.table[i, 3], sets.table[i, 4], sigma[i])
        K[s, s] = sets.stiffness[i]
        D[s, s] = sets.damping[i]
    for a in range(nv - k):
        x_des[k + a] = x_r[a]
        xd[k + a] = xd_r[a]
        xdd[k + a] = xdd_r[a]
        for b in range(nv - k):
            K[k + a, k + b] = K_r[a, b]
            D[k + a, k + b] = D_r[a, b]
    has_position = np.zeros(r, dtype=np.int64)
    pose_des = np.zeros((r, 4, 4))
    for s in range(k):
        has_position[s] = 1
    for lvl in range(r0):
        has_position[k + lvl] = refs.has_position[lvl]
        copy_matrix(pose_des[k + lvl], refs.pose_des[lvl])
    program = TaskProgram(kinds, args, joint_list, floats, offsets, K, D, base.fd_step, base.exact, base.sigma_bound,
                          base.hull, base.external)
    return program, References(x_des, pose_des, has_position, xd, xdd), S


def _unchanged(baseline, sets, choice, S):
    return baseline


def _mode_of(baseline, *_):
    return _unchanged if is_none(baseline) else baseline_kind(baseline).mode


@by_type(_mode_of)
def mode_baseline(baseline, sets, choice, S):
    """The baseline's parameters in a mode (its kind's ``mode``, :class:`~uvms.control.baseline_kernels.
    BaselineKind`; the compliance controller has none)."""


Choice = record("Choice", "tasks k plan directions", """A mode and its plan: the active tasks in order and how many,
per slot the joint given up (or YIELDED) and the yielded directions (k × 6).""")


# --- eqs. 26-28: the joints given up, or a yielded direction -------------------------------------------------------
@jit
def _sorted_joints(distance, joints):
    """The joints by increasing distance, ties in joint order (a stable sort)."""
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


PlanContext = record("PlanContext", "set_rows top yield_rows distance order free", """What the plan of every mode
needs at q: the set tasks' rows, the rows of the regular levels but the joint level (the higher levels of the s_k
test; the yield level's first), the yield level's rows, each joint's |θ − θ_C|, the joint level's joints in that
order, and the joints outside the joint level (free for the higher levels in every mode).""")


@jit
def _top(ctx, tasks, slot, directions, n_dirs, yield_in_top):
    """The rows above the joint task for ``tasks[:slot + 1]``: the set tasks', then the regular levels' but the
    joint level's, in order, the yield level on the complement of ``directions[:n_dirs]``."""
    nv = ctx.top.shape[1]
    n_yield = ctx.yield_rows.shape[0]
    out = np.zeros((slot + 1 + ctx.top.shape[0] - n_dirs, nv))
    for s in range(slot + 1):
        for c in range(nv):
            out[s, c] = ctx.set_rows[tasks[s], c]
    at = slot + 1
    i = 0
    while i < ctx.top.shape[0]:
        if i == yield_in_top and n_dirs > 0:
            P = _complement(directions, n_dirs, n_yield)
            for a in range(P.shape[0]):
                for c in range(nv):
                    v = 0.0
                    for b in range(n_yield):
                        v += P[a, b] * ctx.yield_rows[b, c]
                    out[at, c] = v
                at += 1
            i += n_yield
            continue
        for c in range(nv):
            out[at, c] = ctx.top[i, c]
        at += 1
        i += 1
    return out


@jit
def _measure(top, free, done, n_done, j):
    """|det| of the s_k test: ``top`` on the base, the joints outside the joint level (``free``), the joints done
    and j (j < 0: none); inf when that is not square (σ_min guards the hierarchy then)."""
    n_free = free.shape[0]
    n = 6 + n_free + n_done + (1 if j >= 0 else 0)
    if top.shape[0] != n:
        return math.inf
    M = np.empty((n, n))
    for a in range(n):
        for c in range(6):
            M[a, c] = top[a, c]
        for c in range(n_free):
            M[a, 6 + c] = top[a, 6 + free[c]]
        for c in range(n_done):
            M[a, 6 + n_free + c] = top[a, 6 + done[c]]
        if j >= 0:
            M[a, n - 1] = top[a, 6 + j]
    return abs_determinant(M)


@jit
def _needed_direction(ctx, tasks, slot, done, n_done, directions, n_dirs, out):
    """The unit direction (into ``out``) that set task ``tasks[slot]`` needs of the yield level: its row on the base
    and the joints given up so far, as a combination of the yield level's rows there (least squares), without
    the directions yielded already; False when there is none."""
    m = ctx.yield_rows.shape[0]
    n = 6 + n_done
    Yt = np.empty((n, m))
    b = np.empty(n)
    for a in range(n):
        col = a if a < 6 else 6 + done[a - 6]
        b[a] = ctx.set_rows[tasks[slot], col]
        for c in range(m):
            Yt[a, c] = ctx.yield_rows[c, col]
    x = np.empty(m)
    if not least_squares_qr(Yt, b, x):
        return False
    if n_dirs > 0:
        P = _complement(directions, n_dirs, m)
        y = np.zeros(m)
        for i in range(P.shape[0]):
            s = 0.0
            for c in range(m):
                s += P[i, c] * x[c]
            for c in range(m):
                y[c] += s * P[i, c]
        x = y
    norm = math.sqrt(dot(x, x))
    if norm == 0.0:
        return False
    for c in range(m):
        out[c] = x[c] / norm
    return True


@jit
def choose_plan(ctx, sets, mode, choice, yield_in_top):
    """The plan of the mode ``choice.tasks[:k]`` into ``choice.plan`` and ``choice.directions``: per slot the joint
    the joint task gives up, k = argmin |θ − θ_C| among the joints that pass the s_k test (eq. 26), kept while it
    is within θ_δ of the best other one (eq. 28), or, when no joint passes, the direction the yield level gives
    up (kept while the task needs about the same one)."""
    opts = sets.options
    tasks, k = choice.tasks, choice.k
    n_j = ctx.order.shape[0]
    done = np.empty(max(k, 1), dtype=np.int64)
    n_done = 0
    dirs = np.zeros((max(k, 1), 6))
    n_dirs = 0
    yielding = sets.yield_level >= 0
    candidates = np.empty(n_j, dtype=np.int64)
    measure = np.full(ctx.distance.shape[0], 0.0)
    need = np.zeros(6)
    for slot in range(k):
        kept = mode.kept[tasks[slot]]
        if kept == YIELDED and yielding:  # keep the yielded direction while the task needs about it
            if _needed_direction(ctx, tasks, slot, done, n_done, dirs, n_dirs, need):
                cos = 0.0
                for c in range(6):
                    cos += need[c] * mode.kept_directions[tasks[slot], c]
                for c in range(6):
                    dirs[n_dirs, c] = mode.kept_directions[tasks[slot], c]
                top = _top(ctx, tasks, slot, dirs, n_dirs + 1, yield_in_top)
                if abs(cos) >= opts.yield_cos and \
                        _measure(top, ctx.free, done, n_done, NO_JOINT) > opts.swap_tolerance:
                    choice.plan[slot] = YIELDED
                    for c in range(6):
                        choice.directions[slot, c] = dirs[n_dirs, c]
                    n_dirs += 1
                    continue
        top = _top(ctx, tasks, slot, dirs, n_dirs, yield_in_top)
        n_c = 0
        for a in range(n_j):
            j = ctx.order[a]
            taken = False
            for s in range(n_done):
                taken = taken or done[s] == j
            if not taken:
                candidates[n_c] = j
                n_c += 1
        kp = NO_JOINT
        for a in range(n_c):
            if candidates[a] == kept:
                kp = kept
        bound = opts.swap_tolerance
        kept_bound = opts.swap_tolerance
        if opts.swap_relative > 0.0:  # valid: |s_k| beyond the tolerance and that fraction of the best
            best = 0.0
            for a in range(n_c):
                measure[candidates[a]] = _measure(top, ctx.free, done, n_done, candidates[a])
                best = max(best, measure[candidates[a]])
            bound = max(opts.swap_tolerance, opts.swap_relative * best)
            kept_bound = max(opts.swap_tolerance, 0.5 * opts.swap_relative * best)  # (hysteresis for k_p)
        other = NO_JOINT
        kp_valid = False
        kp_tested = kp == NO_JOINT
        for a in range(n_c):  # nearest first: the nearest valid joint but k_p, and whether k_p is valid
            j = candidates[a]
            if opts.swap_relative > 0.0:
                value = measure[j]
            elif j == kp or other == NO_JOINT:
                value = _measure(top, ctx.free, done, n_done, j)
            else:
                value = 0.0
            if j == kp:
                kp_valid = value > (kept_bound if opts.swap_relative > 0.0 else opts.swap_tolerance)
                kp_tested = True
            elif other == NO_JOINT and value > bound:
                other = j
            if other != NO_JOINT and kp_tested:
                break
        if other == NO_JOINT and not kp_valid:
            if yielding and _needed_direction(ctx, tasks, slot, done, n_done, dirs, n_dirs, need):
                choice.plan[slot] = YIELDED  # no joint can: the yield level gives up the direction the task needs
                for c in range(6):
                    choice.directions[slot, c] = need[c]
                    dirs[n_dirs, c] = need[c]
                n_dirs += 1
                continue
            for a in range(n_c):  # choose among all (σ_min guards the hierarchy)
                if candidates[a] != kp:
                    other = candidates[a]
                    break
            kp_valid = kp != NO_JOINT
        keep = kp_valid and (other == NO_JOINT or ctx.distance[kp] <= opts.theta_delta + ctx.distance[other])
        choice.plan[slot] = kp if keep else other
        done[n_done] = choice.plan[slot]
        n_done += 1


# --- the decision ---------------------------------------------------------------------------------------------------
@inlined
def decide(ctl, state, refs, q, zeta, t, out):
    """The period's control (module docstring) into ``out`` (:data:`Decision`) and ``state.next``; returns OK,
    SINGULAR_INACTIVE or SINGULAR (``out.problem`` = [level, σ_min])."""
    return _decide(ctl.sets, ctl, state, refs, q, zeta, t, out)


def _plain_hierarchy(sets, ctl, state, refs, q, zeta, t, out):
    return plain_decision(ctl, state, refs, q, zeta, out)


@by_part("sets", absent=_plain_hierarchy)  # (a hierarchy with set tasks compiles no code of a plain one)
def _decide(sets, ctl, state, refs, q, zeta, t, out):
    return set_based_decision(ctl, sets, state, refs, q, zeta, t, out)


@jit
def plain_decision(ctl, state, refs, q, zeta, out):
    """A hierarchy without set tasks: its step, its observer."""
    nv = zeta.shape[0]
    r = ctl.program.offsets.shape[0] - 1
    step = out.step
    terms = model_terms(ctl.model, q, zeta, ctl.dynamics)
    controller_step(ctl.model, terms, ctl.program, refs, ctl.baseline, q, zeta, step)
    if step[5 * nv + r] >= 0.0:
        out.problem[0] = step[5 * nv + r] + 1
        out.problem[1] = step[5 * nv + int(step[5 * nv + r])]
        return SINGULAR_INACTIVE
    for c in range(nv):
        out.tau[c] = step[c]
    _observe(ctl.observer, state, step, nv, r, out)
    for lvl in range(r):
        out.level_sigma[lvl] = step[5 * nv + lvl]
        out.offsets[lvl] = ctl.program.offsets[lvl]
    out.offsets[r] = ctl.program.offsets[r]
    out.n_levels[0] = r
    out.blend[0] = 1.0
    out.switched[0] = 0.0
    return OK


@inlined
def _observe(observer, state, step, nv, r, out):
    """The observer's update from a step's p and β; its compensation subtracted from τ (``out.tau``)."""
    if not observing(observer):
        return
    m = 5 * nv + r + 1
    observer_step(observer, state.observer, state.observer_flags, step[m:m + nv], step[m + nv:m + 2 * nv],
                  state.observer_next, state.observer_flags_next)
    for c in range(nv):
        if observer.compensate:
            out.tau[c] -= state.observer_next[COMPENSATION, c]
        out.estimate[c] = state.observer_next[ESTIMATE, c]
    out.frozen[0] = state.observer_flags_next[FROZEN]


@inlined
def set_based_decision(ctl, sets, state, refs, q, zeta, t, out):
    model, base = ctl.model, ctl.program
    nv = zeta.shape[0]
    n = sets.kinds.shape[0]
    r0 = base.offsets.shape[0] - 1
    mode = state.mode
    nxt = state.next
    _copy_mode(mode, nxt)
    # 1. the set tasks at (q, ζ)
    sigma = np.empty(n)
    sd = np.empty(n)
    jdz = np.empty(n)
    set_rows = np.zeros((n, nv))
    set_tasks_kinematics(model, sets, base.external, q, zeta, sigma, jdz, set_rows)
    terms = model_terms(model, q, zeta, ctl.dynamics)  # (one kinematic pass and M, C, D, g for every mode)
    for i in range(n):
        sd[i] = dot(set_rows[i], zeta)
        out.set_values[i, 0], out.set_values[i, 1], out.set_values[i, 2] = sigma[i], sd[i], math.nan
    active = np.zeros(n, dtype=np.bool_)  # (before this decision)
    for s in range(mode.n_active[0]):
        active[mode.active[s]] = True
    candidate = np.empty(n, dtype=np.bool_)
    held = np.empty(n, dtype=np.bool_)  # active tasks that no mode may leave out, whatever its torque
    p = sets.policy
    for i in range(n):
        candidate[i] = active[i] or not (sets.table[i, 3] < sigma[i] < sets.table[i, 4])
        held[i] = must_stay_active(p.family, p.hysteresis, p.min_dwell_s, sigma[i], active[i],
                                   t - mode.switch_times[i], sets.table[i, 3], sets.table[i, 4])
    # θ_C: the joint task's position reference, else the joints where they are
    jl = sets.joint_level
    a_j, b_j = base.offsets[jl], base.offsets[jl + 1]
    distance = np.zeros(nv - 6)
    joints = np.empty(b_j - a_j, dtype=np.int64)
    for i in range(b_j - a_j):
        joints[i] = base.joint_list[base.args[jl] + i]
        theta_C = refs.x_des[a_j + i] if refs.has_position[jl] != 0 else q[7 + joints[i]]
        distance[joints[i]] = abs(q[7 + joints[i]] - theta_C)
    ctx_ready = False
    ctx = PlanContext(set_rows, np.zeros((0, nv)), np.zeros((0, nv)), distance, joints, np.zeros(0, dtype=np.int64))
    yield_in_top = -1
    # 2. the modes in order
    n_modes = sets.modes.shape[0]
    size = step_output_size(nv, n + r0)
    steps = np.empty((n_modes, size))
    taus = np.empty((n_modes, nv))
    plans = np.full((n_modes, max(n, 1)), NO_JOINT, dtype=np.int64)
    directions = np.zeros((n_modes, max(n, 1), 6))
    evaluated = np.zeros(n_modes, dtype=np.bool_)
    compensation = np.zeros(nv)
    prior_force = np.zeros(nv)
    observed = not observing(ctl.observer)  # (nothing to observe)
    chosen = -1
    last_candidate = -1
    for m in range(n_modes):
        ok = True
        for s in range(sets.mode_sizes[m]):
            ok = ok and candidate[sets.modes[m, s]]
        if ok:
            last_candidate = m
    n_candidates, n_held = 0, 0
    for i in range(n):
        n_candidates += 1 if candidate[i] else 0
        n_held += 1 if held[i] else 0
    # the last candidate mode holds every candidate task: it passes (its inactive tasks are inside their sets), so
    # the modes that fail whatever their torque are never needed (not even by the fallback below)
    skip_held = sets.mode_sizes[last_candidate] == n_candidates
    for m in range(n_modes):
        k = sets.mode_sizes[m]
        ok = True
        for s in range(k):
            ok = ok and candidate[sets.modes[m, s]]
        if skip_held and k > 0:  # (never the inactive mode: its torque is the prior and the observer's sample)
            kept = 0
            for s in range(k):
                kept += 1 if held[sets.modes[m, s]] else 0
            ok = ok and kept == n_held
        if not ok:
            continue
        choice = Choice(sets.modes[m], k, plans[m], directions[m])
        if k > 0:
            if not ctx_ready:
                ctx, yield_in_top = _plan_context(model, base, sets, terms, q, zeta, set_rows, distance, joints)
                ctx_ready = True
            choose_plan(ctx, sets, mode, choice, yield_in_top)
            program, mode_refs, S = mode_program(base, refs, sets, choice, sigma)
            baseline = mode_baseline(ctl.baseline, sets, choice, S)
            controller_step(model, terms, program, mode_refs, baseline, q, zeta, steps[m])
        else:
            controller_step(model, terms, base, refs, ctl.baseline, q, zeta, steps[m])
        r = k + r0
        step = steps[m]
        if step[5 * nv + r] >= 0.0:  # a singular level
            level = int(step[5 * nv + r])
            out.problem[0] = level + 1
            out.problem[1] = step[5 * nv + level]
            if k == 0:
                return SINGULAR_INACTIVE  # Algorithm 1's prior is this hierarchy's torque: nothing can be decided
            if m == last_candidate:
                return SINGULAR
            nxt.skipped[0] += 1
            continue
        evaluated[m] = True
        if not observed:  # once per period, from the first hierarchy computed (p and β are the model's)
            _observe_into(ctl.observer, state, step, nv, r, compensation, prior_force, out)
            observed = True
        for c in range(nv):
            taus[m, c] = step[c] - compensation[c]
        passes = True
        if n > k:
            tau_prior = np.empty(nv)
            for c in range(nv):
                tau_prior[c] = taus[m, c] + prior_force[c]
            zeta_dot = forward_dynamics_kernel(model.body, model.ints, model.current, q, zeta, tau_prior)
            for i in range(n):
                in_mode = False
                for s in range(k):
                    in_mode = in_mode or sets.modes[m, s] == i
                if in_mode:
                    continue
                sdd = dot(set_rows[i], zeta_dot) + jdz[i]
                if k == 0:
                    out.set_values[i, 2] = sdd
                sd_test, sdd_test = _cone_rates(ctl.baseline, set_rows[i], sd[i], sdd, step, nv)
                if not may_be_inactive(p.family, p.look_ahead_s, p.velocity_tolerance, p.hysteresis, p.min_dwell_s,
                                       sigma[i], sd_test, sdd_test, active[i], t - mode.switch_times[i],
                                       sets.table[i, 3], sets.table[i, 4]):
                    passes = False
                    break
        if passes:
            chosen = m
            break
    if chosen < 0:  # no mode keeps every inactive task in its cone: the most active one evaluated
        for m in range(n_modes):
            if evaluated[m] and (chosen < 0 or sets.mode_sizes[m] >= sets.mode_sizes[chosen]):
                if chosen < 0 or sets.mode_sizes[m] > sets.mode_sizes[chosen]:
                    chosen = m
    # 3. the bookkeeping
    k = sets.mode_sizes[chosen]
    r = k + r0
    switched = k != mode.n_active[0]
    for s in range(k):
        switched = switched or sets.modes[chosen, s] != mode.active[s]
    if switched:
        for i in range(n):
            now = False
            for s in range(k):
                now = now or sets.modes[chosen, s] == i
            if active[i] != now:
                nxt.switch_times[i] = t
        if sets.policy.blend_time_s > 0.0:
            nxt.blend_t0[0] = t
            nxt.blend_n[0] = mode.n_active[0]
            for s in range(n):
                nxt.blend_active[s] = mode.active[s]
                nxt.blend_plan[s] = mode.plan[s]
                for c in range(6):
                    nxt.blend_directions[s, c] = mode.directions[s, c]
    for c in range(nv):
        out.tau[c] = steps[chosen, c]  # (blended without the compensation, which is subtracted below)
    alpha = 1.0
    if not math.isnan(nxt.blend_t0[0]):
        alpha = smoothstep((t - nxt.blend_t0[0]) / sets.policy.blend_time_s)
        if alpha >= 1.0:
            nxt.blend_t0[0] = np.nan
        else:
            old = _blend_from(ctl, sets, nxt, terms, refs, q, zeta, sigma, steps, plans, directions, evaluated)
            for c in range(nv):
                out.tau[c] = (1.0 - alpha) * old[c] + alpha * out.tau[c]
    for c in range(nv):
        out.tau[c] -= compensation[c]
    nxt.n_active[0] = k
    for s in range(n):
        nxt.active[s] = sets.modes[chosen, s] if s < k else -1
        nxt.plan[s] = plans[chosen, s] if s < k else NO_JOINT
        for c in range(6):
            nxt.directions[s, c] = directions[chosen, s, c] if s < k else 0.0
    for s in range(k):  # eq. 28's memory: the entry each task kept, also across deactivations
        i = sets.modes[chosen, s]
        nxt.kept[i] = plans[chosen, s]
        for c in range(6):
            nxt.kept_directions[i, c] = directions[chosen, s, c]
    # what the caller logs (a yielded slot reads n_joints + 1, past every joint of the vehicle)
    n_joints = nv - 6
    for i in range(n):
        out.active[i] = 0.0
        out.excluded[i] = 0.0
    for s in range(k):
        out.active[sets.modes[chosen, s]] = 1.0
        out.excluded[s] = n_joints + 1.0 if plans[chosen, s] == YIELDED else plans[chosen, s] + 1.0
    out.blend[0] = alpha
    out.switched[0] = 1.0 if switched else 0.0
    step = steps[chosen]
    for lvl in range(r0):
        out.level_sigma[lvl] = step[5 * nv + k + lvl]
    for c in range(step.shape[0]):
        out.step[c] = step[c]
    out.n_levels[0] = r
    _mode_offsets(base, sets, choice_of(sets, chosen, plans, directions), out.offsets)
    return OK


@jit
def choice_of(sets, m, plans, directions):
    return Choice(sets.modes[m], sets.mode_sizes[m], plans[m], directions[m])


@jit
def _mode_offsets(base, sets, choice, offsets):
    """The level offsets of a mode (its set tasks, then the regular levels' rows in the mode)."""
    _, dims = _row_map(base, sets, choice.plan, choice.directions, choice.k)
    for s in range(choice.k + 1):
        offsets[s] = s
    row = choice.k
    for lvl in range(dims.shape[0]):
        row += dims[lvl]
        offsets[choice.k + lvl + 1] = row


@inlined
def _observe_into(observer, state, step, nv, r, compensation, prior_force, out):
    """The observer's update from the first hierarchy of the period: its compensation (when it compensates), the
    force the acceleration prior assumes (τ̂_ext, when in the prior), the estimate and freeze flag logged."""
    if not observing(observer):
        return
    m = 5 * nv + r + 1
    observer_step(observer, state.observer, state.observer_flags, step[m:m + nv], step[m + nv:m + 2 * nv],
                  state.observer_next, state.observer_flags_next)
    for c in range(nv):
        compensation[c] = state.observer_next[COMPENSATION, c] if observer.compensate else 0.0
        prior_force[c] = state.observer_next[ESTIMATE, c] if observer.in_prior else 0.0
        out.estimate[c] = state.observer_next[ESTIMATE, c]
    out.frozen[0] = state.observer_flags_next[FROZEN]


def _measured_rates(baseline, row, sd, sdd, step, nv):
    return sd, sdd


def _cone_of(baseline, *_):
    if is_none(baseline) or baseline_kind(baseline).cone is None:
        return _measured_rates
    return baseline_kind(baseline).cone


@by_type(_cone_of)
def _cone_rates(baseline, row, sd, sdd, step, nv):
    """(σ̇, σ̈) of an inactive set task's activation test: the measured σ̇ and the acceleration prior, or the
    baseline kind's own (TPIK: the velocity-level cone σ̇ = J_σζ_ref of the candidate mode and no acceleration)."""


@jit
def _plan_context(model, base, sets, terms, q, zeta, set_rows, distance, joints):
    """The rows of the regular levels at q for the plans: all but the joint level's (the yield level's first),
    and the yield level's own; the joints by their distance to θ_C. Returns (context, where the yield level's rows
    start among the top rows, −1 without one)."""
    A, _, _ = tasks_at(model, base, terms, q, zeta, FALSE)
    nv = A.shape[1]
    offsets = base.offsets
    jl, yl = sets.joint_level, sets.yield_level
    n_top = offsets[offsets.shape[0] - 1] - (offsets[jl + 1] - offsets[jl])
    top = np.empty((n_top, nv))
    at = 0
    yield_in_top = -1
    for lvl in range(offsets.shape[0] - 1):
        if lvl == jl:
            continue
        if lvl == yl:
            yield_in_top = at
        for i in range(offsets[lvl], offsets[lvl + 1]):
            for c in range(nv):
                top[at, c] = A[i, c]
            at += 1
    yield_rows = np.zeros((0, nv))
    if yl >= 0:
        yield_rows = A[offsets[yl]:offsets[yl + 1]].copy()
    in_level = np.zeros(nv - 6, dtype=np.bool_)
    for i in range(joints.shape[0]):
        in_level[joints[i]] = True
    free = np.empty(nv - 6 - joints.shape[0], dtype=np.int64)
    at = 0
    for j in range(nv - 6):
        if not in_level[j]:
            free[at] = j
            at += 1
    return PlanContext(set_rows, top, yield_rows, distance, _sorted_joints(distance, joints), free), yield_in_top


@inlined
def _blend_from(ctl, sets, nxt, terms, refs, q, zeta, sigma, steps, plans, directions, evaluated):
    """τ (without compensation) of the mode a blend starts from: evaluated this period with the same plan, or
    its hierarchy now."""
    nv = zeta.shape[0]
    k_old = nxt.blend_n[0]
    for m in range(sets.modes.shape[0]):
        if not evaluated[m] or sets.mode_sizes[m] != k_old:
            continue
        same = True
        for s in range(k_old):
            same = same and sets.modes[m, s] == nxt.blend_active[s] and plans[m, s] == nxt.blend_plan[s]
            for c in range(6):
                same = same and directions[m, s, c] == nxt.blend_directions[s, c]
        if same:
            return steps[m, 0:nv].copy()
    choice = Choice(nxt.blend_active, k_old, nxt.blend_plan, nxt.blend_directions)
    r0 = ctl.program.offsets.shape[0] - 1
    step = np.empty(step_output_size(nv, k_old + r0))
    if k_old == 0:
        controller_step(ctl.model, terms, ctl.program, refs, ctl.baseline, q, zeta, step)
    else:
        program, mode_refs, S = mode_program(ctl.program, refs, sets, choice, sigma)
        controller_step(ctl.model, terms, program, mode_refs, mode_baseline(ctl.baseline, sets, choice, S), q, zeta,
                        step)
    return step[0:nv].copy()


@inlined
def _copy_mode(src, dst):
    copy_vector(dst.active, src.active)
    copy_vector(dst.n_active, src.n_active)
    copy_vector(dst.plan, src.plan)
    copy_matrix(dst.directions, src.directions)
    copy_vector(dst.kept, src.kept)
    copy_matrix(dst.kept_directions, src.kept_directions)
    copy_vector(dst.switch_times, src.switch_times)
    copy_vector(dst.blend_t0, src.blend_t0)
    copy_vector(dst.blend_active, src.blend_active)
    copy_vector(dst.blend_n, src.blend_n)
    copy_vector(dst.blend_plan, src.blend_plan)
    copy_matrix(dst.blend_directions, src.blend_directions)
    copy_vector(dst.skipped, src.skipped)


@inlined
def commit(ctl, state):
    """Keep the period's decision: the new mode and the observer's update (its τ_{k−1} row as it was, until
    :func:`actuated`)."""
    commit_mode(ctl.observer, state)


@inlined
def commit_mode(observer, state):
    """:func:`commit` with the controller's observer parameters (all it reads of the controller)."""
    _copy_mode(state.next, state.mode)
    _commit_observer(observer, state)


@inlined
def _commit_observer(observer, state):
    if not observing(observer):
        return
    copy_matrix(state.observer, state.observer_next)
    copy_vector(state.observer_flags, state.observer_flags_next)


@inlined
def actuated(ctl, state, allocated, delivered):
    """The observer's τ_{k−1} for the next period: the force allocated in this period, or the one delivered
    through the actuators' lag."""
    observer_actuated(ctl.observer, state, allocated, delivered)


@inlined
def observer_actuated(observer, state, allocated, delivered):
    """:func:`actuated` with the controller's observer parameters."""
    if not observing(observer):
        return
    force = delivered if observer.delivered else allocated
    for c in range(force.shape[0]):
        state.observer[APPLIED, c] = force[c]

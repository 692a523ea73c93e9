"""One whole controller step in compiled code, on a hierarchy's :data:`~uvms.control.program.TaskProgram`.

The Python path of :class:`~uvms.control.controller.HierarchicalComplianceController` (the textbook forms of
:mod:`uvms.control.hierarchy`) calls the model and every task separately; these kernels do the same
algorithm (docs/controller.md §5) in one call: the body Jacobians and their derivatives of one kinematic pass give M, C, D, g, every task
Jacobian and Ȧ at q, hence the exact J̄̇; the directional difference of §4a, when asked for, needs only M and the
task Jacobians at q ⊕ ±hζ. The task kinds are those of :mod:`uvms.control.program` (tests compare both paths).

``out`` of a controller step, for nv DOF and r levels (:func:`step_output_size`):
[τ, F, x̃, ẋ̃, ṽ (nv each), σ_min per level (r), the first level with σ_min below the bound or −1, the momentum
p = Mζ_r and its bias β = Cᵀζ_r − Dζ_r − g (nv each, for the momentum observer of :mod:`uvms.control.observer`)].
"""

from __future__ import annotations

import math

import numpy as np

from uvms.control.hierarchy import (
    apply_T,
    extended_jacobian_derivative_kernel,
    extended_jacobian_kernel,
    jbar_dot_from_factors,
    level_sigma_min,
    lower_block_inverses,
    whiten,
)
from uvms.control.program import EXTERNAL, FRAME, HULL, JOINTS, PROJECTED, ROLL_PITCH, SPHERE
from uvms.control.tasks.hull import hull_task_floats_kinematics
from uvms.dynamics.integrator import retract
from uvms.dynamics.kernels import (
    _frame_offset,
    _twist_to_child,
    assemble_from_jacobians,
    body_jacobians,
    body_velocities_into,
    crba_from_rotations,
    kinematics_into,
    relative_velocity,
)
from uvms.linalg import matvec, matvec_transposed, solve_lower, solve_lower_vec, solve_upper_vec
from uvms.records import by_part, record
from uvms.spatial import FALSE, TRUE, inlined, jit, rotation_log, rotation_to_rpy

# where EXTERNAL rows are taken (q, or q ⊕ ±hζ): values, not literals (one compiled signature, see uvms.spatial.TRUE)
AT_Q, AT_PLUS, AT_MINUS = np.int64(0), np.int64(1), np.int64(-1)


@jit
def stack_task_jacobians(model, program, J, Jd, R_base, p_base, zeta):
    """A = [J_1; …; J_r] and Ȧ along ζ, from the body Jacobians J and J̇ (n_bodies, nv, 6) of one configuration
    (J̇ along the same ζ); the rows of HULL and EXTERNAL levels are left zero (:func:`special_rows`)."""
    frames, ints = model.frames, model.ints
    kinds, args, offsets, floats = program.kinds, program.args, program.offsets, program.floats
    nv = J.shape[1]
    nb = ints[0]
    A = np.zeros((nv, nv))
    A_dot = np.zeros((nv, nv))
    col = np.empty(6)
    for lvl in range(kinds.shape[0]):
        row0 = offsets[lvl]
        kind = kinds[lvl]
        if kind == FRAME or kind == PROJECTED:  # a frame fixed on body b: the same adjoint maps J_b and J̇_b
            f = args[lvl] if kind == FRAME else int(floats[args[lvl]])
            b = ints[2 + nb + f]
            Rf, pf = _frame_offset(frames, f)
            rows = np.zeros((6, nv))
            rows_dot = np.zeros((6, nv))
            for c in range(6 + b):
                _twist_to_child(Rf, pf, J[b, c], col)
                for r in range(6):
                    rows[r, c] = col[r]
                _twist_to_child(Rf, pf, Jd[b, c], col)
                for r in range(6):
                    rows_dot[r, c] = col[r]
            if kind == FRAME:
                for r in range(6):
                    for c in range(nv):
                        A[row0 + r, c] = rows[r, c]
                        A_dot[row0 + r, c] = rows_dot[r, c]
            else:  # P J and P J̇ with the m' × 6 rows P
                o = args[lvl]
                m = int(floats[o + 1])
                for a in range(m):
                    for c in range(nv):
                        s = 0.0
                        sd = 0.0
                        for r in range(6):
                            s += floats[o + 2 + 6 * a + r] * rows[r, c]
                            sd += floats[o + 2 + 6 * a + r] * rows_dot[r, c]
                        A[row0 + a, c] = s
                        A_dot[row0 + a, c] = sd
        elif kind == JOINTS:  # constant rows: J̇ = 0
            for r in range(offsets[lvl + 1] - row0):
                A[row0 + r, 6 + program.joint_list[args[lvl] + r]] = 1.0
        elif kind == SPHERE:  # J = [−uᵀ, 0, 0] with u = R_bᵀn̂; J̇ = [((I − n̂n̂ᵀ)ṗ_b/σ)ᵀR_b + (ω × u)ᵀ, 0, 0]
            o = args[lvl]
            d = np.empty(3)
            for k in range(3):
                d[k] = floats[o + k] - p_base[k]
            sigma = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            u = np.empty(3)
            for c in range(3):
                u[c] = (d[0] * R_base[0, c] + d[1] * R_base[1, c] + d[2] * R_base[2, c]) / sigma
                A[row0, c] = -u[c]
            pd = np.empty(3)  # ṗ_b = R_b v
            for k in range(3):
                pd[k] = R_base[k, 0] * zeta[0] + R_base[k, 1] * zeta[1] + R_base[k, 2] * zeta[2]
            npd = (d[0] * pd[0] + d[1] * pd[1] + d[2] * pd[2]) / sigma
            w0, w1, w2 = zeta[3], zeta[4], zeta[5]
            cross = (w1 * u[2] - w2 * u[1], w2 * u[0] - w0 * u[2], w0 * u[1] - w1 * u[0])
            for c in range(3):
                s = 0.0
                for k in range(3):
                    s += (pd[k] - d[k] / sigma * npd) * R_base[k, c]
                A_dot[row0, c] = s / sigma + cross[c]
        elif kind == ROLL_PITCH:
            roll_pitch_rows(R_base, zeta, A, A_dot, row0)
    return A, A_dot


@jit
def roll_pitch_rows(R_base, zeta, A, A_dot, row0):
    """The rows of the base's roll φ and pitch θ (ZYX Euler angles): φ̇ = ω_x + sφ tθ ω_y + cφ tθ ω_z,
    θ̇ = cφ ω_y − sφ ω_z, and their derivatives along ζ (singular at θ = ±90°)."""
    rpy = rotation_to_rpy(R_base)
    sf, cf = math.sin(rpy[0]), math.cos(rpy[0])
    tt, ct = math.tan(rpy[1]), math.cos(rpy[1])
    w0, w1, w2 = zeta[3], zeta[4], zeta[5]
    roll_rate = w0 + sf * tt * w1 + cf * tt * w2
    pitch_rate = cf * w1 - sf * w2
    sec2 = 1.0 / (ct * ct)
    A[row0, 3], A[row0, 4], A[row0, 5] = 1.0, sf * tt, cf * tt
    A[row0 + 1, 4], A[row0 + 1, 5] = cf, -sf
    A_dot[row0, 4] = cf * tt * roll_rate + sf * sec2 * pitch_rate
    A_dot[row0, 5] = -sf * tt * roll_rate + cf * sec2 * pitch_rate
    A_dot[row0 + 1, 4] = -sf * roll_rate
    A_dot[row0 + 1, 5] = -cf * roll_rate


@inlined
def special_rows(model, program, q, zeta, A, A_dot, derivative, values, where):
    """The rows of the HULL levels (their σ into ``values``; with ``derivative`` their analytic J̇ into Ȧ) and of
    the EXTERNAL levels (the rows evaluated in Python at q, or at q ⊕ ±hζ: ``where``). A program without such
    levels calls no kernel (docs/engine.md, "What a period costs")."""
    _hull_rows(program.hull, model, program, q, zeta, A, A_dot, derivative, values)
    _external_rows(program.external, program, A, values, where)


def _no_hull_rows(hull, model, program, q, zeta, A, A_dot, derivative, values):
    return


@by_part("hull", absent=_no_hull_rows, inline=True)
def _hull_rows(hull, model, program, q, zeta, A, A_dot, derivative, values):
    _hull_rows_kernel(model, program, q, zeta, A, A_dot, derivative, values)


@jit
def _hull_rows_kernel(model, program, q, zeta, A, A_dot, derivative, values):
    nv = zeta.shape[0]
    J = np.empty(nv)
    J_dot = np.empty(nv)
    for lvl in range(program.kinds.shape[0]):
        if program.kinds[lvl] != HULL:
            continue
        row = program.offsets[lvl]
        values[lvl], _, _ = hull_task_floats_kinematics(model.body, model.ints, program.floats, program.args[lvl],
                                                        q, zeta, J, J_dot, derivative)
        for c in range(nv):
            A[row, c] = J[c]
            if derivative:
                A_dot[row, c] = J_dot[c]


def _no_external_rows(external, program, A, values, where):
    return


@by_part("external", absent=_no_external_rows, inline=True)
def _external_rows(external, program, A, values, where):
    _external_rows_kernel(external, program, A, values, where)


@jit
def _external_rows_kernel(external, program, A, values, where):
    """(Ȧ of the EXTERNAL rows is the §4a difference: such a program has no exact J̄̇.)"""
    rows = external.rows if where == AT_Q else (external.rows_plus if where == AT_PLUS else external.rows_minus)
    for lvl in range(program.kinds.shape[0]):
        if program.kinds[lvl] != EXTERNAL:
            continue
        a, b = program.offsets[lvl], program.offsets[lvl + 1]
        first = program.args[lvl]
        for i in range(b - a):
            for c in range(A.shape[1]):
                A[a + i, c] = rows[first + i, c]
        values[lvl] = external.values[first]


@jit
def task_jacobians_at(model, program, q, R_w, p_w, R_rel, where, values):
    """A at q (``where``: which EXTERNAL rows), σ of the HULL levels into ``values``; R_w, p_w, R_rel are filled
    with the kinematics of q."""
    kinematics_into(model.body, model.ints, q, R_w, p_w, R_rel)
    zeta = np.zeros(q.shape[0] - 1)
    J, Jd = body_jacobians(model.body, model.ints, R_rel, zeta, FALSE)
    A, A_dot = stack_task_jacobians(model, program, J, Jd, R_w[0], p_w[0], zeta)
    special_rows(model, program, q, zeta, A, A_dot, FALSE, values, where)
    return A


ModelTerms = record("ModelTerms", "R_w p_w R_rel J J_dot M C D g", """The model at (q, ζ) from one kinematic pass
(:func:`model_terms`), which every hierarchy of a period shares: the bodies' world rotations and positions and
their parent-to-child rotations, their body Jacobians J and J̇ along the fluid-relative ζ_r (n_bodies, nv, 6),
and M, C, D, g at ζ_r (step 2 of docs/controller.md §5; empty, (0, 0) and (0,), for a step that reads none of
them).""")


@jit
def model_terms(model, q, zeta, dynamics):
    """The :data:`ModelTerms` at (q, ζ); M, C, D and g only with ``dynamics``."""
    body, ints = model.body, model.ints
    nb = ints[0]
    R_w = np.empty((nb, 3, 3))
    p_w = np.empty((nb, 3))
    R_rel = np.empty((nb, 3, 3))
    kinematics_into(body, ints, q, R_w, p_w, R_rel)
    zr = relative_velocity(model.current, q, zeta)
    J, Jd = body_jacobians(body, ints, R_rel, zr, TRUE)
    if dynamics:
        nu = np.empty((nb, 6))
        body_velocities_into(body, ints, R_rel, zr, nu)
        M, C, D, g = assemble_from_jacobians(body, ints, R_w, nu, J, Jd)
    else:
        M, C, D, g = np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0)
    return ModelTerms(R_w, p_w, R_rel, J, Jd, M, C, D, g)


@jit
def tasks_at(model, program, terms, q, zeta, derivative):
    """A and Ȧ of a program at the configuration of ``terms`` (step 1 of docs/controller.md §5), and σ of its
    HULL (and EXTERNAL) levels (NaN for the others). Ȧ takes the body J̇ along ζ_r, so it is the exact derivative
    only for a model without current (callers check); the HULL rows of Ȧ only with ``derivative``."""
    A, A_dot = stack_task_jacobians(model, program, terms.J, terms.J_dot, terms.R_w[0], terms.p_w[0], zeta)
    values = np.full(program.kinds.shape[0], np.nan)
    special_rows(model, program, q, zeta, A, A_dot, derivative, values, AT_Q)
    return A, A_dot, values


@jit
def task_errors_into(model, program, refs, q, R_w, p_w, values, x_err):
    """x̃ = x − x^d of the levels with a position reference (zero elsewhere), as the tasks' ``error``: JOINTS,
    SPHERE, ROLL_PITCH and HULL against x^d, FRAME against the desired pose (body-frame pose error), PROJECTED
    its frame's error on its rows, EXTERNAL the error evaluated in Python (or x − x^d where that is NaN)."""
    kinds, args, offsets, floats = program.kinds, program.args, program.offsets, program.floats
    x_des, has_position = refs.x_des, refs.has_position
    for i in range(x_err.shape[0]):
        x_err[i] = 0.0
    for lvl in range(kinds.shape[0]):
        if has_position[lvl] == 0:
            continue
        o = offsets[lvl]
        kind = kinds[lvl]
        if kind == JOINTS:
            for k in range(offsets[lvl + 1] - o):
                x_err[o + k] = q[7 + program.joint_list[args[lvl] + k]] - x_des[o + k]
        elif kind == SPHERE:
            t = args[lvl]
            d0, d1, d2 = floats[t] - q[0], floats[t + 1] - q[1], floats[t + 2] - q[2]
            x_err[o] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - x_des[o]
        elif kind == FRAME:
            _frame_pose_error(model.frames, model.ints, R_w, p_w, args[lvl], refs.pose_des[lvl], x_err, o)
        elif kind == PROJECTED:
            e = np.empty(6)
            _frame_pose_error(model.frames, model.ints, R_w, p_w, int(floats[args[lvl]]), refs.pose_des[lvl], e, 0)
            m = int(floats[args[lvl] + 1])
            for a in range(m):
                s = 0.0
                for r in range(6):
                    s += floats[args[lvl] + 2 + 6 * a + r] * e[r]
                x_err[o + a] = s
        elif kind == HULL:
            x_err[o] = values[lvl] - x_des[o]
        elif kind == ROLL_PITCH:
            rpy = rotation_to_rpy(R_w[0])
            x_err[o] = rpy[0] - x_des[o]
            x_err[o + 1] = rpy[1] - x_des[o + 1]
        elif kind == EXTERNAL:
            _external_errors(program.external, args[lvl], offsets[lvl + 1] - o, x_des, o, x_err)


@jit
def _external_errors(external, first, m, x_des, o, x_err):
    if external is None:
        return
    for i in range(m):
        e = external.errors[first + i]
        x_err[o + i] = external.values[first + i] - x_des[o + i] if math.isnan(e) else e


@jit
def no_current(vc):
    """Whether the uniform current v_c is zero (then ζ_r = ζ)."""
    return vc[0] == 0.0 and vc[1] == 0.0 and vc[2] == 0.0


@jit
def current_bias(M, CD, vc, q, zeta):
    """(C + D)ζ_r + M b, b = [ω × R_bᵀv_c; 0]: what the relative-velocity law puts where (C + D)ζ stands without
    current. The plant is M ζ̇_r + (C + D)ζ_r + g = τ with ζ̇_r = ζ̇ + b (docs/controller.md §3), so with this term
    the closed loop of every level is the one without current (M, C, D at ζ_r, the tasks on the absolute ζ)."""
    zr = relative_velocity(vc, q, zeta)
    c0, c1, c2 = zeta[0] - zr[0], zeta[1] - zr[1], zeta[2] - zr[2]  # R_bᵀ v_c
    b = np.zeros(zeta.shape[0])
    b[0] = zeta[4] * c2 - zeta[5] * c1
    b[1] = zeta[5] * c0 - zeta[3] * c2
    b[2] = zeta[3] * c1 - zeta[4] * c0
    out = matvec(CD, zr)
    Mb = matvec(M, b)
    for i in range(zeta.shape[0]):
        out[i] += Mb[i]
    return out


@jit
def exact_derivatives_kernel(model, program, q, zeta):
    """(J̄̇, Ȧ) exactly (:func:`~uvms.control.hierarchy.jbar_dot_from_factors`) for a model without current."""
    terms = model_terms(model, q, zeta, TRUE)
    A, A_dot, _ = tasks_at(model, program, terms, q, zeta, TRUE)
    return extended_jacobian_derivative_kernel(terms.M, A, terms.C + terms.C.T, A_dot, program.offsets), A_dot


@jit
def difference_derivatives(model, program, q, zeta):
    """(J̄̇, Ȧ) by the directional central difference of §4a along q ⊕ ±hζ, h‖ζ‖ = ``program.fd_step`` (zero at
    rest)."""
    nv = zeta.shape[0]
    Jbar_dot = np.zeros((nv, nv))
    A_dot = np.zeros((nv, nv))
    speed = 0.0
    for k in range(nv):
        speed += zeta[k] * zeta[k]
    speed = math.sqrt(speed)
    if speed > 0.0:
        nb = model.ints[0]
        R_ws = np.empty((nb, 3, 3))
        p_ws = np.empty((nb, 3))
        R_rel = np.empty((nb, 3, 3))
        h = program.fd_step / speed
        values = np.empty(program.kinds.shape[0])
        for sign in (1.0, -1.0):
            qs = retract(q, sign * h * zeta)
            As = task_jacobians_at(model, program, qs, R_ws, p_ws, R_rel, AT_PLUS if sign > 0.0 else AT_MINUS,
                                   values)
            Js = extended_jacobian_kernel(crba_from_rotations(model.body, model.ints, R_rel), As, program.offsets)
            w = sign / (2.0 * h)
            for i in range(nv):
                for j in range(nv):
                    Jbar_dot[i, j] += w * Js[i, j]
                    A_dot[i, j] += w * As[i, j]
    return Jbar_dot, A_dot


@jit
def _frame_pose_error(frames, ints, R_w, p_w, f, pose_des, out, o):
    """out[o:o+6] = [R_cᵀ(p_c − p_d); log(R_dᵀ R_c)]: the body-frame pose error of frame f (CameraTask.error)."""
    b = ints[2 + ints[0] + f]
    Rb, pb = R_w[b], p_w[b]
    Rc = np.empty((3, 3))  # R_c = R_b R_f, p_c = p_b + R_b p_f
    d = np.empty(3)  # p_c − p_d
    for r in range(3):
        for c in range(3):
            Rc[r, c] = Rb[r, 0] * frames[f, c] + Rb[r, 1] * frames[f, 3 + c] + Rb[r, 2] * frames[f, 6 + c]
        d[r] = pb[r] + Rb[r, 0] * frames[f, 9] + Rb[r, 1] * frames[f, 10] + Rb[r, 2] * frames[f, 11] - pose_des[r, 3]
    E = np.empty((3, 3))  # R_dᵀ R_c
    for r in range(3):
        out[o + r] = Rc[0, r] * d[0] + Rc[1, r] * d[1] + Rc[2, r] * d[2]
        for c in range(3):
            E[r, c] = pose_des[0, r] * Rc[0, c] + pose_des[1, r] * Rc[1, c] + pose_des[2, r] * Rc[2, c]
    phi = rotation_log(E)
    for r in range(3):
        out[o + 3 + r] = phi[r]


@jit
def controller_step_kernel(model, terms, program, refs, q, zeta, out):
    """τ of the compact law (docs/controller.md §3) with §2 numerics, in one call, into ``out`` (module docstring),
    on the period's :data:`ModelTerms` (with the dynamics) at (q, ζ).

    J̄̇ and Ȧ: with ``program.exact`` (and a model without current) exactly, from Ṁ = C + Cᵀ and the analytic Ȧ
    of the same kinematic pass (:func:`~uvms.control.hierarchy.jbar_dot_from_factors`); otherwise by the
    directional central difference of §4a (:func:`difference_derivatives`). Position references: for levels with
    ``refs.has_position``, x^d in ``refs.x_des`` or, for FRAME levels, the desired 4 × 4 pose ``refs.pose_des``;
    x̃ = x − x^d as the tasks' ``error``.
    """
    nv = zeta.shape[0]
    offsets = program.offsets
    r = offsets.shape[0] - 1
    vc = model.current
    exact = program.exact and no_current(vc)
    # model terms (the period's kinematic pass) and task Jacobians at q
    M, C, D, g = terms.M, terms.C, terms.D, terms.g
    A, A_dot, values = tasks_at(model, program, terms, q, zeta, exact)
    x_err = out[2 * nv:3 * nv]
    task_errors_into(model, program, refs, q, terms.R_w, terms.p_w, values, x_err)
    CD = np.empty((nv, nv))  # C + D, and Ṁ = C + Cᵀ
    M_dot = np.empty((nv, nv))
    for i in range(nv):
        for j in range(nv):
            CD[i, j] = C[i, j] + D[i, j]
            M_dot[i, j] = C[i, j] + C[j, i]
    # the §2 decomposition at q, without forming Q, T, J̄, J̄⁻¹ or A⁻¹ (they are only applied to vectors)
    L, B, Lb = whiten(M, A)
    Ld_inv, Lam = lower_block_inverses(Lb, offsets)
    Y = solve_lower(Lb, A)  # L_b⁻¹A = blkdiag(L_ii)⁻¹ J̄
    Lt = L.T.copy()
    Lbt = Lb.T.copy()
    Qt = solve_lower(Lb, B).T.copy()  # Q = L_b⁻¹ B
    level_sigma_min(Lb, offsets, out[5 * nv:5 * nv + r])
    out[5 * nv + r] = -1.0
    for lvl in range(r - 1, -1, -1):
        if not out[5 * nv + lvl] >= program.sigma_bound:
            out[5 * nv + r] = lvl
    # J̄̇ and Ȧ: exact, or §4a along q ⊕ ±hζ
    if exact:
        Jbar_dot = jbar_dot_from_factors(L, B, Lb, Qt, Y, M_dot, A_dot, offsets)
    else:
        Jbar_dot, A_dot = difference_derivatives(model, program, q, zeta)
    # compact torque law: τ = g + (C + D)ζ + J̄ᵀF (loops, no array expressions: they compile slowly)
    xd_des, xdd_des = refs.xd, refs.xdd
    xd_err = out[3 * nv:4 * nv]
    Az = matvec(A, zeta)
    for i in range(nv):
        xd_err[i] = Az[i] - xd_des[i]
    v_err = out[4 * nv:5 * nv]
    T_xd = apply_T(Lb, xd_err, offsets)  # ṽ = T ẋ̃
    # ζ^d = A⁻¹ẋ^d = L⁻ᵀ Bᵀ L_b⁻ᵀ L_b⁻¹ ẋ^d
    zeta_des = solve_upper_vec(Lt, matvec_transposed(B, solve_upper_vec(Lbt, solve_lower_vec(Lb, xd_des))))
    Ad_zd = matvec(A_dot, zeta_des)
    rhs = np.empty(nv)  # ẍ^d − Ȧζ^d, then ζ^d − ζ
    for i in range(nv):
        v_err[i] = T_xd[i]
        rhs[i] = xdd_des[i] - Ad_zd[i]
    acc = apply_T(Lb, rhs, offsets)
    for i in range(nv):
        rhs[i] = zeta_des[i] - zeta[i]
    Jd_dz = matvec(Jbar_dot, rhs)
    for i in range(nv):
        acc[i] += Jd_dz[i]
    F = out[nv:2 * nv]
    Lam_acc, DK_xd, K_x = matvec(Lam, acc), matvec(program.D, xd_err), matvec(program.K, x_err)
    for i in range(nv):
        F[i] = Lam_acc[i] - DK_xd[i] - K_x[i]
    # (μ_ii + δ_ii) ṽ_i = Z_iᵀ(C + D)z_i − Λ_i (J̄̇ z_i)_i with Z = J̄⁻¹ = L⁻ᵀQᵀ blkdiag(L_ii)⁻¹ and z_i = Z_i ṽ_i
    u = matvec(Ld_inv, v_err)
    for lvl in range(r):
        a, b = offsets[lvl], offsets[lvl + 1]
        Qt_i = Qt[:, a:b].copy()  # contiguous blocks: one compiled layout for the small products
        z = solve_upper_vec(Lt, matvec(Qt_i, u[a:b]))
        y = matvec_transposed(Qt_i, solve_lower_vec(L, matvec(CD, z)))  # Q_i L⁻¹ (C + D) z_i, then Z_iᵀ = L_ii⁻ᵀ Q_i L⁻¹
        damping = matvec_transposed(Ld_inv[a:b, a:b].copy(), y)
        inertial = matvec(Lam[a:b, a:b].copy(), matvec(Jbar_dot[a:b], z))
        for i in range(b - a):
            F[a + i] = F[a + i] - damping[i] + inertial[i]
    # τ = g + (C + D)ζ + J̄ᵀF with J̄ᵀ = Aᵀ L_b⁻ᵀ blkdiag(L_ii)ᵀ; in a current (C + D)ζ_r + M[ω × R_bᵀv_c; 0]
    CD_z = matvec(CD, zeta) if no_current(vc) else current_bias(M, CD, vc, q, zeta)
    Jt_F = matvec_transposed(A, solve_upper_vec(Lbt, _block_rows_transposed_times(Lb, F, offsets)))
    for i in range(nv):
        out[i] = g[i] + CD_z[i] + Jt_F[i]
    momentum_terms_into(M, C, D, g, relative_velocity(vc, q, zeta), out[5 * nv + r + 1:6 * nv + r + 1],
                        out[6 * nv + r + 1:7 * nv + r + 1])


@jit
def step_output_size(nv, r):
    """The length of a controller step's ``out`` for nv DOF and r levels."""
    return 7 * nv + r + 1


@jit
def momentum_terms_into(M, C, D, g, zeta, p, beta):
    """p = Mζ and β = Cᵀζ − Dζ − g: the generalized momentum and what moves it besides τ and τ_ext
    (ṗ = τ + τ_ext + β, from Ṁ = C + Cᵀ)."""
    nv = zeta.shape[0]
    for i in range(nv):
        sp = 0.0
        sb = 0.0
        for j in range(nv):
            sp += M[i, j] * zeta[j]
            sb += C[j, i] * zeta[j] - D[i, j] * zeta[j]
        p[i] = sp
        beta[i] = sb - g[i]


@jit
def _block_rows_transposed_times(Lb, x, offsets):
    """blkdiag(L_ii)ᵀ x for the lower-triangular diagonal blocks of L_b."""
    out = np.zeros(x.shape[0])
    for lvl in range(offsets.shape[0] - 1):
        a, b = offsets[lvl], offsets[lvl + 1]
        for k in range(a, b):
            for i in range(k, b):
                out[k] += Lb[i, k] * x[i]
    return out

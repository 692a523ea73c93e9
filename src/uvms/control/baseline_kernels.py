"""The baselines' controller steps in compiled code: kinematic task priority (TPIK) and the operational space
formulation (OSF), on the task programs of :mod:`uvms.control.program` (docs/controller.md §10).

Both take the arguments of :func:`~uvms.control.compiled.controller_step_kernel` plus their own parameters (the
period's :data:`~uvms.control.compiled.ModelTerms` among them, which every hierarchy of a set-based decision
shares), and write the same ``out`` layout (but the momentum terms), so the compiled loop runs any of the three
controllers through :func:`controller_step`:

    out = [τ, F, x̃, ẋ̃, ṽ (nv each), σ_min per level (r), the first singular level or −1]

* **OSF**: F are the level forces and ṽ = Tẋ̃ as for the compliance controller.
* **TPIK**: the F slot holds the reference velocity ζ_ref of the kinematic layer and the ṽ slot its
  derivative ζ̇_ref; σ_min per level is that of J_i N_{i−1} (the unweighted counterpart of σ_min(L_ii)), and no
  level is ever flagged singular: the damped pseudo-inverse copes (the method is singularity-robust).

A baseline is its parameters record (a controller's ``baseline``; None: the compliance controller), and its kind
is the record's type: the module of a kind registers its compiled parts under it (:func:`register_baseline`,
:class:`BaselineKind`), and :func:`controller_step`, :func:`~uvms.control.decision.mode_baseline` and the set-based
activation test choose them by type when they are compiled. A loop of the compliance controller (the default run)
never compiles a baseline's kernels, one of a baseline compiles only its own, and a new kind touches no module
here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uvms.control.compiled import (
    AT_MINUS,
    AT_PLUS,
    controller_step_kernel,
    difference_derivatives,
    no_current,
    task_errors_into,
    task_jacobians_at,
    tasks_at,
)
from uvms.control.hierarchy import (
    apply_T,
    jbar_dot_from_factors,
    level_sigma_min,
    lower_block_inverses,
    whiten,
)
from uvms.dynamics.integrator import retract
from uvms.dynamics.kernels import inverse_dynamics_kernel
from uvms.linalg import (
    matvec,
    matvec_transposed,
    smallest_singular_value_lower,
    solve_lower,
    solve_lower_vec,
    solve_upper_vec,
)
from uvms.records import by_type, is_none
from uvms.spatial import FALSE, TRUE, jit

GS_TOLERANCE = 1e-10  # a row whose part outside the higher rows' span is below this (relative) adds no direction


@dataclass(frozen=True)
class BaselineKind:
    """The compiled parts of a baseline kind, module-level Python functions that numba compiles for the types they
    are called with:

    * ``step(model, terms, program, refs, params, q, zeta, out)``: its step into ``out`` (the module docstring's
      layout), ``terms`` the :data:`~uvms.control.compiled.ModelTerms` at (q, ζ);
    * ``mode(params, sets, choice, S)``: its parameters in a set-based mode, the mode's set tasks on top of the
      regular rows that ``S`` selects (:func:`~uvms.control.decision.mode_program`);
    * ``cone(params, row, sd, sdd, step, nv)``: (σ̇, σ̈) of an inactive set task's activation test from the
      candidate mode's ``step`` (None: the measured σ̇ and the acceleration prior, as the compliance controller);
    * ``dynamics``: whether the step reads M, C, D and g of its terms (False: they are not computed).
    """

    step: Callable
    mode: Callable
    cone: Callable | None = None
    dynamics: bool = True


BASELINES: dict[type, BaselineKind] = {}
"""The registered kinds, by the record type of their parameters."""


def register_baseline(params: type, kind: BaselineKind) -> None:
    """Register the compiled parts of the baseline whose parameters are records of type ``params`` (at the import
    of the kind's module, which defines both)."""
    BASELINES[params] = kind


def baseline_kind(params_type) -> BaselineKind:
    """The :class:`BaselineKind` of a baseline's parameters, given their numba type."""
    return BASELINES[params_type.instance_class]


def _compliance_step(model, terms, program, refs, baseline, q, zeta, out):
    controller_step_kernel(model, terms, program, refs, q, zeta, out)


def _step_of(model, terms, program, refs, baseline, *_):
    return _compliance_step if is_none(baseline) else baseline_kind(baseline).step


@by_type(_step_of)
def controller_step(model, terms, program, refs, baseline, q, zeta, out):
    """The step of a program's controller into ``out``: the compliance law (``baseline`` None) or the step of the
    baseline's kind (:class:`BaselineKind`), on the period's ``terms``
    (:func:`~uvms.control.compiled.model_terms`, with M, C, D and g if :func:`reads_dynamics`)."""


def reads_dynamics(baseline) -> bool:
    """Whether the step of a controller with this baseline (None: the compliance controller) reads M, C, D and g
    of its terms (:attr:`BaselineKind.dynamics`); a controller record holds the answer as a value. (A choice by
    type in compiled code would compile, and cache, a library function for every kind's type: a kind defined in
    a script would then break the cache of every process that cannot import it.)"""
    return baseline is None or BASELINES[type(baseline)].dynamics


# ----------------------------------------------------------------------------------------------------------------
# shared pieces
# ----------------------------------------------------------------------------------------------------------------
@jit
def _cholesky_checked(G, L):
    """L with G = LLᵀ into ``L``; False (and L undefined) when G is not numerically positive definite."""
    n = G.shape[0]
    for j in range(n):
        s = G[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = G[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


# ----------------------------------------------------------------------------------------------------------------
# TPIK: singularity-robust multiple task priority (Chiaverini 1997; Antonelli 2009; Moe et al. 2016)
# ----------------------------------------------------------------------------------------------------------------
@jit
def _sigma_min_at_least(L, bound):
    """Whether σ_min of the lower-triangular L is ≥ ``bound``, by the cheap bound σ_min ≥ 1/‖L⁻¹‖_F first and
    exactly (:func:`~uvms.linalg.smallest_singular_value_lower`) only when that bound does not decide; returns
    (decided ≥ bound, σ_min if computed else −1)."""
    m = L.shape[0]
    X = np.zeros((m, m))  # L⁻¹ by forward substitution
    fro = 0.0
    for c in range(m):
        if L[c, c] == 0.0:
            return False, 0.0
        X[c, c] = 1.0 / L[c, c]
        fro += X[c, c] * X[c, c]
        for i in range(c + 1, m):
            s = 0.0
            for k in range(c, i):
                s -= L[i, k] * X[k, c]
            X[i, c] = s / L[i, i]
            fro += X[i, c] * X[i, c]
    if fro * bound * bound <= 1.0:
        return True, -1.0
    sig = smallest_singular_value_lower(L)
    return sig >= bound, sig


@jit
def srmtp_factor(A, offsets, eps, lam2_max, sigma, want_sigma):
    """The factors of ζ = Σ_i N_{i−1} J_i^# r_i for the stacked Jacobian A (levels by ``offsets``):

    * an orthonormal basis (rows of ``basis``) of the row space of each J^aug_i, by Gram–Schmidt in priority order
      (twice, and dropping directions already spanned), so N_{i−1} = I − Σ_{k < count[i]} b_kb_kᵀ is the orthogonal
      projector onto the null space of the higher levels;
    * per level the Cholesky factor of J_iJ_iᵀ + λ_i²I, with the variable damping λ_i² = λ²_max(1 − (σ_i/ε)²)
      when σ_i = σ_min(J_i) < ε (Nakamura and Hanafusa 1986; Chiaverini 1997), else 0.

    With ``want_sigma``, ``sigma`` receives σ_min(J_iN_{i−1}) per level (the algorithmic distance; the kinematic
    one is σ_i).
    Returns (basis, count, chol) with count[i] the basis rows of the levels above i and chol (rows × rows) holding
    each level's factor in its diagonal block.
    """
    nv = A.shape[1]
    r = offsets.shape[0] - 1
    rows = offsets[r]
    basis = np.zeros((rows, nv))
    count = np.zeros(r + 1, dtype=np.int64)
    chol = np.zeros((rows, rows))
    n_basis = 0
    for lvl in range(r):
        a, b = offsets[lvl], offsets[lvl + 1]
        m = b - a
        count[lvl] = n_basis
        # J_iJ_iᵀ, its smallest singular value, the damped factor
        G = np.empty((m, m))
        for i in range(m):
            for j in range(i + 1):
                s = 0.0
                for c in range(nv):
                    s += A[a + i, c] * A[a + j, c]
                G[i, j] = s
                G[j, i] = s
        L = np.zeros((m, m))
        lam2 = 0.0
        if _cholesky_checked(G, L):
            clear, sig = _sigma_min_at_least(L, eps)
            if not clear:
                lam2 = lam2_max * (1.0 - (sig / eps) ** 2)
        else:
            lam2 = lam2_max
        for i in range(m):
            G[i, i] += lam2
        if not _cholesky_checked(G, L):  # (λ² > 0 makes it definite; an exactly zero J_i with λ_max = 0 does not)
            for i in range(m):
                for j in range(m):
                    L[i, j] = 0.0
                L[i, i] = math.inf
        for i in range(m):
            for j in range(m):
                chol[a + i, a + j] = L[i, j]
        if not want_sigma and lvl == r - 1:
            break
        # the rows projected off the higher levels' span: σ_min(J_iN_{i−1}), then the new basis directions
        W = np.empty((m, nv))
        for i in range(m):
            for c in range(nv):
                W[i, c] = A[a + i, c]
            for _ in range(2):
                for k in range(n_basis):
                    s = 0.0
                    for c in range(nv):
                        s += W[i, c] * basis[k, c]
                    for c in range(nv):
                        W[i, c] -= s * basis[k, c]
        if want_sigma:
            H = np.empty((m, m))
            for i in range(m):
                for j in range(i + 1):
                    s = 0.0
                    for c in range(nv):
                        s += W[i, c] * W[j, c]
                    H[i, j] = s
                    H[j, i] = s
            sigma[lvl] = smallest_singular_value_lower(L) if _cholesky_checked(H, L) else 0.0
        if lvl == r - 1:
            break
        for i in range(m):
            w = W[i].copy()
            norm0 = 0.0
            for c in range(nv):
                norm0 += A[a + i, c] * A[a + i, c]
            for _ in range(2):
                for k in range(count[lvl], n_basis):  # (the higher levels' directions are already out)
                    s = 0.0
                    for c in range(nv):
                        s += w[c] * basis[k, c]
                    for c in range(nv):
                        w[c] -= s * basis[k, c]
            norm = 0.0
            for c in range(nv):
                norm += w[c] * w[c]
            if norm > GS_TOLERANCE * GS_TOLERANCE * norm0 and norm > 0.0:
                inv = 1.0 / math.sqrt(norm)
                for c in range(nv):
                    basis[n_basis, c] = w[c] * inv
                n_basis += 1
    count[r] = n_basis
    return basis, count, chol


@jit
def srmtp_apply(A, offsets, basis, count, chol, rhs):
    """ζ = Σ_i N_{i−1} J_i^# r_i with J_i^# = J_iᵀ(J_iJ_iᵀ + λ_i²I)⁻¹ and r = ``rhs`` stacked (the factors of
    :func:`srmtp_factor`)."""
    nv = A.shape[1]
    zeta = np.zeros(nv)
    z = np.empty(nv)
    for lvl in range(offsets.shape[0] - 1):
        a, b = offsets[lvl], offsets[lvl + 1]
        m = b - a
        y = np.empty(m)  # (LLᵀ)⁻¹ r_i
        for i in range(m):
            s = rhs[a + i]
            for k in range(i):
                s -= chol[a + i, a + k] * y[k]
            y[i] = s / chol[a + i, a + i]
        for i in range(m - 1, -1, -1):
            s = y[i]
            for k in range(i + 1, m):
                s -= chol[a + k, a + i] * y[k]
            y[i] = s / chol[a + i, a + i]
        for c in range(nv):
            s = 0.0
            for i in range(m):
                s += A[a + i, c] * y[i]
            z[c] = s
        for k in range(count[lvl]):  # N_{i−1} z
            s = 0.0
            for c in range(nv):
                s += z[c] * basis[k, c]
            for c in range(nv):
                z[c] -= s * basis[k, c]
        for c in range(nv):
            zeta[c] += z[c]
    return zeta


@jit
def srmtp_velocity(A, offsets, rhs, eps, lam2_max):
    """ζ = Σ_i N_{i−1} J_i^# r_i in one call (σ_min discarded)."""
    sigma = np.empty(offsets.shape[0] - 1)
    basis, count, chol = srmtp_factor(A, offsets, eps, lam2_max, sigma, False)
    return srmtp_apply(A, offsets, basis, count, chol, rhs)


@jit
def tpik_step_kernel(model, terms, program, refs, tpik, q, zeta, out):
    """τ of TPIK with a computed-torque velocity loop (docs/controller.md §10.1):

        r = ẋ^d − G x̃,  ζ_ref = Σ_i N_{i−1} J_i^# r_i  (the kinematic layer, :func:`srmtp_factor`)
        ζ̇_ref = Σ_i N_{i−1} J_i^# ṙ_i + (d/dt of the factors along ζ) r,  ṙ = ẍ^d − G ẋ̃,  ẋ̃ = Aζ − ẋ^d
        (ẋ̃ only on the levels with a position reference: x̃ ≡ 0 on the others)
        τ = M(ζ̇_ref + K_v(ζ_ref − ζ)) + (C + D)ζ + g   (one recursive Newton–Euler pass)

    The factors' derivative is the directional central difference along q ⊕ ±hζ (h‖ζ‖ = ``fd_step``) with r held,
    as §4a does for J̄. Writes the layout of the module docstring into ``out``; ``terms`` need no dynamics.
    """
    nv = zeta.shape[0]
    offsets, has_position = program.offsets, refs.has_position
    xd_des, xdd_des, G, K_v, eps, lam2_max = refs.xd, refs.xdd, tpik.G, tpik.K_v, tpik.eps, tpik.lam2_max
    r = offsets.shape[0] - 1
    A, _, values = tasks_at(model, program, terms, q, zeta, FALSE)
    x_err = out[2 * nv:3 * nv]
    task_errors_into(model, program, refs, q, terms.R_w, terms.p_w, values, x_err)
    xd_err = out[3 * nv:4 * nv]
    Az = matvec(A, zeta)
    for i in range(nv):
        xd_err[i] = Az[i] - xd_des[i]
    held = np.zeros(nv)  # ẋ̃ of the levels with a position reference (the others have x̃ ≡ 0)
    for lvl in range(r):
        if has_position[lvl] != 0:
            for i in range(offsets[lvl], offsets[lvl + 1]):
                held[i] = xd_err[i]
    G_x, G_xd = matvec(G, x_err), matvec(G, held)
    ref = np.empty(nv)  # r, then ṙ
    ref_dot = np.empty(nv)
    for i in range(nv):
        ref[i] = xd_des[i] - G_x[i]
        ref_dot[i] = xdd_des[i] - G_xd[i]
    basis, count, chol = srmtp_factor(A, offsets, eps, lam2_max, out[5 * nv:5 * nv + r], True)
    out[5 * nv + r] = -1.0
    zeta_ref = srmtp_apply(A, offsets, basis, count, chol, ref)
    zeta_ref_dot = srmtp_apply(A, offsets, basis, count, chol, ref_dot)
    speed = 0.0
    for k in range(nv):
        speed += zeta[k] * zeta[k]
    speed = math.sqrt(speed)
    if speed > 0.0:
        nb = model.ints[0]
        R_w = np.empty((nb, 3, 3))  # (the kinematics at q ⊕ ±hζ: not the period's terms)
        p_w = np.empty((nb, 3))
        R_rel = np.empty((nb, 3, 3))
        h = program.fd_step / speed
        for sign in (1.0, -1.0):
            qs = retract(q, sign * h * zeta)
            As = task_jacobians_at(model, program, qs, R_w, p_w, R_rel, AT_PLUS if sign > 0.0 else AT_MINUS,
                                   values)
            zs = srmtp_velocity(As, offsets, ref, eps, lam2_max)
            w = sign / (2.0 * h)
            for i in range(nv):
                zeta_ref_dot[i] += w * zs[i]
    e = np.empty(nv)
    for i in range(nv):
        e[i] = zeta_ref[i] - zeta[i]
    acc = matvec(K_v, e)
    for i in range(nv):
        acc[i] += zeta_ref_dot[i]
    tau = inverse_dynamics_kernel(model.body, model.ints, model.current, q, zeta, acc)  # M ζ̇_cmd + (C + D)ζ + g
    for i in range(nv):
        out[i] = tau[i]
        out[nv + i] = zeta_ref[i]
        out[4 * nv + i] = zeta_ref_dot[i]


# ----------------------------------------------------------------------------------------------------------------
# OSF: the hierarchical operational space formulation with dynamically consistent projections
# ----------------------------------------------------------------------------------------------------------------
@jit
def osf_step_kernel(model, terms, program, refs, osf, q, zeta, out):
    """τ of the hierarchical OSF (docs/controller.md §10.2), with the §5 numerics of the compliance controller:

        τ = g + (C + D)ζ + J̄ᵀF,  F = Λ(v̇^d − J̄̇ζ) − Λ Λ_d⁻¹(D_K ẋ̃ + K x̃)

    so that Λ_d,i(v̇_i − v̇_i^d) + D_iẋ̃_i + K_ix̃_i = Λ_d,iΛ_i⁻¹F_i^ext per level (v̇^d − J̄̇ζ as in the compliance
    law). With ``natural`` the desired inertia is the natural one (Λ Λ_d⁻¹ = I). Writes the layout of the module
    docstring into ``out``.
    """
    nv = zeta.shape[0]
    offsets = program.offsets
    xd_des, xdd_des, K, D_K = refs.xd, refs.xdd, program.K, program.D
    r = offsets.shape[0] - 1
    M, C, D, g = terms.M, terms.C, terms.D, terms.g
    A, A_dot, values = tasks_at(model, program, terms, q, zeta, TRUE)
    x_err = out[2 * nv:3 * nv]
    task_errors_into(model, program, refs, q, terms.R_w, terms.p_w, values, x_err)
    L, B, Lb = whiten(M, A)
    Ld_inv, Lam = lower_block_inverses(Lb, offsets)
    Y = solve_lower(Lb, A)
    Lt = L.T.copy()
    Lbt = Lb.T.copy()
    Qt = solve_lower(Lb, B).T.copy()
    level_sigma_min(Lb, offsets, out[5 * nv:5 * nv + r])
    out[5 * nv + r] = -1.0
    for lvl in range(r - 1, -1, -1):
        if not out[5 * nv + lvl] >= program.sigma_bound:
            out[5 * nv + r] = lvl
    if program.exact and no_current(model.current):  # (J̄̇, Ȧ) as the compliance controller obtains them
        M_dot = np.empty((nv, nv))
        for i in range(nv):
            for j in range(nv):
                M_dot[i, j] = C[i, j] + C[j, i]
        Jbar_dot = jbar_dot_from_factors(L, B, Lb, Qt, Y, M_dot, A_dot, offsets)
    else:
        Jbar_dot, A_dot = difference_derivatives(model, program, q, zeta)
    xd_err = out[3 * nv:4 * nv]
    Az = matvec(A, zeta)
    for i in range(nv):
        xd_err[i] = Az[i] - xd_des[i]
    v_err = out[4 * nv:5 * nv]
    T_xd = apply_T(Lb, xd_err, offsets)
    zeta_des = solve_upper_vec(Lt, matvec_transposed(B, solve_upper_vec(Lbt, solve_lower_vec(Lb, xd_des))))
    Ad_zd = matvec(A_dot, zeta_des)
    rhs = np.empty(nv)
    for i in range(nv):
        v_err[i] = T_xd[i]
        rhs[i] = xdd_des[i] - Ad_zd[i]
    acc = apply_T(Lb, rhs, offsets)
    for i in range(nv):
        rhs[i] = zeta_des[i] - zeta[i]
    Jd_dz = matvec(Jbar_dot, rhs)
    for i in range(nv):
        acc[i] += Jd_dz[i]
    DK_xd, K_x = matvec(D_K, xd_err), matvec(K, x_err)
    feedback = np.empty(nv)
    for i in range(nv):
        feedback[i] = DK_xd[i] + K_x[i]
    if not osf.natural:
        feedback = matvec(Lam, matvec(osf.Lam_d_inv, feedback))
    F = out[nv:2 * nv]
    Lam_acc = matvec(Lam, acc)
    for i in range(nv):
        F[i] = Lam_acc[i] - feedback[i]
    # τ = g + (C + D)ζ + J̄ᵀF with J̄ᵀ = Aᵀ L_b⁻ᵀ blkdiag(L_ii)ᵀ
    u = np.zeros(nv)  # blkdiag(L_ii)ᵀ F
    for lvl in range(r):
        a, b = offsets[lvl], offsets[lvl + 1]
        for k in range(a, b):
            for i in range(k, b):
                u[k] += Lb[i, k] * F[i]
    Jt_F = matvec_transposed(A, solve_upper_vec(Lbt, u))
    for i in range(nv):
        s = 0.0
        for j in range(nv):
            s += (C[i, j] + D[i, j]) * zeta[j]
        out[i] = g[i] + s + Jt_F[i]


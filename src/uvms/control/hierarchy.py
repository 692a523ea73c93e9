"""The core numerics of the hierarchical compliance controller: pure functions on matrices.

They work on any mechanical system (M SPD, stacked task Jacobians A square and invertible), so they are tested
on synthetic systems as well as on the vehicle. References are to ``docs/controller.md`` (the paper's equations with
its typos corrected, §9).

* :func:`extended_jacobian` — J̄ and Λ_i by Cholesky + QR (§2), never by explicit inverses.
* :func:`decompose` — everything else §2 gives: J̄⁻¹ = [J̄_1^{M+} … J̄_r^{M+}], T = J̄A⁻¹, A⁻¹, σ_min(L_ii).
* :func:`extended_jacobian_derivative_kernel` — J̄̇ exactly from Ṁ and Ȧ, through both factorizations (an
  exact alternative to the directional difference of §4a).
* :func:`compact_torque` — the torque law in its compact form (§3), with J̄̇ and Ȧ given.
* :func:`textbook_torque` — the same law from the textbook projector formulas with explicit inverses (eqs. 10-16
  corrected); the reference for tests and the benchmark baseline. Not for the control loop.
"""

from __future__ import annotations

import numpy as np

from uvms.linalg import (
    cholesky_lower,
    lq_lower_inplace,
    matmul,
    smallest_singular_value_lower,
    solve_lower,
    solve_lower_vec,
    solve_right_lower_transposed,
    solve_upper,
)
from uvms.records import record
from uvms.spatial import jit


def level_offsets(dims) -> np.ndarray:
    """Start index of each level in the stacked task vector, plus the total: [0, m_1, m_1 + m_2, …, N]."""
    return np.concatenate([[0], np.cumsum(np.asarray(dims, dtype=np.int64))]).astype(np.int64)


@jit
def whiten(M, A):
    """L (M = LLᵀ), B = A L⁻ᵀ and L_b (B = L_b Q)."""
    L = cholesky_lower(M)
    B = solve_right_lower_transposed(A, L)
    return L, B, lq_lower_inplace(B.copy())


@jit
def block_rows_times(Lb, X, offsets):
    """blkdiag(L_ii) X for the lower-triangular diagonal blocks of L_b."""
    n, m = X.shape
    out = np.zeros((n, m))
    for lvl in range(offsets.shape[0] - 1):
        a, b = offsets[lvl], offsets[lvl + 1]
        for r in range(a, b):
            for k in range(a, r + 1):
                lrk = Lb[r, k]
                for c in range(m):
                    out[r, c] += lrk * X[k, c]
    return out


@jit
def apply_T(Lb, x, offsets):
    """T x = blkdiag(L_ii) L_b⁻¹ x (T = J̄A⁻¹, unit lower block-triangular)."""
    y = solve_lower_vec(Lb, x)
    out = np.zeros(x.shape[0])
    for lvl in range(offsets.shape[0] - 1):
        a, b = offsets[lvl], offsets[lvl + 1]
        for r in range(a, b):
            s = 0.0
            for k in range(a, r + 1):
                s += Lb[r, k] * y[k]
            out[r] = s
    return out


@jit
def extended_jacobian_kernel(M, A, offsets):
    """J̄ = blkdiag(L_ii) L_b⁻¹ A (§2; equal to blkdiag(L_ii) Q Lᵀ since B Lᵀ = A)."""
    Lb = lq_lower_inplace(solve_right_lower_transposed(A, cholesky_lower(M)))
    return block_rows_times(Lb, solve_lower(Lb, A), offsets)


@jit
def jbar_dot_from_factors(L, B, Lb, Qt, Y, M_dot, A_dot, offsets):
    """J̄̇ = d/dt[blkdiag(L_ii) L_b⁻¹ A] from the factors of §2 (M = LLᵀ, B = AL⁻ᵀ = L_bQ, Qt = Qᵀ, Y = L_b⁻¹A) and
    the derivatives Ṁ, Ȧ along the motion, exactly (no difference step):

    * Cholesky: L⁻¹ṀL⁻ᵀ = Φ + Φᵀ with Φ = L⁻¹L̇ lower triangular, so Φ = lower(L⁻¹ṀL⁻ᵀ) with half its diagonal;
    * whitening: Ḃ = ȦL⁻ᵀ − BΦᵀ;
    * LQ: L_bL_bᵀ = BBᵀ, so with X = L_b⁻¹ḂQᵀ, G = L_b⁻¹L̇_b = lower(X + Xᵀ) with diagonal X_ii (whatever the
      signs the Householder reflections gave L_b's diagonal);
    * J̄: the diagonal blocks change as L̇_ii = L_ii G_ii, so J̄̇ = blkdiag(L_ii)[L_b⁻¹Ȧ − G_off Y], where G_off is
      G without its diagonal blocks (rows of a level, columns of the levels above it).
    """
    n = L.shape[0]
    S = solve_lower(L, solve_lower(L, M_dot).T.copy())  # L⁻¹ṀL⁻ᵀ (Ṁ symmetric)
    Bd = solve_right_lower_transposed(A_dot, L)
    for r in range(n):
        for c in range(n):
            s = 0.5 * B[r, c] * S[c, c]
            for k in range(c):
                s += B[r, k] * S[c, k]
            Bd[r, c] -= s
    X = solve_lower(Lb, matmul(Bd, Qt))
    W = solve_lower(Lb, A_dot)
    for lvl in range(1, offsets.shape[0] - 1):
        a, b = offsets[lvl], offsets[lvl + 1]
        for r in range(a, b):
            for k in range(a):
                gk = X[r, k] + X[k, r]
                for c in range(n):
                    W[r, c] -= gk * Y[k, c]
    return block_rows_times(Lb, W, offsets)


@jit
def extended_jacobian_derivative_kernel(M, A, M_dot, A_dot, offsets):
    """J̄̇ of J̄ = blkdiag(L_ii) L_b⁻¹ A (§2) for given Ṁ (symmetric) and Ȧ: see :func:`jbar_dot_from_factors`."""
    L, B, Lb = whiten(M, A)
    Y = solve_lower(Lb, A)
    Qt = solve_lower(Lb, B).T.copy()
    return jbar_dot_from_factors(L, B, Lb, Qt, Y, M_dot, A_dot, offsets)


@jit
def lower_block_inverses(Lb, offsets):
    """blkdiag(L_ii)⁻¹ and blkdiag(Λ_i) = blkdiag(L_ii⁻ᵀ L_ii⁻¹) of the lower-triangular L_b (blocks only)."""
    n = Lb.shape[0]
    Ld_inv = np.zeros((n, n))
    Lam = np.zeros((n, n))
    for lvl in range(offsets.shape[0] - 1):
        a, b = offsets[lvl], offsets[lvl + 1]
        for c in range(a, b):  # column c of L_ii⁻¹ by forward substitution on e_c
            Ld_inv[c, c] = 1.0 / Lb[c, c]
            for i in range(c + 1, b):
                s = 0.0
                for k in range(c, i):
                    s -= Lb[i, k] * Ld_inv[k, c]
                Ld_inv[i, c] = s / Lb[i, i]
        for i in range(a, b):
            for j in range(a, b):
                s = 0.0
                for k in range(max(i, j), b):
                    s += Ld_inv[k, i] * Ld_inv[k, j]
                Lam[i, j] = s
    return Ld_inv, Lam


@jit
def level_sigma_min(Lb, offsets, sigma):
    """σ_min(L_ii) of every level into ``sigma`` (§2)."""
    for lvl in range(offsets.shape[0] - 1):
        a, b = offsets[lvl], offsets[lvl + 1]
        sigma[lvl] = smallest_singular_value_lower(Lb[a:b, a:b].copy())


@jit
def decompose_kernel(M, A, offsets):
    """§2: M = L Lᵀ, B = A L⁻ᵀ = L_b Q (LQ by Householder reflections), then
    J̄_i = L_ii Q_i Lᵀ = blkdiag(L_ii) L_b⁻¹ A (since B Lᵀ = A), Λ_i = L_ii⁻ᵀ L_ii⁻¹,
    J̄⁻¹ = L⁻ᵀ Qᵀ blkdiag(L_ii)⁻¹ with Qᵀ = Bᵀ L_b⁻ᵀ, T = blkdiag(L_ii) L_b⁻¹, A⁻¹ = L⁻ᵀ Qᵀ L_b⁻¹,
    and σ_min(L_ii) per level. Q itself is never formed.

    Returns (Jbar, Lam, Jbar_inv, T, A_inv, sigma_min) with Lam = blkdiag(Λ_i) as an n × n matrix.
    """
    n = M.shape[0]
    r = offsets.shape[0] - 1
    L, B, Lb = whiten(M, A)
    Ld_inv, Lam = lower_block_inverses(Lb, offsets)
    Lb_inv = solve_lower(Lb, np.eye(n))
    T = block_rows_times(Lb, Lb_inv, offsets)
    Jbar = T @ A
    Lt = L.T.copy()
    Qt = (Lb_inv @ B).T.copy()  # Q = L_b⁻¹ B
    Jbar_inv = solve_upper(Lt, Qt @ Ld_inv)
    A_inv = solve_upper(Lt, Qt @ Lb_inv)
    sigma = np.empty(r)
    level_sigma_min(Lb, offsets, sigma)
    return Jbar, Lam, Jbar_inv, T, A_inv, sigma


LawTerms = record("LawTerms", "CD g zeta A_dot Jbar_dot", """The model's side of the torque law at (q, ζ): C + D,
g (in a current, the g of the relative-velocity law), ζ, Ȧ and J̄̇.""")

LawTargets = record("LawTargets", "xd_des xdd_des x_err K D", """The levels' side of the torque law: the stacked
references ẋ^d and ẍ^d, the position error x̃, and the block-diagonal stiffness K and damping D_K (n × n).""")


@jit
def compact_torque_kernel(dec, terms, targets):
    """Compact torque law (docs/controller.md §3, recommended form) for a :class:`Decomposition`, the model's
    :data:`LawTerms` and the levels' :data:`LawTargets`, written with J̄ᵀM̄ = M J̄⁻¹:

        τ = g + (C + D)ζ + J̄ᵀ F,   F = Λ(v̇^d − J̄̇ζ) − bd(μ + δ) ṽ − D_K ẋ̃ − K x̃

    with ẋ̃ = Aζ − ẋ^d, ṽ = T ẋ̃, ζ^d = A⁻¹ẋ^d and v̇^d − J̄̇ζ = T(ẍ^d − Ȧζ^d) + J̄̇(ζ^d − ζ) (from
    v^d = Tẋ^d, v̇^d = Tẍ^d + Ṫẋ^d, Ṫ = (J̄̇ − TȦ)A⁻¹, §4a). The diagonal blocks are
    μ_ii + δ_ii = Z_iᵀ(C + D)Z_i − Λ_i(J̄̇ Z)_ii with Z = J̄⁻¹ (since J̄_i M⁻¹ = Λ_i⁻¹ Z_iᵀ).

    Returns (τ, F, ẋ̃, ṽ).
    """
    offsets, A, Jbar, Lam, Jbar_inv, T, A_inv = dec.offsets, dec.A, dec.Jbar, dec.Lam, dec.Jbar_inv, dec.T, dec.A_inv
    CD, g, zeta, A_dot, Jbar_dot = terms.CD, terms.g, terms.zeta, terms.A_dot, terms.Jbar_dot
    xd_des, xdd_des, x_err, K, D = targets.xd_des, targets.xdd_des, targets.x_err, targets.K, targets.D
    r = offsets.shape[0] - 1
    xd_err = A @ zeta - xd_des
    v_err = T @ xd_err
    zeta_des = A_inv @ xd_des
    acc = T @ (xdd_des - A_dot @ zeta_des) + Jbar_dot @ (zeta_des - zeta)
    Y = Jbar_dot @ Jbar_inv
    F = Lam @ acc - D @ xd_err - K @ x_err
    for lvl in range(r):
        a, b = offsets[lvl], offsets[lvl + 1]
        Zi = Jbar_inv[:, a:b].copy()
        Bi = Zi.T @ (CD @ Zi) - Lam[a:b, a:b].copy() @ Y[a:b, a:b].copy()
        F[a:b] -= Bi @ v_err[a:b].copy()
    tau = g + CD @ zeta + Jbar.T @ F
    return tau, F, xd_err, v_err


def extended_jacobian(M: np.ndarray, jacobians) -> tuple[np.ndarray, list[np.ndarray]]:
    """J̄ = [J̄_1; …; J̄_r] (J̄_i = J_i N_iᵀ) and the level inertias Λ_i, by Cholesky + QR (docs/controller.md §2).

    ``jacobians`` is the list of task Jacobians in priority order; their stacked dimension must be nv.
    """
    dec = decompose(M, jacobians)
    return dec.Jbar, dec.Lambdas


_DecompositionFields = record("_DecompositionFields", "offsets A Jbar Lam Jbar_inv T A_inv sigma_min", """The
fields of a :class:`Decomposition`.""")


class Decomposition(_DecompositionFields):
    """The quantities §2 gives for one configuration: the level start indices (r + 1), the stacked task Jacobian
    A = J^aug_r, the extended Jacobian J̄, blkdiag(Λ_i) = M̄, J̄⁻¹ = [J̄_1^{M+} … J̄_r^{M+}], T = J̄ A⁻¹ (unit lower
    block-triangular), A⁻¹ and σ_min(L_ii) per level. A record: the compiled torque law takes it as it is."""

    __slots__ = ()

    @property
    def Lambdas(self) -> list[np.ndarray]:
        o = self.offsets
        return [self.Lam[o[i]:o[i + 1], o[i]:o[i + 1]].copy() for i in range(len(o) - 1)]


def _stack(M: np.ndarray, jacobians) -> tuple[np.ndarray, np.ndarray]:
    jacobians = [np.atleast_2d(np.asarray(J, dtype=float)) for J in jacobians]
    A = np.ascontiguousarray(np.vstack(jacobians))
    n = M.shape[0]
    if A.shape != (n, n):
        raise ValueError(
            f"the stacked task dimension {A.shape[0]} must equal the number of DOF {n} (the paper's Assumption 1); "
            f"level dimensions {[J.shape[0] for J in jacobians]}"
        )
    return A, level_offsets([J.shape[0] for J in jacobians])


def decompose(M: np.ndarray, jacobians) -> Decomposition:
    """All of §2 for the hierarchy ``jacobians`` (priority order) at mass matrix ``M``."""
    M = np.ascontiguousarray(M, dtype=float)
    A, offsets = _stack(M, jacobians)
    Jbar, Lam, Jbar_inv, T, A_inv, sigma = decompose_kernel(M, A, offsets)
    return Decomposition(offsets, A, Jbar, Lam, Jbar_inv, T, A_inv, sigma)


def compact_torque(dec: Decomposition, C, D, g, zeta, A_dot, Jbar_dot, xd_des, xdd_des, x_err, K, D_K):
    """τ of the compact law for a decomposition; ``K`` and ``D_K`` are block-diagonal n × n matrices.
    Returns (τ, F, ẋ̃, ṽ)."""
    f = lambda x: np.ascontiguousarray(x, dtype=float)
    terms = LawTerms(f(np.asarray(C) + np.asarray(D)), f(g), f(zeta), f(A_dot), f(Jbar_dot))
    return compact_torque_kernel(dec, terms, LawTargets(f(xd_des), f(xdd_des), f(x_err), f(K), f(D_K)))


# ----------------------------------------------------------------------------------------------------------------
# textbook reference (explicit inverses and projectors): tests and benchmark baseline only
# ----------------------------------------------------------------------------------------------------------------
def textbook_extended_jacobian(M, jacobians):
    """J̄_i = J_i N_iᵀ with N_i = I − J^augᵀ_{i−1}(J^{aug,M+}_{i−1})ᵀ (eq. 10), Λ_i = (J̄_i M⁻¹ J̄_iᵀ)⁻¹ and
    Γ_i = J_i J^{aug,M+}_{i−1} (docs/controller.md §2), all with explicit inverses."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    rows, lambdas, gammas = [], [], []
    for i, Ji in enumerate(jacobians):
        Ji = np.atleast_2d(Ji)
        if i == 0:
            N = np.eye(n)
            gammas.append(np.zeros((Ji.shape[0], 0)))
        else:
            Aug = np.vstack(jacobians[:i])
            Aug_pinv = Minv @ Aug.T @ np.linalg.inv(Aug @ Minv @ Aug.T)
            N = np.eye(n) - Aug.T @ Aug_pinv.T
            gammas.append(Ji @ Aug_pinv)
        Jb = Ji @ N.T
        rows.append(Jb)
        lambdas.append(np.linalg.inv(Jb @ Minv @ Jb.T))
    return np.vstack(rows), lambdas, gammas


def textbook_torque(M, C, D, g, zeta, jacobians, Jbar_dot, Gamma_dots, xd_des, xdd_des, x_err, K_blocks, D_blocks):
    """τ = g + τ_μ + τ_δ + Σ_i N_i J_iᵀ F_i (eq. 14 corrected: J̄_iᵀF_i = N_iJ_iᵀF_i), with
    F_i = Λ_iẍ_i^d + (μ_ii+δ_ii)ẋ_i^d − D_iẋ̃_i − K_ix̃_i + γ_i[ẍ^{aug,d}_{i−1}; ẋ^{aug,d}_{i−1}] (eq. 16 corrected),
    γ_i = −[Λ_iΓ_i, Λ_iΓ̇_i + (μ_ii+δ_ii)Γ_i], μ = J̄⁻ᵀ(C − MJ̄⁻¹J̄̇)J̄⁻¹, δ = J̄⁻ᵀDJ̄⁻¹ (eq. 13),
    τ_μ = J̄ᵀ off(μ) v, τ_δ = J̄ᵀ off(δ) v. Explicit inverses throughout."""
    Jbar, lambdas, gammas = textbook_extended_jacobian(M, jacobians)
    dims = [np.atleast_2d(J).shape[0] for J in jacobians]
    o = level_offsets(dims)
    Jbar_inv = np.linalg.inv(Jbar)
    mu = Jbar_inv.T @ (C - M @ Jbar_inv @ Jbar_dot) @ Jbar_inv
    delta = Jbar_inv.T @ D @ Jbar_inv
    v = Jbar @ zeta
    A = np.vstack(jacobians)
    xd = A @ zeta
    md = mu + delta
    off = md.copy()
    for i in range(len(dims)):
        off[o[i]:o[i + 1], o[i]:o[i + 1]] = 0.0
    tau = g + Jbar.T @ (off @ v)
    for i in range(len(dims)):
        s = slice(o[i], o[i + 1])
        Lam_i, md_i = lambdas[i], md[s, s]
        F = Lam_i @ xdd_des[s] + md_i @ xd_des[s] - D_blocks[i] @ (xd[s] - xd_des[s]) - K_blocks[i] @ x_err[s]
        if i > 0:
            higher = slice(0, o[i])
            F -= Lam_i @ gammas[i] @ xdd_des[higher] + (Lam_i @ Gamma_dots[i] + md_i @ gammas[i]) @ xd_des[higher]
        tau = tau + Jbar[s].T @ F
    return tau

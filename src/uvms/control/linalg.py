"""Dense linear algebra for small matrices (n ≲ 30) as numba loops.

At this size LAPACK's call overhead dominates the arithmetic (ARCHITECTURE.md: numpy ``solve`` of a 14×14 costs
5.6 µs, a hand-written Cholesky solve 1.1 µs), so the controller's factorizations are written out here.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.spatial import jit


@jit
def cholesky_lower(A):
    """L with A = L Lᵀ for a symmetric positive-definite A; raises if A is not positive definite."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            raise np.linalg.LinAlgError("matrix is not positive definite")
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return L


@jit
def solve_lower(L, B):
    """X = L⁻¹ B for lower-triangular L (B: n × m); row-oriented so the inner loop runs along contiguous rows."""
    n, m = B.shape
    X = np.empty((n, m))
    for i in range(n):
        for c in range(m):
            X[i, c] = B[i, c]
        for k in range(i):
            lik = L[i, k]
            for c in range(m):
                X[i, c] -= lik * X[k, c]
        inv = 1.0 / L[i, i]
        for c in range(m):
            X[i, c] *= inv
    return X


@jit
def solve_upper(U, B):
    """X = U⁻¹ B for upper-triangular U (B: n × m); row-oriented."""
    n, m = B.shape
    X = np.empty((n, m))
    for i in range(n - 1, -1, -1):
        for c in range(m):
            X[i, c] = B[i, c]
        for k in range(i + 1, n):
            uik = U[i, k]
            for c in range(m):
                X[i, c] -= uik * X[k, c]
        inv = 1.0 / U[i, i]
        for c in range(m):
            X[i, c] *= inv
    return X


@jit
def solve_right_lower_transposed(A, L):
    """B = A L⁻ᵀ (B Lᵀ = A) for lower-triangular L, row by row (the inner loops run along contiguous rows)."""
    n, m = A.shape
    B = np.empty((n, m))
    for r in range(n):
        for i in range(m):
            s = A[r, i]
            for k in range(i):
                s -= B[r, k] * L[i, k]
            B[r, i] = s / L[i, i]
    return B


@jit
def lq_lower(B):
    """The lower-triangular L_b of the LQ decomposition B = L_b Q (Householder reflections applied to B's rows
    from the right; Q is not formed)."""
    return lq_lower_inplace(B.copy())


@jit
def lq_lower_inplace(R):
    """:func:`lq_lower`, overwriting R (n × n) with L_b."""
    n = R.shape[0]
    v = np.empty(n)
    for k in range(n - 1):
        norm = 0.0
        for j in range(k, n):
            norm += R[k, j] * R[k, j]
        norm = math.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if R[k, k] >= 0.0 else norm
        vv = 0.0
        for j in range(k, n):
            v[j] = R[k, j]
        v[k] -= alpha
        for j in range(k, n):
            vv += v[j] * v[j]
        if vv == 0.0:
            continue
        scale = 2.0 / vv
        for r in range(k, n):
            s = 0.0
            for j in range(k, n):
                s += R[r, j] * v[j]
            s *= scale
            for j in range(k, n):
                R[r, j] -= s * v[j]
        for j in range(k + 1, n):
            R[k, j] = 0.0
    return R


@jit
def smallest_singular_value_lower(Lii):
    """σ_min of a small lower-triangular block by inverse iteration on (L Lᵀ)⁻¹: two in-place triangular solves
    per iteration, Rayleigh quotient to 1e-12 relative. Converges fastest near a singularity, where it matters."""
    m = Lii.shape[0]
    if m == 1:
        return abs(Lii[0, 0])
    x = np.full(m, 1.0 / math.sqrt(m))
    y = np.empty(m)
    lam = 0.0
    for _ in range(500):
        for i in range(m):  # y = L⁻¹ x
            s = x[i]
            for k in range(i):
                s -= Lii[i, k] * y[k]
            y[i] = s / Lii[i, i]
        for i in range(m - 1, -1, -1):  # y ← L⁻ᵀ y
            s = y[i]
            for k in range(i + 1, m):
                s -= Lii[k, i] * y[k]
            y[i] = s / Lii[i, i]
        new = 0.0
        nrm = 0.0
        for i in range(m):
            new += x[i] * y[i]
            nrm += y[i] * y[i]
        nrm = math.sqrt(nrm)
        for i in range(m):
            x[i] = y[i] / nrm
        if abs(new - lam) <= 1e-12 * abs(new):
            lam = new
            break
        lam = new
    return 1.0 / math.sqrt(lam)

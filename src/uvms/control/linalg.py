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
def householder_qr(A):
    """Q (n × n orthogonal) and R (n × n upper triangular) with A = Q R, for a square A."""
    n = A.shape[0]
    R = A.copy()
    Q = np.eye(n)
    v = np.empty(n)
    for k in range(n - 1):
        norm = 0.0
        for i in range(k, n):
            norm += R[i, k] * R[i, k]
        norm = math.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if R[k, k] >= 0.0 else norm
        vnorm2 = 0.0
        for i in range(k, n):
            v[i] = R[i, k]
        v[k] -= alpha
        for i in range(k, n):
            vnorm2 += v[i] * v[i]
        if vnorm2 == 0.0:
            continue
        # R ← (I − 2 v vᵀ / vᵀv) R ; Q ← Q (I − 2 v vᵀ / vᵀv)
        for c in range(k, n):
            s = 0.0
            for i in range(k, n):
                s += v[i] * R[i, c]
            s *= 2.0 / vnorm2
            for i in range(k, n):
                R[i, c] -= s * v[i]
        for r in range(n):
            s = 0.0
            for i in range(k, n):
                s += Q[r, i] * v[i]
            s *= 2.0 / vnorm2
            for i in range(k, n):
                Q[r, i] -= s * v[i]
        for i in range(k + 1, n):
            R[i, k] = 0.0
    return Q, R


@jit
def symmetric_eigenvalues(S):
    """Eigenvalues (ascending) of a small symmetric matrix by cyclic Jacobi rotations."""
    n = S.shape[0]
    A = S.copy()
    for _sweep in range(50):
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += A[i, j] * A[i, j]
        if off <= 1e-30 * (1.0 + np.sum(A * A)):
            break
        for p in range(n):
            for q in range(p + 1, n):
                if A[p, q] == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * A[p, q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
    return np.sort(np.diag(A).copy())


@jit
def smallest_singular_value(L):
    """σ_min of a small square matrix: the square root of the smallest eigenvalue of Lᵀ L."""
    n = L.shape[0]
    if n == 1:
        return abs(L[0, 0])
    G = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += L[k, i] * L[k, j]
            G[i, j] = s
    return math.sqrt(max(symmetric_eigenvalues(G)[0], 0.0))

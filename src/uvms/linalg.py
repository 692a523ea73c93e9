"""Dense linear algebra for small matrices (n ≲ 30) as numba loops.

At this size LAPACK's call overhead dominates the arithmetic (numpy ``solve`` of a 14×14 costs 5.6 µs, a
hand-written Cholesky solve 1.1 µs, as measured when this module was written), so the controller's
factorizations are written out here.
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
def dot(a, b):
    """aᵀb by a loop (one summation order for every caller)."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@jit
def matmul(A, B):
    """A B by loops (numba's @ calls BLAS, whose call overhead exceeds a 14 × 14 product, and compiles slowly)."""
    n, m = A.shape
    p = B.shape[1]
    out = np.zeros((n, p))
    for i in range(n):
        for k in range(m):
            aik = A[i, k]
            for j in range(p):
                out[i, j] += aik * B[k, j]
    return out


@jit
def matvec(A, x):
    """A x by loops (numba's @ calls BLAS, whose overhead exceeds a 14 × 14 product)."""
    n, m = A.shape
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += A[i, k] * x[k]
        out[i] = s
    return out


@jit
def matvec_transposed(A, x):
    """Aᵀ x by loops."""
    n, m = A.shape
    out = np.zeros(m)
    for k in range(n):
        xk = x[k]
        for i in range(m):
            out[i] += A[k, i] * xk
    return out


@jit
def solve_lower_vec(L, b):
    """x = L⁻¹ b for lower-triangular L."""
    n = b.shape[0]
    x = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    return x


@jit
def solve_upper_vec(U, b):
    """x = U⁻¹ b for upper-triangular U."""
    n = b.shape[0]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= U[i, k] * x[k]
        x[i] = s / U[i, i]
    return x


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
    """B = A L⁻ᵀ (B Lᵀ = A) for lower-triangular L, as Bᵀ = L⁻¹Aᵀ: the row-oriented :func:`solve_lower` on Aᵀ
    (twice as fast as solving each row of B, whose inner loops would be short dot products)."""
    return solve_lower(L, A.T.copy()).T.copy()


@jit
def lq_lower_inplace(R):
    """The lower-triangular L_b of the LQ decomposition R = L_b Q (Householder reflections applied to R's rows
    from the right; Q is not formed), overwriting R (n × n) with L_b."""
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
def cholesky_solve(L, b):
    """x = (L Lᵀ)⁻¹ b for the Cholesky factor L of a symmetric positive-definite matrix."""
    n = b.shape[0]
    inv_diag = np.empty(n)
    for i in range(n):
        inv_diag[i] = 1.0 / L[i, i]
    x = np.empty(n)
    _apply_gram_inverse(L, inv_diag, b, x)
    return x


@jit
def _apply_gram_inverse(L, inv_diag, x, y):
    """y = (L Lᵀ)⁻¹ x for lower-triangular L (``inv_diag`` = 1/diag(L)): two triangular solves."""
    m = x.shape[0]
    for i in range(m):
        s = x[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s * inv_diag[i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= L[k, i] * y[k]
        y[i] = s * inv_diag[i]


@jit
def _orthogonalize(w, V, rows):
    """w ← w − Σ_j (wᵀv_j) v_j over the orthonormal rows v_0 … v_{rows−1} of V (one Gram-Schmidt pass)."""
    for j in range(rows):
        c = 0.0
        for i in range(w.shape[0]):
            c += w[i] * V[j, i]
        for i in range(w.shape[0]):
            w[i] -= c * V[j, i]


@jit
def _tridiagonal_lambda_max(a, b):
    """λ_max of the symmetric tridiagonal matrix (diagonal a, off-diagonal b): Laguerre's iteration on its
    characteristic polynomial (three-term recurrences for p, p', p'') from the Gershgorin bound above. Every root
    is real, so it converges monotonically to the largest one, cubically. The iteration runs on T / 2^k with
    2^k ≥ ‖T‖_∞ (exact: a power of two), so p ~ x^m stays finite for any size m."""
    m = a.shape[0]
    x = 0.0
    norm = 0.0
    for i in range(m):
        off = (abs(b[i - 1]) if i > 0 else 0.0) + (abs(b[i]) if i < m - 1 else 0.0)
        x = max(x, a[i] + off)
        norm = max(norm, abs(a[i]) + off)
    if norm == 0.0:
        return 0.0
    if not norm < math.inf:  # an overflowed (or NaN) T
        return math.inf
    scale = 2.0 ** math.ceil(math.log2(norm))
    inv = 1.0 / scale
    x *= inv
    for _ in range(100):
        p0, p1 = 1.0, a[0] * inv - x  # p_i(x) = det(T_i − x I) of T / 2^k, with its first and second derivatives
        d0, d1 = 0.0, -1.0
        e0, e1 = 0.0, 0.0
        for i in range(1, m):
            bi = b[i - 1] * inv
            bb = bi * bi
            c = a[i] * inv - x
            e0, e1 = e1, c * e1 - 2.0 * d1 - bb * e0
            d0, d1 = d1, c * d1 - p1 - bb * d0
            p0, p1 = p1, c * p1 - bb * p0
        if p1 == 0.0:
            break
        h = (m - 1) * ((m - 1) * d1 * d1 - m * p1 * e1)
        den = d1 + math.copysign(math.sqrt(max(h, 0.0)), d1)
        if den == 0.0:
            break
        step = m * p1 / den
        if not step > 4e-16 * abs(x):  # at the root (or rounding turned the step around)
            break
        x -= step
    return x * scale


@jit
def smallest_singular_value_lower(Lii):
    """σ_min of a small lower-triangular block: λ_max of (L Lᵀ)⁻¹ by m steps of Lanczos with full
    reorthogonalization (exact in m steps: the Krylov space is the whole space), then Laguerre's iteration on the
    tridiagonal matrix's characteristic polynomial. Accurate to full relative precision in λ_max, also near a singularity, at O(m³) cost."""
    m = Lii.shape[0]
    if m == 1:
        return abs(Lii[0, 0])
    inv_diag = np.empty(m)
    for i in range(m):
        if Lii[i, i] == 0.0:  # a zero pivot: exactly singular
            return 0.0
        inv_diag[i] = 1.0 / Lii[i, i]
    V = np.zeros((m, m))
    a = np.zeros(m)
    b = np.zeros(m)
    w = np.empty(m)
    for i in range(m):
        V[0, i] = 1.0 / math.sqrt(m)
    norm_T = 0.0
    for k in range(m):
        _apply_gram_inverse(Lii, inv_diag, V[k], w)
        for i in range(m):
            a[k] += w[i] * V[k, i]
        norm_T = max(norm_T, abs(a[k]))
        if k == m - 1:
            break
        _orthogonalize(w, V, k + 1)  # w ⟂ V[0..k] (full reorthogonalization)
        beta = 0.0
        for i in range(m):
            beta += w[i] * w[i]
        beta = math.sqrt(beta)
        if beta > 1e-14 * norm_T:
            b[k] = beta
            for i in range(m):
                V[k + 1, i] = w[i] / beta
        else:  # an invariant subspace: go on with the unit vector least represented in V[0..k] (T decouples)
            best = -1.0
            for e in range(m):
                for i in range(m):
                    w[i] = 1.0 if i == e else 0.0
                _orthogonalize(w, V, k + 1)
                _orthogonalize(w, V, k + 1)  # twice: e's component along V is large
                nrm = 0.0
                for i in range(m):
                    nrm += w[i] * w[i]
                nrm = math.sqrt(nrm)
                if nrm > best:
                    best = nrm
                    for i in range(m):
                        V[k + 1, i] = w[i] / nrm
            b[k] = 0.0
    lam = _tridiagonal_lambda_max(a, b)
    if not (lam > 0.0 and norm_T < math.inf):  # (L Lᵀ)⁻¹ overflowed: numerically singular
        return 0.0
    return 1.0 / math.sqrt(lam)


@jit
def abs_determinant(A):
    """|det A| of a small square matrix by Gaussian elimination with partial pivoting (one code for every caller,
    so that decisions taken on it are the same in Python and in compiled loops)."""
    n = A.shape[0]
    U = A.copy()
    det = 1.0
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(U[i, k]) > abs(U[p, k]):
                p = i
        pivot = U[p, k]
        if pivot == 0.0:
            return 0.0
        if p != k:
            for j in range(k, n):
                U[k, j], U[p, j] = U[p, j], U[k, j]
        det *= pivot
        for i in range(k + 1, n):
            f = U[i, k] / pivot
            for j in range(k + 1, n):
                U[i, j] -= f * U[k, j]
    return abs(det)


RANK_TOLERANCE = 1e-10
"""A counts as rank deficient when min |R_kk| < RANK_TOLERANCE · max |R_kk| in its QR factorization."""


@jit
def least_squares_qr(A, b, x):
    """Least-squares solution x of A x ≈ b (A m×n, m ≥ n) by Householder QR; A and b are overwritten.

    Returns False, leaving x undefined, when A is (numerically) rank deficient (min |R_kk| below
    RANK_TOLERANCE · max |R_kk|): then a minimum-norm solution needs the SVD.
    For full column rank the least-squares solution is unique and equals pinv(A) b.
    """
    m, n = A.shape
    for k in range(n):
        norm = 0.0
        for i in range(k, m):
            norm += A[i, k] * A[i, k]
        norm = math.sqrt(norm)
        if norm == 0.0:
            return False
        alpha = -norm if A[k, k] >= 0.0 else norm
        # Householder vector v = a_k − α e_k stored in place of column k (rows k..m−1)
        A[k, k] -= alpha
        v_norm2 = 0.0
        for i in range(k, m):
            v_norm2 += A[i, k] * A[i, k]
        if v_norm2 > 0.0:
            for j in range(k + 1, n):
                dot = 0.0
                for i in range(k, m):
                    dot += A[i, k] * A[i, j]
                factor = 2.0 * dot / v_norm2
                for i in range(k, m):
                    A[i, j] -= factor * A[i, k]
            dot = 0.0
            for i in range(k, m):
                dot += A[i, k] * b[i]
            factor = 2.0 * dot / v_norm2
            for i in range(k, m):
                b[i] -= factor * A[i, k]
        A[k, k] = alpha  # R_kk; the rest of column k is no longer needed
    r_max = 0.0
    r_min = math.inf
    for k in range(n):
        r_max = max(r_max, abs(A[k, k]))
        r_min = min(r_min, abs(A[k, k]))
    if r_min < RANK_TOLERANCE * r_max:
        return False
    solution = solve_upper_vec(A, b[:n])  # R x = (Qᵀb)[:n], R in A's upper triangle
    for k in range(n):
        x[k] = solution[k]
    return True

"""The core numerics of the hierarchical compliance controller (docs/controller.md §2–5 and the checks of §14).

Two kinds of system: synthetic ones (a random SPD M of size 6-14 and random full-rank task Jacobians, several
partitions including a 1-D top level), where everything is exact linear algebra, and the AIAUV at random
states with the hierarchies [camera (6); joints (8)] and [obstacle (1); camera (6); joints − k (7)].
The references are the textbook projector formulas with explicit inverses (``textbook_*``) and plain numpy.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_close, fd_along, nonsingular_dropped_joint, random_configuration, random_state
from uvms import dynamics as dyn
from uvms.control import (
    CameraTask,
    HierarchicalComplianceController,
    JointTask,
    Level,
    SphereDistanceTask,
    TaskReference,
)
from uvms.control.hierarchy import (
    compact_torque,
    decompose,
    extended_jacobian_derivative_kernel,
    extended_jacobian_kernel,
    level_offsets,
    textbook_extended_jacobian,
    textbook_torque,
)
from uvms.linalg import smallest_singular_value_lower
from uvms.errors import ConfigError, SingularityError
from uvms.dynamics.integrator import integrate_configuration

N_STATES = 10  # AIAUV states; each is used with both hierarchies
PARTITIONS = [(1, 5), (3, 3), (1, 2, 3), (2, 5, 1), (1, 6, 3), (4, 1, 5, 2), (6, 8), (1, 6, 7), (2,) * 7]


def level_slices(offsets) -> list[slice]:
    return [slice(int(offsets[i]), int(offsets[i + 1])) for i in range(len(offsets) - 1)]


def block_diagonal_part(X, offsets) -> np.ndarray:
    out = np.zeros_like(X)
    for s in level_slices(offsets):
        out[s, s] = X[s, s]
    return out


def block_diag(blocks) -> np.ndarray:
    n = sum(b.shape[0] for b in blocks)
    out = np.zeros((n, n))
    k = 0
    for b in blocks:
        m = b.shape[0]
        out[k:k + m, k:k + m] = b
        k += m
    return out


def random_spd(rng, n, cond=1e2) -> np.ndarray:
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    S = Q @ np.diag(np.logspace(0.0, np.log10(cond), n)[rng.permutation(n)]) @ Q.T
    return 0.5 * (S + S.T)


def random_full_rank(rng, n, max_cond=1e3) -> np.ndarray:
    while True:
        A = rng.normal(size=(n, n))
        if np.linalg.cond(A) < max_cond:
            return A


def split_rows(A, dims) -> list[np.ndarray]:
    return [A[s] for s in level_slices(level_offsets(dims))]


# ------------------------------------------------------------------------------------------------------------
# synthetic systems
# ------------------------------------------------------------------------------------------------------------
@pytest.fixture(params=PARTITIONS, ids=lambda dims: "x".join(map(str, dims)))
def synthetic(request):
    dims = request.param
    n = sum(dims)
    rng = np.random.default_rng(100 + PARTITIONS.index(dims))
    M = random_spd(rng, n)
    A = random_full_rank(rng, n)
    return dims, M, split_rows(A, dims), rng


def test_qr_extended_jacobian_equals_the_projector_form(synthetic):
    """J̄_i = L_ii Q_i Lᵀ (§2) equals J_i N_iᵀ (eq. 10), and Λ_i = L_ii⁻ᵀL_ii⁻¹ equals (J̄_iM⁻¹J̄_iᵀ)⁻¹."""
    dims, M, jacobians, _ = synthetic
    dec = decompose(M, jacobians)
    Jbar_ref, lambdas_ref, _ = textbook_extended_jacobian(M, jacobians)
    assert_close(dec.Jbar, Jbar_ref, 1e-10, what="J̄")
    for i, (Lam, Lam_ref) in enumerate(zip(dec.Lambdas, lambdas_ref)):
        assert Lam.shape == (dims[i], dims[i])
        assert_close(Lam, Lam_ref, 1e-10, what=f"Λ_{i + 1}")


def test_level_inertia_is_block_diagonal(synthetic):
    """M̄ = J̄⁻ᵀMJ̄⁻¹ = blkdiag(Λ_i) and J̄M⁻¹J̄ᵀ = blkdiag(Λ_i⁻¹), with J̄⁻¹ = [J̄_1^{M+} … J̄_r^{M+}]."""
    _, M, jacobians, _ = synthetic
    dec = decompose(M, jacobians)
    o = dec.offsets
    n = M.shape[0]
    Jbar_inv_np = np.linalg.inv(dec.Jbar)  # independent of the kernel's J̄⁻¹
    for Jinv in (Jbar_inv_np, dec.Jbar_inv):
        Mbar = Jinv.T @ M @ Jinv
        off = Mbar - block_diagonal_part(Mbar, o)
        assert np.linalg.norm(off) <= 1e-9 * np.linalg.norm(Mbar)
        assert_close(Mbar, dec.Lam, 1e-9, what="J̄⁻ᵀMJ̄⁻¹ vs blkdiag(Λ)")
    assert_close(block_diag(dec.Lambdas), dec.Lam, 0.0, what="Lam is blkdiag(Lambdas)")
    W = dec.Jbar @ np.linalg.solve(M, dec.Jbar.T)
    off = W - block_diagonal_part(W, o)
    assert np.linalg.norm(off) <= 1e-9 * np.linalg.norm(W)
    for s, Lam in zip(level_slices(o), dec.Lambdas):
        assert_close(W[s, s] @ Lam, np.eye(Lam.shape[0]), 1e-9, what="J̄_iM⁻¹J̄_iᵀ Λ_i")
    assert_close(dec.Jbar_inv @ dec.Jbar, np.eye(n), 1e-10, what="J̄⁻¹J̄")
    assert_close(dec.Jbar_inv, Jbar_inv_np, 1e-9, what="J̄⁻¹ (kernel vs numpy)")
    # J̄_i^{M+} = M⁻¹J̄_iᵀΛ_i column block by column block
    for s, Lam in zip(level_slices(o), dec.Lambdas):
        assert_close(dec.Jbar_inv[:, s], np.linalg.solve(M, dec.Jbar[s].T) @ Lam, 1e-9, what="J̄_i^{M+}")


def test_T_is_unit_lower_block_triangular_with_minus_gamma(synthetic):
    """T = J̄A⁻¹: identity diagonal blocks, zero above, T_{i,<i} = −Γ_i (Γ_i = J_iJ^{aug,M+}_{i−1}); TA = J̄."""
    _, M, jacobians, _ = synthetic
    dec = decompose(M, jacobians)
    _, _, gammas = textbook_extended_jacobian(M, jacobians)
    n = M.shape[0]
    slices = level_slices(dec.offsets)
    for i, si in enumerate(slices):
        for j, sj in enumerate(slices):
            if j == i:
                assert_close(dec.T[si, sj], np.eye(si.stop - si.start), 1e-10, what=f"T_{i + 1}{i + 1}")
            elif j > i:
                assert np.abs(dec.T[si, sj]).max() <= 1e-10 * np.abs(dec.T).max(), f"T_{i + 1}{j + 1} ≠ 0"
        if i > 0:
            assert_close(dec.T[si, :si.start], -gammas[i], 1e-10, atol=1e-12, what=f"T_{i + 1},<{i + 1} = −Γ")
    assert_close(dec.T @ dec.A, dec.Jbar, 1e-10, what="T A = J̄")
    assert_close(dec.A_inv @ dec.A, np.eye(n), 1e-10, what="A⁻¹A")


def test_sigma_min_is_the_smallest_singular_value_of_each_diagonal_block(synthetic):
    """σ_min(L_ii) from the kernel equals numpy's SVD of L_b's diagonal blocks, and σ_min² = 1/λ_max(Λ_i)."""
    _, M, jacobians, _ = synthetic
    dec = decompose(M, jacobians)
    L = np.linalg.cholesky(M)
    B = np.linalg.solve(L, dec.A.T).T  # A L⁻ᵀ
    _, R = np.linalg.qr(B.T)
    L_b = R.T
    _, lambdas_ref, _ = textbook_extended_jacobian(M, jacobians)
    assert dec.sigma_min.shape == (len(jacobians),)
    for i, s in enumerate(level_slices(dec.offsets)):
        sigma_svd = np.linalg.svd(L_b[s, s], compute_uv=False).min()
        assert dec.sigma_min[i] == pytest.approx(sigma_svd, rel=1e-9)
        lam_max = np.linalg.eigvalsh(lambdas_ref[i]).max()
        assert dec.sigma_min[i] ** 2 == pytest.approx(1.0 / lam_max, rel=1e-9)


@pytest.mark.parametrize("kind", ["random", "near-singular", "diagonal", "identity", "repeated"])
def test_smallest_singular_value_of_triangular_blocks(kind):
    """The Lanczos σ_min equals numpy's SVD to 1e-9 relative, also for the start vector's invariant subspaces
    (diagonal, identity, repeated singular values) and within 1e-7 of singular."""
    rng = np.random.default_rng(7)
    for m in range(1, 9):
        for _ in range(20):
            if kind == "random":
                L = np.tril(rng.normal(size=(m, m))) + np.diag(rng.uniform(0.5, 2.0, m))
            elif kind == "near-singular":
                L = np.tril(rng.normal(size=(m, m)))
                L[np.diag_indices(m)] = np.abs(np.diag(L)) + 10.0 ** rng.uniform(-7, 0, m)
            elif kind == "diagonal":
                L = np.diag(rng.uniform(0.1, 3.0, m))
            elif kind == "identity":
                L = np.eye(m)
            else:
                Q, _ = np.linalg.qr(rng.normal(size=(m, m)))
                _, R = np.linalg.qr(np.diag(np.repeat([0.3, 2.0], m)[:m]) @ Q)
                L = R.T
            sigma = np.linalg.svd(L, compute_uv=False).min()
            assert smallest_singular_value_lower(np.ascontiguousarray(L)) == pytest.approx(sigma, rel=1e-9)


@pytest.mark.parametrize("m", [16, 24, 36, 44])
def test_smallest_singular_value_of_large_blocks(m):
    """Blocks of the size of a long snake's joint level (nv up to 44): the characteristic polynomial of the
    Lanczos matrix grows like λ^m, which overflowed before the iteration was scaled (σ_min came out as 0 or inf)."""
    rng = np.random.default_rng(m)
    for _ in range(5):
        L = np.tril(rng.normal(size=(m, m))) + np.diag(rng.uniform(0.5, 2.0, m))
        L[m // 2, m // 2] = 1e-3  # σ_min ≲ 1e-3, so λ_max((L Lᵀ)⁻¹) ≳ 1e6, and λ^(2m) overflows unscaled
        sigma = np.linalg.svd(L, compute_uv=False).min()
        assert smallest_singular_value_lower(np.ascontiguousarray(L)) == pytest.approx(sigma, rel=1e-9)


def test_smallest_singular_value_of_singular_blocks_is_zero():
    """An exactly singular block (a zero pivot, as when a level repeats a higher one) and one whose inverse
    overflows give σ_min = 0, never a large value that would pass the singularity bound."""
    rng = np.random.default_rng(11)
    for m in range(2, 9):
        L = np.tril(rng.normal(size=(m, m)))
        L[m // 2, m // 2] = 0.0
        assert smallest_singular_value_lower(np.ascontiguousarray(L)) == 0.0
        L[m // 2, m // 2] = 1e-200  # (L Lᵀ)⁻¹ overflows
        assert smallest_singular_value_lower(np.ascontiguousarray(L)) == pytest.approx(0.0, abs=1e-150)


def test_exact_extended_jacobian_derivative_equals_the_difference(synthetic):
    """J̄̇ through the Cholesky and LQ factors (jbar_dot_from_factors) equals the fourth-order difference of J̄
    along M + sṀ, A + sȦ, for any partition."""
    dims, M, jacobians, rng = synthetic
    n = sum(dims)
    offsets = level_offsets(dims)
    A = np.vstack(jacobians)
    W = rng.normal(size=(n, n))
    M_dot, A_dot = W + W.T, rng.normal(size=(n, n))
    exact = extended_jacobian_derivative_kernel(M, A, M_dot, A_dot, offsets)
    fd = five_point(lambda s: extended_jacobian_kernel(M + s * M_dot, A + s * A_dot, offsets), 1e-4)
    assert_close(exact, fd, 1e-8, what="J̄̇")


def _synthetic_control_inputs(rng, n, offsets):
    """Random (C, D, g, ζ, Ȧ, J̄̇, ẋ^d, ẍ^d, x̃, K, D_K); gains block-diagonal SPD."""
    C = rng.normal(size=(n, n))
    D = random_spd(rng, n, 10.0)
    K = block_diag([random_spd(rng, s.stop - s.start, 10.0) for s in level_slices(offsets)])
    D_K = block_diag([random_spd(rng, s.stop - s.start, 10.0) for s in level_slices(offsets)])
    return dict(C=C, D=D, g=rng.normal(size=n), zeta=rng.normal(size=n), A_dot=rng.normal(size=(n, n)),
                Jbar_dot=rng.normal(size=(n, n)), xd_des=rng.normal(size=n), xdd_des=rng.normal(size=n),
                x_err=rng.normal(size=n), K=K, D_K=D_K)


def test_strict_priority_on_synthetic_systems(synthetic):
    """Adding J̄_jᵀδF to τ leaves ẍ_i (i < j) unchanged and changes ẍ_j by exactly Λ_j⁻¹δF (ζ̇ = M⁻¹(τ − h))."""
    dims, M, jacobians, rng = synthetic
    n = M.shape[0]
    dec = decompose(M, jacobians)
    o = dec.offsets
    args = _synthetic_control_inputs(rng, n, o)
    tau = compact_torque(dec, **args)[0]
    h = (args["C"] + args["D"]) @ args["zeta"] + args["g"]
    jdot_zeta = rng.normal(size=n)  # J̇ζ: the same at both torques

    def accelerations(t):
        return dec.A @ np.linalg.solve(M, t - h) + jdot_zeta

    xdd = accelerations(tau)
    slices = level_slices(o)
    for j, sj in enumerate(slices):
        u = rng.normal(size=dims[j])
        u /= np.linalg.norm(u)
        dF = dec.Lambdas[j] @ u  # so that the level-j acceleration changes by the unit vector u
        change = accelerations(tau + dec.Jbar[sj].T @ dF) - xdd
        scale = np.linalg.norm(xdd) + 1.0
        for i in range(j):
            moved = np.linalg.norm(change[slices[i]])
            assert moved <= 1e-9 * scale, f"level {j + 1} force moved level {i + 1} by {moved:.2e}"
        assert_close(change[sj], u, 1e-8, what=f"level {j + 1} response")
        if j > 0:  # the test can fail: the plain J_jᵀδF does disturb the higher levels
            naive = accelerations(tau + jacobians[j].T @ dF) - xdd
            assert np.linalg.norm(naive[: sj.start]) > 1e-3


def five_point(f, h):
    """d/ds f(s) at s = 0 by the fourth-order central stencil; f returns an array or a list of arrays."""
    fp, fm, fp2, fm2 = f(h), f(-h), f(2 * h), f(-2 * h)
    if isinstance(fp, list):
        return [(8 * (a - b) - (c - d)) / (12 * h) for a, b, c, d in zip(fp, fm, fp2, fm2)]
    return (8 * (fp - fm) - (fp2 - fm2)) / (12 * h)


def test_compact_torque_equals_textbook_torque_on_synthetic_systems(synthetic):
    """§3: the compact v-form law and the textbook projector law (γ_i terms) give the same τ.
    M(s) and A(s) are linear in a scalar s (ṡ = 1); J̄̇ (of the QR form, for the compact law) and J̄̇, Γ̇ (of the
    projector form, for the textbook law) come from central differences in s."""
    dims, M0, jacobians, rng = synthetic
    n = M0.shape[0]
    A0 = np.vstack(jacobians)
    S = rng.normal(size=(n, n))
    M1 = 0.1 * (S + S.T)
    A1 = rng.normal(size=(n, n))
    dec = decompose(M0, jacobians)
    args = _synthetic_control_inputs(rng, n, dec.offsets)
    hs = 1e-4
    along = lambda s: (M0 + s * M1, split_rows(A0 + s * A1, dims))  # noqa: E731
    args.update(A_dot=A1, Jbar_dot=five_point(lambda s: decompose(*along(s)).Jbar, hs))
    tau = compact_torque(dec, **args)[0]
    Jbar_dot_tb = five_point(lambda s: textbook_extended_jacobian(*along(s))[0], hs)
    Gamma_dots = five_point(lambda s: textbook_extended_jacobian(*along(s))[2], hs)
    slices = level_slices(dec.offsets)
    K_blocks = [args["K"][s, s] for s in slices]
    D_blocks = [args["D_K"][s, s] for s in slices]
    tau_tb = textbook_torque(M0, args["C"], args["D"], args["g"], args["zeta"], jacobians, Jbar_dot_tb,
                             Gamma_dots, args["xd_des"], args["xdd_des"], args["x_err"], K_blocks, D_blocks)
    assert_close(tau - args["g"], tau_tb - args["g"], 1e-7, what="compact vs textbook τ")


# ------------------------------------------------------------------------------------------------------------
# the AIAUV
# ------------------------------------------------------------------------------------------------------------
def _spd_gain(rng, dim, low, high):
    Q, _ = np.linalg.qr(rng.normal(size=(dim, dim)))
    G = Q @ np.diag(rng.uniform(low, high, dim)) @ Q.T
    return 0.5 * (G + G.T)


def _camera_target(model, q, rng):
    """A desired camera pose a few cm and degrees from the current one."""
    from uvms.spatial import rotation_about_axis, transform

    T = dyn.frame_pose(model, q, "camera")
    axis = rng.normal(size=3)
    R = rotation_about_axis(axis / np.linalg.norm(axis), np.radians(3.0))
    return T @ transform(R, rng.normal(0.0, 0.05, 3))


def make_case(model, rng, q, zeta, three_levels: bool):
    """(controller, tasks, references, K blocks, D blocks) of one hierarchy at the state (q, ζ)."""
    camera = CameraTask()
    if three_levels:
        direction = rng.normal(size=3)
        obstacle = SphereDistanceTask(center_m=tuple(q[0:3] + 1.5 * direction / np.linalg.norm(direction)),
                                      radius_m=0.3)
        k = nonsingular_dropped_joint(model, q, [obstacle, camera], JointTask())
        tasks = [obstacle, camera, JointTask().without(k)]
    else:
        tasks = [camera, JointTask()]
    K_blocks = [_spd_gain(rng, t.dim, 5.0, 50.0) for t in tasks]
    D_blocks = [_spd_gain(rng, t.dim, 5.0, 30.0) for t in tasks]
    levels = [Level(t, K, D) for t, K, D in zip(tasks, K_blocks, D_blocks)]
    ctl = HierarchicalComplianceController(model, levels)
    refs = {}
    for t in tasks:
        if isinstance(t, CameraTask):
            position = _camera_target(model, q, rng)
        else:
            position = t.value(model, q) + rng.normal(0.0, 0.05, t.dim)
        refs[t.name] = TaskReference(position=position, velocity=rng.normal(0.0, 0.2, t.dim),
                                     acceleration=rng.normal(0.0, 0.5, t.dim))
    return ctl, tasks, refs, K_blocks, D_blocks


@pytest.fixture(scope="module")
def vehicle_cases(aiauv):
    rng = np.random.default_rng(2024)
    cases = []
    for _ in range(N_STATES):
        q, zeta = random_state(aiauv, rng)
        for three in (False, True):
            cases.append((q, zeta) + make_case(aiauv, rng, q, zeta, three))
    return cases


def _stacked_references(tasks, refs):
    xd = np.concatenate([refs[t.name].velocity for t in tasks])
    xdd = np.concatenate([refs[t.name].acceleration for t in tasks])
    return xd, xdd


def _task_accelerations(model, tasks, q, zeta, zeta_dot):
    """ẍ_i = J_iζ̇ + J̇_iζ, stacked."""
    return np.concatenate([t.jacobian(model, q) @ zeta_dot + t.jdot_zeta(model, q, zeta) for t in tasks])


def test_vehicle_hierarchies_are_well_conditioned(aiauv, vehicle_cases):
    for q, zeta, ctl, tasks, refs, _, _ in vehicle_cases:
        out = ctl.compute(0.0, q, zeta, refs)
        assert out.sigma_min.min() > 1e-3, f"{ctl.level_names}: σ_min = {out.sigma_min}"
        assert out.singular_levels == ()
        M = dyn.mass_matrix(aiauv, q)
        assert_close(out.sigma_min, decompose(M, [t.jacobian(aiauv, q) for t in tasks]).sigma_min, 1e-12)


def test_vehicle_qr_extended_jacobian_equals_the_projector_form(aiauv, vehicle_cases):
    for q, _, _, tasks, _, _, _ in vehicle_cases:
        M = dyn.mass_matrix(aiauv, q)
        jacobians = [t.jacobian(aiauv, q) for t in tasks]
        dec = decompose(M, jacobians)
        Jbar_ref, lambdas_ref, gammas = textbook_extended_jacobian(M, jacobians)
        assert_close(dec.Jbar, Jbar_ref, 1e-10, what="J̄")
        Jinv = np.linalg.inv(dec.Jbar)
        Mbar = Jinv.T @ M @ Jinv
        assert np.linalg.norm(Mbar - block_diagonal_part(Mbar, dec.offsets)) <= 1e-9 * np.linalg.norm(Mbar)
        assert_close(Mbar, block_diag(lambdas_ref), 1e-9, what="J̄⁻ᵀMJ̄⁻¹ vs blkdiag(Λ)")
        W = dec.Jbar @ np.linalg.solve(M, dec.Jbar.T)
        assert np.linalg.norm(W - block_diagonal_part(W, dec.offsets)) <= 1e-9 * np.linalg.norm(W)
        assert_close(dec.Jbar_inv @ dec.Jbar, np.eye(aiauv.nv), 1e-10, what="J̄⁻¹J̄")
        assert_close(dec.A_inv @ dec.A, np.eye(aiauv.nv), 1e-10, what="A⁻¹A")
        assert_close(dec.T @ dec.A, dec.Jbar, 1e-10, what="TA = J̄")
        for i, s in enumerate(level_slices(dec.offsets)):
            assert_close(dec.T[s, s], np.eye(s.stop - s.start), 1e-10)
            assert np.abs(dec.T[s, s.stop:]).max(initial=0.0) <= 1e-10 * np.abs(dec.T).max()
            if i > 0:
                assert_close(dec.T[s, :s.start], -gammas[i], 1e-10, atol=1e-12, what="T_{i,<i} = −Γ_i")
            lam_max = np.linalg.eigvalsh(lambdas_ref[i]).max()
            assert dec.sigma_min[i] ** 2 == pytest.approx(1.0 / lam_max, rel=1e-9)


def test_strict_priority_on_the_vehicle(aiauv, vehicle_cases):
    """Full controller τ, plant forward dynamics (ABA): a force J̄_jᵀδF on level j moves no level above j."""
    rng = np.random.default_rng(5)
    for q, zeta, ctl, tasks, refs, _, _ in vehicle_cases:
        tau = ctl.compute(0.0, q, zeta, refs).tau
        M = dyn.mass_matrix(aiauv, q)
        dec = decompose(M, [t.jacobian(aiauv, q) for t in tasks])
        xdd = _task_accelerations(aiauv, tasks, q, zeta, dyn.forward_dynamics(aiauv, q, zeta, tau))
        slices = level_slices(dec.offsets)
        for j, sj in enumerate(slices):
            u = rng.normal(size=tasks[j].dim)
            u /= np.linalg.norm(u)
            dF = dec.Lambdas[j] @ u
            zdd = dyn.forward_dynamics(aiauv, q, zeta, tau + dec.Jbar[sj].T @ dF)
            change = _task_accelerations(aiauv, tasks, q, zeta, zdd) - xdd
            scale = np.linalg.norm(xdd) + 1.0
            for i in range(j):
                assert np.linalg.norm(change[slices[i]]) <= 1e-9 * scale, (
                    f"{ctl.level_names}: level {j + 1} force changed level {i + 1} by "
                    f"{np.linalg.norm(change[slices[i]]):.2e}")
            assert_close(change[sj], u, 1e-7, what=f"level {j + 1} response")


def _gamma_dots_by_fd(model, tasks, q, zeta, step=1e-4):
    """Γ̇_i by the fourth-order central difference of the textbook Γ_i along q ⊕ sζ (h‖ζ‖ = step)."""
    def gammas(s):
        qs = integrate_configuration(q, s * zeta)
        jacobians = [t.jacobian(model, qs) for t in tasks]
        return textbook_extended_jacobian(dyn.mass_matrix(model, qs), jacobians)[2]

    return five_point(gammas, step / np.linalg.norm(zeta))


def test_compact_torque_equals_textbook_torque_on_the_vehicle(aiauv, vehicle_cases):
    """ctl.compute τ (compact law, §2 numerics) vs textbook_torque with J̄̇ from ctl.derivatives and Γ̇ by FD."""
    for q, zeta, ctl, tasks, refs, K_blocks, D_blocks in vehicle_cases:
        out = ctl.compute(0.0, q, zeta, refs)
        M, C, D, g = dyn.dynamics_terms(aiauv, q, zeta)
        Jbar_dot, _ = ctl.derivatives(q, zeta)
        Gamma_dots = _gamma_dots_by_fd(aiauv, tasks, q, zeta)
        xd, xdd = _stacked_references(tasks, refs)
        x_err = np.concatenate([t.error(aiauv, q, refs[t.name]) for t in tasks])
        assert_close(out.task_error, x_err, 0.0, what="x̃")
        jacobians = [t.jacobian(aiauv, q) for t in tasks]
        tau_tb = textbook_torque(M, C, D, g, zeta, jacobians, Jbar_dot, Gamma_dots, xd, xdd, x_err, K_blocks,
                                 D_blocks)
        assert_close(out.tau - g, tau_tb - g, 1e-7, what=f"{ctl.level_names}: compact vs textbook τ")


def _mu_delta(M, C, D, Jbar, Jbar_dot):
    """Full μ = J̄⁻ᵀ(C − MJ̄⁻¹J̄̇)J̄⁻¹ and δ = J̄⁻ᵀDJ̄⁻¹ (eq. 13) with explicit inverses."""
    Jinv = np.linalg.inv(Jbar)
    return Jinv.T @ (C - M @ Jinv @ Jbar_dot) @ Jinv, Jinv.T @ D @ Jinv


def closed_loop_levels(model, q, zeta, ctl, tasks, refs, K_blocks, D_blocks):
    """The closed loop of every level with the plant = ``model`` (§3/§14), from the textbook quantities: per level
    (its rows, μ_ii + δ_ii, Λ_i, the terms [Λ_i(v̇_i − v̇_i^d), (μ_ii+δ_ii)ṽ_i, D_iẋ̃_i, K_ix̃_i] that sum to zero,
    and Λ_i v̇_i for the scale); then the stack's (ζ̇, Jacobians, x̃, ẋ̃, ẍ^d)."""
    tau = ctl.compute(0.0, q, zeta, refs).tau
    zeta_dot = dyn.forward_dynamics(model, q, zeta, tau)
    M, C, D, _ = dyn.dynamics_terms(model, q, zeta)
    Minv = np.linalg.inv(M)
    jacobians = [t.jacobian(model, q) for t in tasks]
    A = np.vstack(jacobians)
    Jbar, lambdas, _ = textbook_extended_jacobian(M, jacobians)
    Jbar_dot, A_dot = ctl.derivatives(q, zeta)
    T = Jbar @ np.linalg.inv(A)
    T_dot = (Jbar_dot - T @ A_dot) @ np.linalg.inv(A)
    xd, xdd = _stacked_references(tasks, refs)
    x_err = np.concatenate([t.error(model, q, refs[t.name]) for t in tasks])
    xd_err = A @ zeta - xd
    v_dot = Jbar @ zeta_dot + Jbar_dot @ zeta
    v_dot_des = T @ xdd + T_dot @ xd
    v_err = Jbar @ zeta - T @ xd
    levels = []
    for i, s in enumerate(level_slices(level_offsets([t.dim for t in tasks]))):
        Lam = lambdas[i]
        Jp = Minv @ Jbar[s].T @ Lam  # J̄_i^{M+}
        mu_delta = Lam @ (Jbar[s] @ Minv @ C - Jbar_dot[s]) @ Jp + Jp.T @ D @ Jp
        terms = [Lam @ (v_dot[s] - v_dot_des[s]), mu_delta @ v_err[s], D_blocks[i] @ xd_err[s], K_blocks[i] @ x_err[s]]
        levels.append((s, mu_delta, Lam, terms, Lam @ v_dot[s]))
    return levels, (zeta_dot, jacobians, x_err, xd_err, xdd)


def assert_closed_loop(levels, names, rtol: float) -> None:
    """Every level's closed-loop terms sum to zero, relative to their size."""
    for i, (_, _, _, terms, inertial) in enumerate(levels):
        scale = sum(np.linalg.norm(x) for x in terms) + np.linalg.norm(inertial)
        residual = np.linalg.norm(sum(terms))
        assert residual <= rtol * scale, f"{names} level {i + 1}: residual {residual:.2e}, scale {scale:.2e}"


def test_instantaneous_closed_loop_residual(aiauv, vehicle_cases):
    """§3/§14: with the plant = the controller's model,
    Λ_i(v̇_i − v̇_i^d) + (μ_ii+δ_ii)ṽ_i + D_iẋ̃_i + K_ix̃_i = 0 for every level, and at level 1 also eq. 17
    without γ: Λ_1ẍ̃_1 + (μ_11+δ_11+D_1)ẋ̃_1 + K_1x̃_1 = 0 (in ẍ̃ from the analytic J̇_1ζ)."""
    for q, zeta, ctl, tasks, refs, K_blocks, D_blocks in vehicle_cases:
        levels, (zeta_dot, jacobians, x_err, xd_err, xdd) = closed_loop_levels(aiauv, q, zeta, ctl, tasks, refs,
                                                                               K_blocks, D_blocks)
        assert_closed_loop(levels, ctl.level_names, 1e-8)
        s, mu_delta, Lam, _, _ = levels[0]  # eq. 17 at level 1, in ẍ̃ from the analytic J̇ζ
        xdd_err = jacobians[0] @ zeta_dot + tasks[0].jdot_zeta(aiauv, q, zeta) - xdd[s]
        terms = [Lam @ xdd_err, (mu_delta + D_blocks[0]) @ xd_err[s], K_blocks[0] @ x_err[s]]
        scale = sum(np.linalg.norm(x) for x in terms)
        residual = np.linalg.norm(sum(terms))
        assert residual <= 1e-8 * scale, f"{ctl.level_names}: eq. 17 residual {residual:.2e}, scale {scale:.2e}"


def test_coriolis_structure_in_the_level_coordinates(aiauv, vehicle_cases):
    """μ_ij = −μ_jiᵀ (i ≠ j) and Λ̇_i − 2μ_ii skew (§2), to finite-difference accuracy; vᵀoff(μ)v ≈ 0."""
    for q, zeta, ctl, tasks, _, _, _ in vehicle_cases:
        M, C, D, _ = dyn.dynamics_terms(aiauv, q, zeta)
        jacobians = [t.jacobian(aiauv, q) for t in tasks]
        dec = decompose(M, jacobians)
        Jbar_dot, _ = ctl.derivatives(q, zeta)
        mu, _ = _mu_delta(M, C, D, dec.Jbar, Jbar_dot)
        def level_inertia(qs):
            return decompose(dyn.mass_matrix(aiauv, qs), [t.jacobian(aiauv, qs) for t in tasks]).Lam

        Lam_dot = fd_along(level_inertia, q, zeta)
        slices = level_slices(dec.offsets)
        for i, si in enumerate(slices):
            S = Lam_dot[si, si] - 2.0 * mu[si, si]
            scale = np.linalg.norm(Lam_dot[si, si]) + 2.0 * np.linalg.norm(mu[si, si])
            assert np.linalg.norm(S + S.T) <= 1e-5 * scale, f"Λ̇_{i + 1} − 2μ_{i + 1}{i + 1} not skew"
            assert np.linalg.norm(Lam_dot[si, si]) > 1e-3 * np.linalg.norm(dec.Lambdas[i])  # not trivial
            for j, sj in enumerate(slices[:i]):
                sym = mu[si, sj] + mu[sj, si].T
                scale = np.linalg.norm(mu[si, sj]) + np.linalg.norm(mu[sj, si])
                assert np.linalg.norm(sym) <= 1e-5 * scale, f"μ_{i + 1}{j + 1} ≠ −μ_{j + 1}{i + 1}ᵀ"
        v = dec.Jbar @ zeta
        off = mu - block_diagonal_part(mu, dec.offsets)
        assert abs(v @ off @ v) <= 1e-5 * np.linalg.norm(off) * (v @ v)


def test_inactive_hierarchy_has_full_rank_at_any_joint_angles(aiauv):
    """§7: [J_c; 0 I_8] is never algorithmically singular: its base block is an adjoint, so |det A| = 1."""
    rng = np.random.default_rng(7)
    camera, joints = CameraTask(), JointTask()
    for _ in range(50):
        q = random_configuration(aiauv, rng, joint_range_rad=np.pi / 2)
        A = np.vstack([camera.jacobian(aiauv, q), joints.jacobian(aiauv, q)])
        assert abs(np.linalg.det(A)) == pytest.approx(1.0, rel=1e-9)
        dec = decompose(dyn.mass_matrix(aiauv, q), [camera.jacobian(aiauv, q), joints.jacobian(aiauv, q)])
        assert dec.sigma_min.min() > 1e-6, dec.sigma_min


# ------------------------------------------------------------------------------------------------------------
# singular hierarchies and bad construction
# ------------------------------------------------------------------------------------------------------------
SINGULAR_HIERARCHIES = {
    "identical levels": ([JointTask(name="a", joints=(0, 1, 2, 3)), JointTask(name="b", joints=(0, 1, 2, 3)),
                          CameraTask()], 2, "b"),
    "joint in two levels": ([CameraTask(), JointTask(name="arm", joints=(0, 1, 2, 3, 4, 5, 6)),
                             JointTask(name="wrist", joints=(3,))], 3, "wrist"),
}


@pytest.mark.parametrize("case", list(SINGULAR_HIERARCHIES))
def test_singular_hierarchy_raises_naming_the_level(aiauv, case):
    tasks, level, name = SINGULAR_HIERARCHIES[case]
    q, zeta = random_state(aiauv, np.random.default_rng(3))
    ctl = HierarchicalComplianceController(aiauv, [Level(t, 1.0, 1.0) for t in tasks])
    with pytest.raises(SingularityError) as info:
        ctl.compute(0.25, q, zeta)
    err = info.value
    assert err.level == level and err.level_name == name
    assert 0.0 <= err.sigma_min < ctl.singular_value_bound
    assert f"'{name}'" in str(err) and f"{err.sigma_min:.3e}" in str(err) and "t = 0.2500 s" in str(err)


@pytest.mark.parametrize("case", list(SINGULAR_HIERARCHIES))
def test_singular_hierarchy_is_reported_on_request(aiauv, case):
    tasks, level, name = SINGULAR_HIERARCHIES[case]
    q, zeta = random_state(aiauv, np.random.default_rng(3))
    levels = [Level(t, 1.0, 1.0) for t in tasks]
    ctl = HierarchicalComplianceController(aiauv, levels, on_singularity="report")
    out = ctl.compute(0.0, q, zeta)
    assert len(out.singular_levels) >= 1
    first = out.singular_levels[0]
    assert out.level_names[first] == name
    assert out.sigma_min[first] < ctl.singular_value_bound
    assert all(out.sigma_min[i] >= ctl.singular_value_bound for i in range(first))


def test_bad_construction_raises_config_error(aiauv):
    with pytest.raises(ConfigError) as info:
        HierarchicalComplianceController(aiauv, [Level(CameraTask()), Level(JointTask().without(0))])
    assert info.value.field == "levels" and "14" in str(info.value)
    with pytest.raises(ConfigError) as info:
        HierarchicalComplianceController(aiauv, [Level(CameraTask(), stiffness=np.ones(5)),
                                                 Level(JointTask())])
    assert info.value.field == "levels[0].stiffness"
    with pytest.raises(ConfigError) as info:
        HierarchicalComplianceController(aiauv, [Level(CameraTask()),
                                                 Level(JointTask(), damping=np.ones((8, 6)))])
    assert info.value.field == "levels[1].damping"
    with pytest.raises(ConfigError) as info:  # not positive semi-definite
        HierarchicalComplianceController(aiauv, [Level(CameraTask()), Level(JointTask(), stiffness=-1.0)])
    assert info.value.field == "levels[1].stiffness"
    with pytest.raises(ConfigError):
        HierarchicalComplianceController(aiauv, [Level(CameraTask()), Level(JointTask())],
                                         on_singularity="ignore")
    with pytest.raises(ConfigError):  # duplicate task names key the same reference
        HierarchicalComplianceController(aiauv, [Level(JointTask(name="j", joints=(0, 1, 2, 3, 4, 5))),
                                                 Level(JointTask(name="j", joints=(6, 7))),
                                                 Level(CameraTask())])

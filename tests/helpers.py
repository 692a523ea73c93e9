"""Helpers shared by several test modules: random states, SE(3) log, finite differences, tolerances, a file size
limit (a disk that refuses writes), the SIGINT disposition of a child that a test interrupts."""

from __future__ import annotations

import math
import signal
from contextlib import contextmanager

import numpy as np

from uvms.dynamics.integrator import integrate_configuration
from uvms.spatial import rotation_log, skew


PACKAGED_VEHICLES = ("aiauv", "bluerov2-heavy-alpha5")
"""The packaged vehicles that the general property tests run on: the snake and the vehicle with an arm."""


def random_quaternion(rng: np.random.Generator) -> np.ndarray:
    """A uniformly distributed unit quaternion [w, x, y, z]."""
    quat = rng.normal(size=4)
    return quat / np.linalg.norm(quat)


def random_configuration(model, rng: np.random.Generator, joint_range_rad: float = 1.0) -> np.ndarray:
    """q = [p, quaternion, θ] with p uniform in ±5 m, a random unit quaternion and θ uniform in ±1 rad."""
    q = np.empty(model.nq)
    q[0:3] = rng.uniform(-5.0, 5.0, 3)
    q[3:7] = random_quaternion(rng)
    q[7:] = rng.uniform(-joint_range_rad, joint_range_rad, model.n_joints)
    return q


def random_state(model, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(q, ζ): random base position and attitude, θ uniform in ±1 rad, ζ ~ N(0, 0.5²) componentwise."""
    q = random_configuration(model, rng)
    zeta = rng.normal(0.0, 0.5, model.nv)
    return q, zeta


def assert_close(actual, expected, rtol: float, atol: float = 1e-12, what: str = "") -> None:
    """‖actual − expected‖ ≤ rtol ‖expected‖ + atol (Frobenius / Euclidean norms)."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    err = float(np.linalg.norm(actual - expected))
    bound = rtol * float(np.linalg.norm(expected)) + atol
    assert err <= bound, f"{what}: ‖a − b‖ = {err:.3e} > {bound:.3e} (‖b‖ = {np.linalg.norm(expected):.3e})"


def central_difference_rounding(n: int, condition: float, speed: float, fd_step: float) -> float:
    """The relative error that rounding alone leaves in a directional central difference (§4a of
    docs/controller.md), for comparing two implementations of it whose rounding differs (numba loops against
    LAPACK, or one BLAS kernel against another): each of the two evaluations carries a forward error of at most
    about n ε κ relative (a backward-stable factorization of an n × n problem of condition κ), and the quotient
    divides their difference by 2h, h = ``fd_step``/‖ζ‖ (``speed`` = ‖ζ‖): 2 n ε κ ‖ζ‖ / ``fd_step``.

    The truncation error (of order h²) is the same in both and cancels; a larger ``fd_step`` makes the bound
    tighter, which is how a test keeps it small enough to tell a real difference from rounding."""
    return 2.0 * n * float(np.finfo(float).eps) * condition * speed / fd_step


def se3_log(T: np.ndarray) -> np.ndarray:
    """Twist ξ = (ρ, φ) (linear first) with exp(ξ^) = T, for a 4×4 homogeneous transform."""
    phi = np.asarray(rotation_log(np.ascontiguousarray(T[:3, :3])))
    angle = float(np.linalg.norm(phi))
    S = skew(phi)
    # (1 − (θ/2) cot(θ/2)) / θ²; written with tan(θ/2), since 1 − cos θ loses digits at small angles
    if angle < 1e-3:
        coef = 1.0 / 12.0 + angle**2 / 720.0
    else:
        half = 0.5 * angle
        coef = (1.0 - half / math.tan(half)) / angle**2
    V_inv = np.eye(3) - 0.5 * S + coef * S @ S
    return np.concatenate([V_inv @ T[:3, 3], phi])


def fd_body_twist(pose_of_q, q: np.ndarray, zeta: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """Body twist of a frame from central differences of its pose along q ⊕ tζ:
    log(T(−h)⁻¹ T(h)) / (2h). ``pose_of_q(q)`` returns the 4×4 world pose of the frame."""
    T_minus = pose_of_q(integrate_configuration(q, -h * zeta))
    T_plus = pose_of_q(integrate_configuration(q, h * zeta))
    return se3_log(np.linalg.solve(T_minus, T_plus)) / (2.0 * h)


def fd_along(fun, q: np.ndarray, zeta: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """Central difference of ``fun(q)`` along the curve q ⊕ tζ at t = 0: (f(q ⊕ hζ) − f(q ⊕ −hζ)) / 2h."""
    return (fun(integrate_configuration(q, h * zeta)) - fun(integrate_configuration(q, -h * zeta))) / (
        2.0 * h
    )


def base_rotation(q: np.ndarray) -> np.ndarray:
    """R_world_base of q's quaternion [w, x, y, z] (written out here, independent of uvms.spatial)."""
    w, x, y, z = np.asarray(q[3:7]) / np.linalg.norm(q[3:7])
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def nonsingular_dropped_joint(model, q, tasks_above, joint_task, bound: float = 1e-3) -> int:
    """The joint k whose removal from ``joint_task`` makes the hierarchy [*tasks_above; joint_task − k] the
    best conditioned at q (largest min_i σ_min(L_ii), docs/controller.md §7 "dropped joint"); asserts that it beats
    ``bound``."""
    from uvms import dynamics
    from uvms.control.hierarchy import decompose

    M = dynamics.mass_matrix(model, q)
    above = [t.jacobian(model, q) for t in tasks_above]
    sigma = [
        decompose(M, above + [joint_task.without(k).jacobian(model, q)]).sigma_min.min()
        for k in joint_task.joints
    ]
    best = int(np.argmax(sigma))
    assert sigma[best] > bound, (
        f"every dropped joint leaves a singular hierarchy: σ_min = {np.round(sigma, 5)}"
    )
    return joint_task.joints[best]


def _task_accelerations(model, tasks, q, zeta, zeta_dot):
    return np.concatenate([t.jacobian(model, q) @ zeta_dot + t.jdot_zeta(model, q, zeta) for t in tasks])


def assert_hierarchy_properties(model, ctl, q, zeta, tau, rng):
    """J̄ (QR) = J̄ (projectors), J̄⁻ᵀMJ̄⁻¹ = blkdiag(Λ_i), and a force J̄_jᵀδF moves no level above j (the
    hierarchy of a HierarchicalComplianceController ``ctl`` at (q, ζ) under its torque τ)."""
    from uvms import dynamics as dyn
    from uvms.control import decompose, textbook_extended_jacobian

    tasks = [lv.task for lv in ctl.levels]
    M = dyn.mass_matrix(model, q)
    jacobians = [t.jacobian(model, q) for t in tasks]
    dec = decompose(M, jacobians)
    o = dec.offsets
    slices = [slice(o[i], o[i + 1]) for i in range(len(o) - 1)]
    Jbar_ref, lambdas_ref, _ = textbook_extended_jacobian(M, jacobians)
    assert_close(dec.Jbar, Jbar_ref, 1e-9, what=f"{ctl.level_names}: J̄ by QR vs projectors")
    Jinv = np.linalg.inv(dec.Jbar)
    Mbar = Jinv.T @ M @ Jinv
    off = Mbar.copy()
    for s in slices:
        off[s, s] = 0.0
    assert np.linalg.norm(off) <= 1e-9 * np.linalg.norm(Mbar), f"{ctl.level_names}: J̄⁻ᵀMJ̄⁻¹ not block diagonal"
    for i, s in enumerate(slices):
        assert_close(Mbar[s, s], lambdas_ref[i], 1e-8, what=f"Λ_{i + 1}")
    xdd = _task_accelerations(model, tasks, q, zeta, dyn.forward_dynamics(model, q, zeta, tau))
    scale = np.linalg.norm(xdd) + 1.0
    for j, sj in enumerate(slices):
        u = rng.normal(size=tasks[j].dim)
        u /= np.linalg.norm(u)
        zdd = dyn.forward_dynamics(model, q, zeta, tau + dec.Jbar[sj].T @ (dec.Lambdas[j] @ u))
        change = _task_accelerations(model, tasks, q, zeta, zdd) - xdd
        for i in range(j):
            assert np.linalg.norm(change[slices[i]]) <= 1e-9 * scale, (
                f"{ctl.level_names}: a force on level {j + 1} ({ctl.level_names[j]}) changed level {i + 1} "
                f"({ctl.level_names[i]}) by {np.linalg.norm(change[slices[i]]):.2e}")
        assert_close(change[sj], u, 1e-7, what=f"level {j + 1} response")



@contextmanager
def file_size_limit(limit_bytes: int):
    """Within the block, no file of this process may grow past ``limit_bytes``: the kernel refuses the write with
    EFBIG ("File too large"), as a full disk refuses it with ENOSPC (Python ignores the SIGXFSZ that comes with
    it). The soft RLIMIT_FSIZE is set, and restored after (POSIX only: imported here, so that the other helpers
    load everywhere)."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


def interruptible_child(then=None):
    """A ``preexec_fn`` for a child process that a test sends SIGINT (Ctrl-C): the child starts with the default
    disposition of SIGINT, as under a terminal, and then runs ``then`` (another ``preexec_fn``) if given.

    A non-interactive shell starts a background job (``nohup pytest … &``, a CI runner, a batch job) with SIGINT
    ignored, and children inherit an ignored signal across ``exec``; Python then installs no ``KeyboardInterrupt``
    handler, and the test's Ctrl-C would never arrive. The test sets the disposition it needs in the process it
    signals, whatever the disposition of the test run itself."""

    def preexec():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if then is not None:
            then()

    return preexec

"""Baseline 1: kinematic set-based task-priority control (TPIK) with a computed-torque velocity loop.

The kinematic layer is the singularity-robust multiple task-priority inverse kinematics of Chiaverini (1997) and
Antonelli (2009), with set-based tasks after Moe, Antonelli, Teel, Pettersen and Schrimpf (2016):

    ζ_ref = Σ_i N_{i−1} J_i^# (ẋ_i^d − G_i x̃_i),   x̃ = x − x^d (docs/controller.md §3's sign; hence the minus)

with N_{i−1} the orthogonal projector onto the null space of the stacked higher-priority Jacobians and
J_i^# = J_iᵀ(J_iJ_iᵀ + λ_i²I)⁻¹ a damped pseudo-inverse whose damping grows only within ε of a singularity
(so the top level tracks its velocity exactly elsewhere, and a lower level moves only in the higher levels' null
space). ζ_ref goes to the low-level velocity controller that real UVMS run: computed torque on the controller's
model plus PD on ζ,

    τ = M(ζ̇_ref + K_v(ζ_ref − ζ)) + (C + D)ζ + g.

A set task enters the top of the hierarchy (regulated to its bound, ẋ^d = 0) when the candidate solution
without it would leave the extended tangent cone **at velocity level**: the activation policies of
:mod:`uvms.control.activation` get σ̇ = J_σζ_ref of the candidate mode and no acceleration term
(:class:`SetBasedTPIK`). The joint task gives up a joint per active set task as in the compliance controller, so
all three controllers run the same tasks (docs/controller.md §10.1; the gain mapping is :mod:`uvms.control.gains`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from uvms import dynamics
from uvms.control.baseline_kernels import BaselineKind, register_baseline, tpik_step_kernel
from uvms.control.compiled import model_terms, step_output_size
from uvms.control.controller import ControlOutput, HierarchicalComplianceController, Level, gain_matrix
from uvms.control.decision import reduced
from uvms.control.setbased import SetBasedController
from uvms.control.tasks.base import Task, TaskReference
from uvms.dynamics.integrator import integrate_configuration
from uvms.errors import ConfigError
from uvms.model.vehicle import VehicleModel
from uvms.records import record
from uvms.spatial import FALSE

TPIKParams = record("TPIKParams", "G K_v eps lam2_max", """TPIK's parameters, its kind's record for the compiled
loop: the block-diagonal CLIK gain G [1/s] and the velocity loop's K_v [1/s] (nv × nv), ε and λ²_max of the
damped pseudo-inverse.""")


def _tpik_step(model, terms, program, refs, tpik, q, zeta, out):
    tpik_step_kernel(model, terms, program, refs, tpik, q, zeta, out)


def _tpik_mode(tpik, sets, choice, S):
    """The CLIK gains of a mode: the set tasks' on top, the regular rows' through S."""
    k = choice.k
    nv = tpik.G.shape[0]
    G = np.zeros((nv, nv))
    G_r = reduced(S, tpik.G)
    for s in range(k):
        G[s, s] = sets.tpik_gains[choice.tasks[s]]
    for a in range(nv - k):
        for b in range(nv - k):
            G[k + a, k + b] = G_r[a, b]
    return TPIKParams(G, tpik.K_v, tpik.eps, tpik.lam2_max)


def _tpik_cone(tpik, row, sd, sdd, step, nv):
    """The activation test at velocity level: σ̇ = J_σ ζ_ref of the candidate mode (its F slot), no σ̈."""
    s = 0.0
    for c in range(nv):
        s += row[c] * step[nv + c]
    return s, 0.0


register_baseline(TPIKParams, BaselineKind(_tpik_step, _tpik_mode, _tpik_cone, dynamics=False))


@dataclass(eq=False)
class TPIKLevel:
    """One priority level of TPIK: a task and its closed-loop (CLIK) gain G_i [1/s]."""

    task: Task
    gain: object = 1.0  # G_i: scalar, vector or m × m [1/s]

    @property
    def name(self) -> str:
        return self.task.name


@dataclass(slots=True)
class TPIKOutput(ControlOutput):
    """τ and the kinematic layer of one TPIK step. ``forces`` are zero (no task forces at kinematic level);
    ``nullspace_velocity_error`` is the velocity loop's error ζ − ζ_ref."""

    zeta_ref: np.ndarray | None = None  # ζ_ref of the kinematic layer
    zeta_ref_dot: np.ndarray | None = None  # its derivative along the motion


def velocity_gain_matrix(value, nv: int) -> np.ndarray:
    """K_v [1/s] given as a scalar (× I), a vector (diagonal) or an nv × nv matrix."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return float(a) * np.eye(nv)
    if a.shape == (nv,):
        return np.diag(a)
    if a.shape == (nv, nv):
        return a.copy()
    raise ConfigError("velocity_gain", f"shape {a.shape}", f"a scalar, a vector of {nv} or a {nv}x{nv} matrix")


class HierarchyPlumbing:
    """What the engine and the set-based layer ask of a hierarchy (level names, offsets, the compiled task program,
    the reference rows), answered by ``_plumbing``: the compliance controller of the same tasks, which a baseline
    keeps for them."""

    @property
    def level_names(self) -> tuple[str, ...]:
        return self._plumbing.level_names

    @property
    def offsets(self) -> np.ndarray:
        return self._plumbing.offsets

    @property
    def compiled(self) -> bool:
        return self._plumbing.compiled

    def reference_rows(self, name: str) -> tuple[int, int]:
        return self._plumbing.reference_rows(name)

    def reference_arrays(self, references):
        return self._plumbing.reference_arrays(references)

    @property
    def kernel_program(self) -> tuple:
        """The task program with K and D (:attr:`HierarchicalComplianceController.kernel_program`; TPIK leaves
        K and D unused)."""
        return self._plumbing.kernel_program


@dataclass(eq=False)
class TaskPriorityIK(HierarchyPlumbing):
    """TPIK of one hierarchy (module docstring) on its own model.

    ``levels`` in priority order; their dimensions add up to nv, as for the compliance controller (the same
    tasks; the kinematic layer itself would not need it). ``velocity_gain`` is K_v [1/s];
    ``singular_region`` is ε (the σ_min(J_i) below which the damping grows, in the units of J) and
    ``max_damping`` λ_max. ``fd_step`` is h‖ζ‖ of the derivative of the kinematic layer along the motion.
    The step runs in one kernel when every task has a compiled form (:mod:`uvms.control.baseline_kernels`);
    otherwise, or with ``use_compiled=False``, in numpy (the same formulas). It never raises on a singularity
    (the damping copes); ``sigma_min`` reports σ_min(J_i N_{i−1}) per level.
    """

    model: VehicleModel
    levels: Sequence[TPIKLevel]
    velocity_gain: object = 5.0  # K_v [1/s]
    singular_region: float = 0.01  # ε
    max_damping: float = 0.05  # λ_max
    fd_step: float = 1e-6
    singular_value_bound: float = 1e-6  # (reported levels only: TPIK does not stop at a singularity)
    use_compiled: bool = True

    def __post_init__(self):
        self.levels = tuple(self.levels)
        if not (self.singular_region > 0.0 and self.max_damping > 0.0):
            raise ConfigError("tpik", f"singular_region = {self.singular_region}, max_damping = "
                              f"{self.max_damping}", "both > 0")
        # the task program and references of a compliance hierarchy of the same tasks (its gains unused)
        self._plumbing = HierarchicalComplianceController(
            self.model, [Level(lv.task, 0.0, 0.0) for lv in self.levels], on_singularity="report",
            use_compiled=self.use_compiled)
        n = self.model.nv
        self._G = np.zeros((n, n))
        for i, lv in enumerate(self.levels):
            a, b = self._plumbing.reference_rows(lv.name)
            self._G[a:b, a:b] = gain_matrix(lv.gain, lv.task.dim, f"levels[{i}].gain")
        self._K_v = velocity_gain_matrix(self.velocity_gain, n)
        self._scalars = np.array([float(self.singular_region), float(self.max_damping) ** 2])

    @property
    def baseline(self) -> TPIKParams:
        """Its :data:`TPIKParams` for the compiled step."""
        return TPIKParams(self._G.copy(), self._K_v.copy(), float(self._scalars[0]), float(self._scalars[1]))

    @property
    def gain(self) -> np.ndarray:
        """blkdiag(G_i) [1/s]."""
        return self._G.copy()

    @property
    def velocity_gain_matrix(self) -> np.ndarray:
        return self._K_v.copy()

    def stacked_jacobian(self, q) -> np.ndarray:
        return self._plumbing.stacked_jacobian(q)

    # --- one step -------------------------------------------------------------------------------------------------
    def compute(self, t: float, q, zeta, references: Mapping[str, TaskReference] | None = None) -> TPIKOutput:
        q = np.ascontiguousarray(q, dtype=float)
        zeta = np.ascontiguousarray(zeta, dtype=float)
        n, r = self.model.nv, len(self.levels)
        if self.compiled:
            out = np.empty(step_output_size(n, r))
            arrays = self.model.arrays
            tpik_step_kernel(arrays, model_terms(arrays, q, zeta, FALSE), self._plumbing.kernel_program,
                             self._plumbing.reference_arrays(references), self.baseline, q, zeta, out)
            tau, x_err, xd_err = out[0:n], out[2 * n:3 * n], out[3 * n:4 * n]
            zeta_ref, zeta_ref_dot, sigma = out[n:2 * n], out[4 * n:5 * n], out[5 * n:5 * n + r]
        else:
            tau, zeta_ref, zeta_ref_dot, x_err, xd_err, sigma = self._compute_numpy(q, zeta, references)
        return TPIKOutput(tau, self.level_names, self.offsets, x_err, xd_err, zeta - zeta_ref, np.zeros(n), sigma,
                          (), zeta_ref=zeta_ref, zeta_ref_dot=zeta_ref_dot)

    def kinematic_layer(self, A, rhs) -> np.ndarray:
        """ζ = Σ_i N_{i−1} J_i^# r_i in numpy (pseudo-inverses by SVD): the reference of the kernel's."""
        return srmtp_numpy(A, self.offsets, rhs, self._scalars[0], self._scalars[1])

    def _compute_numpy(self, q, zeta, references):
        M, C, D, g = dynamics.dynamics_terms(self.model, q, zeta)
        A = self.stacked_jacobian(q)
        xd, xdd, x_err = stacked_references(self.model, self.levels, self.offsets, q, references)
        xd_err = A @ zeta - xd
        held = np.zeros(len(xd))  # ẋ̃ of the levels with a position reference (x̃ ≡ 0 on the others)
        for i, lv in enumerate(self.levels):
            ref = (references or {}).get(lv.name)
            if ref is not None and ref.position is not None:
                held[self.offsets[i]:self.offsets[i + 1]] = xd_err[self.offsets[i]:self.offsets[i + 1]]
        ref, ref_dot = xd - self._G @ x_err, xdd - self._G @ held
        zeta_ref = self.kinematic_layer(A, ref)
        zeta_ref_dot = self.kinematic_layer(A, ref_dot)
        speed = float(np.linalg.norm(zeta))
        if speed > 0.0:
            h = self.fd_step / speed
            plus = self.kinematic_layer(self.stacked_jacobian(integrate_configuration(q, h * zeta)), ref)
            minus = self.kinematic_layer(self.stacked_jacobian(integrate_configuration(q, -h * zeta)), ref)
            zeta_ref_dot = zeta_ref_dot + (plus - minus) / (2.0 * h)
        tau = M @ (zeta_ref_dot + self._K_v @ (zeta_ref - zeta)) + (C + D) @ zeta + g
        sigma = np.array([_projected_sigma(A, self.offsets, i) for i in range(len(self.levels))])
        return tau, zeta_ref, zeta_ref_dot, x_err, xd_err, sigma


def stacked_references(model: VehicleModel, levels, offsets, q, references) -> tuple:
    """(ẋ^d, ẍ^d, x̃) stacked over ``levels`` (rows by ``offsets``), x̃ from each task's ``error``."""
    n = model.nv
    xd, xdd, x_err = np.zeros(n), np.zeros(n), np.zeros(n)
    for i, lv in enumerate(levels):
        ref = (references or {}).get(lv.name)
        if ref is None:
            continue
        a, b = offsets[i], offsets[i + 1]
        if ref.velocity is not None:
            xd[a:b] = ref.velocity
        if ref.acceleration is not None:
            xdd[a:b] = ref.acceleration
        if ref.position is not None:
            x_err[a:b] = lv.task.error(model, q, ref)
    return xd, xdd, x_err


def srmtp_numpy(A, offsets, rhs, eps, lam2_max) -> np.ndarray:
    """ζ = Σ_i N_{i−1} J_i^# r_i with numpy: N_{i−1} = I − pinv(J^aug_{i−1}) J^aug_{i−1} and the variably damped
    J_i^# = J_iᵀ(J_iJ_iᵀ + λ_i²I)⁻¹ (λ_i² = λ²_max(1 − (σ_i/ε)²) below ε)."""
    n = A.shape[1]
    zeta = np.zeros(n)
    for i in range(len(offsets) - 1):
        a, b = offsets[i], offsets[i + 1]
        J = A[a:b]
        sig = np.linalg.svd(J, compute_uv=False).min()
        lam2 = lam2_max * (1.0 - (sig / eps) ** 2) if sig < eps else 0.0
        z = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(b - a), rhs[a:b])
        if a > 0:
            above = A[:a]
            z = z - np.linalg.pinv(above, rcond=1e-10) @ (above @ z)
        zeta += z
    return zeta


def _projected_sigma(A, offsets, i) -> float:
    a, b = offsets[i], offsets[i + 1]
    J = A[a:b]
    if a > 0:
        above = A[:a]
        J = J - (J @ np.linalg.pinv(above, rcond=1e-10)) @ above
    return float(np.linalg.svd(J, compute_uv=False).min())


@dataclass(eq=False)
class SetBasedTPIK(SetBasedController):
    """TPIK with set-based tasks (module docstring) and the joint swap of the compliance controller.

    ``levels`` are :class:`TPIKLevel`; ``set_tasks`` are :class:`~uvms.control.setbased.SetBasedTask` (their
    stiffness and damping unused) with the CLIK gains ``set_task_gains`` [1/s] (one per set task; default 1).
    The activation test of every inactive set task is the policy's, on σ̇_pri = J_σζ_ref of the candidate mode
    and σ̈_pri = 0 (the velocity-level tangent cone); what is logged as σ̈_pri is the acceleration that the
    inactive mode's torque gives σ on the controller's model, as for the compliance controller.
    """

    velocity_gain: object = 5.0
    set_task_gains: Sequence[float] = ()
    singular_region: float = 0.01
    max_damping: float = 0.05

    def __post_init__(self):
        super().__post_init__()
        self.set_task_gains = self._gains()

    def _gains(self) -> tuple[float, ...]:
        gains = tuple(float(g) for g in self.set_task_gains) or (1.0,) * len(self.set_tasks)
        if len(gains) != len(self.set_tasks):
            raise ConfigError("set_task_gains", f"{len(gains)} gains for {len(self.set_tasks)} set tasks",
                              "one gain per set task")
        return gains

    def _set_gains(self):
        stiffness, damping, _, inertias = super()._set_gains()
        return stiffness, damping, np.array(self._gains(), dtype=float).reshape(-1), inertias

    def _baseline(self):
        return self._hierarchy(self.levels).baseline

    def _set_level(self, i: int) -> TPIKLevel:
        return TPIKLevel(self.set_tasks[i].task, self.set_task_gains[i])

    @staticmethod
    def _reduced_level(level: TPIKLevel, task, reduce) -> TPIKLevel:
        return TPIKLevel(task, reduce(level.gain))

    def _hierarchy(self, levels) -> TaskPriorityIK:
        return TaskPriorityIK(self.model, levels, velocity_gain=self.velocity_gain,
                              singular_region=self.singular_region, max_damping=self.max_damping,
                              fd_step=self.fd_step, singular_value_bound=self.singular_value_bound)


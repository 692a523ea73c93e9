"""Baseline 2: the operational space formulation (OSF), hierarchical, with dynamically consistent projections.

Khatib's operational space formulation (1987) in its hierarchical, dynamically consistent form (Nakanishi et al.
2008; Dietrich, Ott and Albu-Schäffer 2015), on the same extended Jacobians J̄ and level inertias Λ_i as the
compliance controller (docs/controller.md §2). Each level's inertia is **shaped** to a desired Λ_d,i:

    τ = g + (C + D)ζ + J̄ᵀF,   F_i = Λ_i(v̇_i^d − (J̄̇ζ)_i) − Λ_iΛ_d,i⁻¹(D_iẋ̃_i + K_ix̃_i)

with v̇^d = Tẍ^d + Ṫẋ^d (as in the compliance law). With the model exact, the levels decouple and

    Λ_d,i(v̇_i − v̇_i^d) + D_iẋ̃_i + K_ix̃_i = Λ_d,iΛ_i⁻¹F_i^ext,   F_i^ext = (J̄_i^{M+})ᵀτ_ext

(at level 1, v = ẋ and the left side is Λ_d,1ẍ̃_1 + D_1ẋ̃_1 + K_1x̃_1): the desired inertia-shaped dynamics when
τ_ext = 0, but an external force enters scaled by Λ_dΛ⁻¹ instead of as itself, unless it is measured and
compensated. No force is measured here (τ_ext assumed 0): that is the paper's argument for keeping the natural
inertia, which the compliance controller does (its F_i has no Λ_iΛ_d,i⁻¹ and keeps the natural μ_ii + δ_ii).

Set-based tasks use the compliance controller's layer unchanged (:class:`SetBasedOSF`): Algorithm 1 on the
acceleration prior of the OSF's own torque, and the joint swap (docs/controller.md §10.2).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from uvms import dynamics
from uvms.control.baseline_kernels import BaselineKind, osf_step_kernel, register_baseline
from uvms.control.compiled import model_terms, step_output_size
from uvms.control.controller import ControlOutput, HierarchicalComplianceController, Level, gain_matrix
from uvms.control.decision import reduced
from uvms.control.hierarchy import decompose_kernel
from uvms.control.setbased import SetBasedController
from uvms.control.tasks.base import TaskReference
from uvms.control.tpik import HierarchyPlumbing, stacked_references
from uvms.errors import ConfigError
from uvms.linalg import cholesky_lower, cholesky_solve
from uvms.model.vehicle import VehicleModel
from uvms.records import record
from uvms.spatial import TRUE

OSFParams = record("OSFParams", "Lam_d Lam_d_inv natural", """The OSF's parameters, its kind's record for the
compiled loop: blkdiag(Λ_d,i) and its inverse (nv × nv), and whether the desired inertia is the natural one (then
both are unused).""")


def _osf_step(model, terms, program, refs, osf, q, zeta, out):
    osf_step_kernel(model, terms, program, refs, osf, q, zeta, out)


def _osf_mode(osf, sets, choice, S):
    """The desired inertias of a mode: the set tasks' on top, the regular rows' through S, each block inverted
    (the rows of one level couple only among themselves)."""
    if osf.natural:
        return osf
    k = choice.k
    nv = osf.Lam_d.shape[0]
    inv = np.zeros((nv, nv))
    for s in range(k):
        inv[s, s] = 1.0 / sets.inertias[choice.tasks[s]]
    Lam_r = reduced(S, osf.Lam_d)
    n = nv - k
    start = 0
    while start < n:
        end = start + 1
        while end < n:
            coupled = False
            for a in range(start, end):
                coupled = coupled or Lam_r[a, end] != 0.0
            if not coupled:
                break
            end += 1
        m = end - start
        block = np.empty((m, m))
        for a in range(m):
            for b in range(m):
                block[a, b] = Lam_r[start + a, start + b]
        L = cholesky_lower(block)
        for c in range(m):
            e = np.zeros(m)
            e[c] = 1.0
            col = cholesky_solve(L, e)
            for a in range(m):
                inv[k + start + a, k + start + c] = col[a]
        start = end
    return OSFParams(osf.Lam_d, inv, osf.natural)


register_baseline(OSFParams, BaselineKind(_osf_step, _osf_mode))


@dataclass(eq=False)
class OSFLevel(Level):
    """A level of the OSF: the task, its K_i and D_i (as :class:`~uvms.control.Level`) and the desired inertia
    Λ_d,i (scalar, vector or m × m, symmetric positive definite; None: the natural Λ_i, no shaping)."""

    inertia: object = None  # Λ_d,i [kg, kg m², ...]


@dataclass(eq=False)
class OperationalSpaceController(HierarchyPlumbing):
    """The hierarchical OSF of one hierarchy (module docstring) on its own model.

    ``levels`` are :class:`OSFLevel` in priority order, their dimensions adding up to nv; either every level
    has a desired inertia or none has (the natural inertias). The rest is as for
    :class:`~uvms.control.HierarchicalComplianceController` (the same numerics of docs/controller.md §2, singularity check and J̄̇);
    the step runs in one kernel when every task has a compiled form.
    """

    model: VehicleModel
    levels: tuple
    singular_value_bound: float = 1e-6
    on_singularity: str = "raise"
    fd_step: float = 1e-6
    jbar_dot: str = "exact"
    use_compiled: bool = True

    def __post_init__(self):
        self.levels = tuple(self.levels)
        self._plumbing = HierarchicalComplianceController(
            self.model, [Level(lv.task, lv.stiffness, lv.damping) for lv in self.levels],
            singular_value_bound=self.singular_value_bound, on_singularity=self.on_singularity,
            fd_step=self.fd_step, jbar_dot=self.jbar_dot, use_compiled=self.use_compiled)
        shaped = [lv.inertia is not None for lv in self.levels]
        if any(shaped) and not all(shaped):
            raise ConfigError("levels", "some levels have a desired inertia and some not",
                              "a desired inertia for every level, or for none (the natural inertias)")
        n = self.model.nv
        self._natural = not any(shaped)
        self._Lam_d = np.zeros((n, n))
        self._Lam_d_inv = np.zeros((n, n))
        for i, lv in enumerate(self.levels):
            if lv.inertia is None:
                continue
            a, b = self._plumbing.reference_rows(lv.name)
            Lam_d = gain_matrix(lv.inertia, lv.task.dim, f"levels[{i}].inertia")
            if np.linalg.eigvalsh(Lam_d).min() <= 0.0:
                raise ConfigError(f"levels[{i}].inertia", "not positive definite", "a desired inertia > 0")
            self._Lam_d[a:b, a:b] = Lam_d
            self._Lam_d_inv[a:b, a:b] = np.linalg.inv(Lam_d)

    # --- what the engine and the set-based layer ask of a hierarchy (the rest: HierarchyPlumbing) ------------------
    @property
    def jbar_dot_method(self) -> str:
        return self._plumbing.jbar_dot_method

    @property
    def baseline(self) -> OSFParams:
        """Its :data:`OSFParams` for the compiled step."""
        return OSFParams(self._Lam_d.copy(), self._Lam_d_inv.copy(), bool(self._natural))

    @property
    def desired_inertia_inverse(self) -> np.ndarray | None:
        """blkdiag(Λ_d,i)⁻¹ (None: the natural inertias)."""
        return None if self._natural else self._Lam_d_inv.copy()

    def stacked_jacobian(self, q) -> np.ndarray:
        return self._plumbing.stacked_jacobian(q)

    def derivatives(self, q, zeta, method: str | None = None):
        return self._plumbing.derivatives(q, zeta, method)

    # --- one step -------------------------------------------------------------------------------------------------
    def compute(self, t: float, q, zeta, references: Mapping[str, TaskReference] | None = None) -> ControlOutput:
        q = np.ascontiguousarray(q, dtype=float)
        zeta = np.ascontiguousarray(zeta, dtype=float)
        n, r = self.model.nv, len(self.levels)
        if not self.compiled:
            return self._compute_numpy(t, q, zeta, references)
        out = np.empty(step_output_size(n, r))
        arrays = self.model.arrays
        osf_step_kernel(arrays, model_terms(arrays, q, zeta, TRUE), self._plumbing.kernel_program,
                        self._plumbing.reference_arrays(references), self.baseline, q, zeta, out)
        sigma = out[5 * n:5 * n + r]
        singular = () if out[5 * n + r] < 0.0 else self._plumbing._singular_levels(sigma, t)
        return ControlOutput(out[0:n], self.level_names, self.offsets, out[2 * n:3 * n], out[3 * n:4 * n],
                             out[4 * n:5 * n], out[n:2 * n], sigma, singular)

    def _compute_numpy(self, t, q, zeta, references) -> ControlOutput:
        M, C, D, g = dynamics.dynamics_terms(self.model, q, zeta)
        A = self.stacked_jacobian(q)
        Jbar, Lam, _, T, A_inv, sigma = decompose_kernel(M, A, self.offsets)
        singular = self._plumbing._singular_levels(sigma, t)
        Jbar_dot, A_dot = self.derivatives(q, zeta)
        xd, xdd, x_err = stacked_references(self.model, self.levels, self.offsets, q, references)
        K, D_K = self._gains()
        tau, F, xd_err, v_err = osf_torque(C + D, g, zeta, A, A_dot, Jbar, Jbar_dot, Lam, T, A_inv, xd, xdd, x_err,
                                           K, D_K, None if self._natural else self._Lam_d_inv)
        return ControlOutput(tau, self.level_names, self.offsets, x_err, xd_err, v_err, F, sigma, singular)

    def _gains(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.model.nv
        K, D = np.zeros((n, n)), np.zeros((n, n))
        for i, lv in enumerate(self.levels):
            a, b = self.offsets[i], self.offsets[i + 1]
            K[a:b, a:b] = gain_matrix(lv.stiffness, lv.task.dim, f"levels[{i}].stiffness")
            D[a:b, a:b] = gain_matrix(lv.damping, lv.task.dim, f"levels[{i}].damping")
        return K, D


def osf_torque(CD, g, zeta, A, A_dot, Jbar, Jbar_dot, Lam, T, A_inv, xd_des, xdd_des, x_err, K, D_K,
               Lam_d_inv=None):
    """τ of the OSF from matrices (numpy; the reference of the kernel): with ẋ̃ = Aζ − ẋ^d, ṽ = Tẋ̃,
    ζ^d = A⁻¹ẋ^d and v̇^d − J̄̇ζ = T(ẍ^d − Ȧζ^d) + J̄̇(ζ^d − ζ),
    F = Λ(v̇^d − J̄̇ζ) − ΛΛ_d⁻¹(D_Kẋ̃ + Kx̃) (Λ_d⁻¹ None: ΛΛ_d⁻¹ = I) and τ = g + (C + D)ζ + J̄ᵀF.
    Returns (τ, F, ẋ̃, ṽ)."""
    xd_err = A @ zeta - xd_des
    zeta_des = A_inv @ xd_des
    acc = T @ (xdd_des - A_dot @ zeta_des) + Jbar_dot @ (zeta_des - zeta)
    feedback = D_K @ xd_err + K @ x_err
    if Lam_d_inv is not None:
        feedback = Lam @ (Lam_d_inv @ feedback)
    F = Lam @ acc - feedback
    return g + CD @ zeta + Jbar.T @ F, F, xd_err, T @ xd_err


@dataclass(eq=False)
class SetBasedOSF(SetBasedController):
    """The OSF with the set-based layer of the compliance controller: Algorithm 1 (or a robust policy) on the
    acceleration prior of the OSF's own torque, the joint swap, blending. ``levels`` are :class:`OSFLevel`;
    ``set_task_inertias`` give Λ_d of each set task while it is active (one per set task, or empty when the
    levels have no desired inertia)."""

    set_task_inertias: tuple = ()

    def __post_init__(self):
        super().__post_init__()
        self.set_task_inertias = self._inertias()

    def _inertias(self) -> tuple:
        inertias = tuple(self.set_task_inertias) or (None,) * len(self.set_tasks)
        if len(inertias) != len(self.set_tasks):
            raise ConfigError("set_task_inertias", f"{len(inertias)} inertias for {len(self.set_tasks)} set tasks",
                              "one per set task")
        shaped = any(lv.inertia is not None for lv in self.levels)
        if shaped and any(x is None for x in inertias):
            raise ConfigError("set_task_inertias", "the levels have desired inertias and some set tasks not",
                              "a desired inertia for every set task, or none anywhere (the natural inertias)")
        return inertias

    def _set_gains(self):
        stiffness, damping, gains, _ = super()._set_gains()
        return stiffness, damping, gains, np.array([math.nan if x is None else float(x) for x in self._inertias()],
                                                   dtype=float).reshape(-1)

    def _baseline(self):
        return self._hierarchy(self.levels).baseline

    def _set_level(self, i: int) -> OSFLevel:
        st = self.set_tasks[i]
        return OSFLevel(st.task, st.stiffness, st.damping, self.set_task_inertias[i])

    @staticmethod
    def _reduced_level(level: OSFLevel, task, reduce) -> OSFLevel:
        inertia = None if level.inertia is None else reduce(level.inertia)
        return OSFLevel(task, reduce(level.stiffness), reduce(level.damping), inertia)

    def _hierarchy(self, levels) -> OperationalSpaceController:
        return OperationalSpaceController(
            self.model, levels, singular_value_bound=self.singular_value_bound, on_singularity=self.on_singularity,
            fd_step=self.fd_step, jbar_dot=self.jbar_dot)

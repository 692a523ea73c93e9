"""The hierarchical compliance controller (the paper's Section III, docs/controller.md §2–5).

Strict, dynamically consistent task priority at torque level: every level i is inertially decoupled with its
natural inertia Λ_i and shaped damping D_i and stiffness K_i, and no level's force changes the acceleration of a
higher level. One step is docs/controller.md §5: kinematics, model terms, the §2 decomposition, J̄̇ and Ȧ (exactly, through the
factorizations, or by the directional central difference of §4a), then the compact torque law (§3).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from uvms import dynamics
from uvms.control.compiled import (
    controller_step_kernel,
    current_bias,
    exact_derivatives_kernel,
    model_terms,
    momentum_terms_into,
    step_output_size,
)
from uvms.control.hierarchy import (
    Decomposition,
    LawTargets,
    LawTerms,
    compact_torque_kernel,
    decompose_kernel,
    extended_jacobian_kernel,
)
from uvms.control.observer import DisturbanceObserver
from uvms.control.program import (
    FRAME,
    HAS,
    HULL,
    PROJECTED,
    References,
    TaskProgram,
    encode_tasks,
    level_offsets,
)
from uvms.control.tasks.base import Task, TaskReference
from uvms.dynamics.integrator import integrate_configuration
from uvms.errors import ConfigError, SingularityError
from uvms.model.vehicle import VehicleModel
from uvms.spatial import TRUE


def gain_matrix(value, dim: int, field_name: str) -> np.ndarray:
    """A gain given as a scalar (× I), a vector (diagonal) or a full m × m matrix; must be symmetric PSD."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        G = float(a) * np.eye(dim)
    elif a.shape == (dim,):
        G = np.diag(a)
    elif a.shape == (dim, dim):
        G = a.copy()
    else:
        raise ConfigError(field_name, f"shape {a.shape} does not fit a level of dimension {dim}",
                          f"a scalar, a vector of {dim}, or a {dim}x{dim} matrix")
    if not np.allclose(G, G.T) or np.linalg.eigvalsh(0.5 * (G + G.T)).min() < -1e-12:
        raise ConfigError(field_name, "not symmetric positive semi-definite", "a symmetric PSD gain")
    return G


@dataclass(eq=False)
class Level:
    """One priority level: a task with its stiffness K_i and damping D_i (eq. 16)."""

    task: Task
    stiffness: object = 0.0  # K_i: scalar, vector or matrix [N/m, N m/rad, ...]
    damping: object = 1.0  # D_i: scalar, vector or matrix [N s/m, ...]

    @property
    def name(self) -> str:
        return self.task.name


@dataclass(slots=True)
class ControlOutput:
    """τ and the per-level diagnostics of one controller step."""

    tau: np.ndarray  # generalized force (nv): base wrench in the base frame + joint torques
    level_names: tuple[str, ...]
    offsets: np.ndarray  # level start indices in the stacked task vectors
    task_error: np.ndarray  # x̃ stacked (x − x^d)
    task_velocity_error: np.ndarray  # ẋ̃ stacked (Aζ − ẋ^d)
    nullspace_velocity_error: np.ndarray  # ṽ = T ẋ̃
    forces: np.ndarray  # F stacked: τ = g + (C + D)ζ + J̄ᵀF
    sigma_min: np.ndarray  # σ_min(L_ii) per level
    singular_levels: tuple[int, ...] = ()  # indices (0-based) of the levels below the bound, when reporting
    momentum: np.ndarray | None = None  # p = Mζ of the controller's model (the momentum observer's input)
    momentum_bias: np.ndarray | None = None  # β = Cᵀζ − Dζ − g: ṗ = τ + τ_ext + β
    tau_ext_estimate: np.ndarray | None = None  # r = τ̂_ext of the controller's observer (None: it has none)
    compensation: np.ndarray | None = None  # τ_c subtracted from τ (None: no observer)

    def level(self, name: str, quantity: str = "task_velocity_error") -> np.ndarray:
        i = self.level_names.index(name)
        return getattr(self, quantity)[self.offsets[i]:self.offsets[i + 1]]


@dataclass(eq=False)
class HierarchicalComplianceController:
    """Hierarchical compliance controller on its own model (normally linear damping, no current).

    ``levels`` is the ordered hierarchy (highest priority first); their dimensions must add up to nv
    (the paper's Assumption 1). ``singular_value_bound`` is the smallest acceptable σ_min(L_ii) (§2):
    below it ``on_singularity="raise"`` raises :class:`SingularityError`, ``"report"`` flags the level in the output.
    ``jbar_dot`` chooses how J̄̇ and Ȧ are obtained: ``"exact"`` differentiates J̄ = blkdiag(L_ii)L_b⁻¹A through
    the Cholesky and LQ factors with Ṁ = C + Cᵀ and the tasks' analytic J̇ (:func:`~uvms.control.hierarchy.
    jbar_dot_from_factors`); ``"difference"`` is the directional central difference of §4a with h‖ξ̇‖ =
    ``fd_step``. ``"exact"`` needs the compiled path and a model without current; elsewhere the difference is
    used (:attr:`jbar_dot_method` says which one runs).
    """

    model: VehicleModel
    levels: Sequence[Level]
    singular_value_bound: float = 1e-6
    on_singularity: str = "raise"
    fd_step: float = 1e-6
    jbar_dot: str = "exact"
    use_compiled: bool = True  # run the whole step in one kernel when every task has a compiled form
    observer: DisturbanceObserver | None = None
    _offsets: np.ndarray = field(init=False, repr=False)
    _K: np.ndarray = field(init=False, repr=False)
    _D: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.levels = tuple(self.levels)
        if self.on_singularity not in ("raise", "report"):
            raise ConfigError("on_singularity", f"got {self.on_singularity!r}", "'raise' or 'report'")
        if self.jbar_dot not in ("exact", "difference"):
            raise ConfigError("jbar_dot", f"got {self.jbar_dot!r}", "'exact' or 'difference'")
        dims = [lv.task.dim for lv in self.levels]
        if sum(dims) != self.model.nv:
            raise ConfigError(
                "levels", f"task dimensions {dims} add up to {sum(dims)}, not nv = {self.model.nv}",
                "levels whose dimensions add up to the number of DOF (the paper's Assumption 1)",
            )
        names = [lv.name for lv in self.levels]
        if len(set(names)) != len(names):
            raise ConfigError("levels", f"duplicate task names {names}", "unique task names")
        self._offsets = level_offsets(dims)
        n = self.model.nv
        self._K = np.zeros((n, n))
        self._D = np.zeros((n, n))
        for i, lv in enumerate(self.levels):
            s = slice(self._offsets[i], self._offsets[i + 1])
            self._K[s, s] = gain_matrix(lv.stiffness, lv.task.dim, f"levels[{i}].stiffness")
            self._D[s, s] = gain_matrix(lv.damping, lv.task.dim, f"levels[{i}].damping")
        self._program = self._compile() if self.use_compiled else None
        self._level_names = tuple(lv.name for lv in self.levels)
        # the kernel's reference arrays: rows x^d, ẋ^d, ẍ^d (stacked), the 4×4 poses of FRAME levels, the flags;
        # per level, views of its x^d (its pose for FRAME levels; None on the reference path, which takes x̃ from
        # the task's error), ẋ^d and ẍ^d
        self._ref_buffer = np.zeros((3, n))
        self._pose_des = np.zeros((len(self.levels), 4, 4))
        self._has_position = np.zeros(len(self.levels), dtype=np.int64)
        self._ref_views = []
        for i, lv in enumerate(self.levels):
            a, b = int(self._offsets[i]), int(self._offsets[i + 1])
            position = None
            if self._program is not None:
                kind = self._program.kinds[i]
                position = self._pose_des[i] if kind in (FRAME, PROJECTED) else self._ref_buffer[0, a:b]
            self._ref_views.append((lv.name, position, self._ref_buffer[1, a:b], self._ref_buffer[2, a:b]))
        # the exact J̄̇ needs every task's J̇ as a matrix (the compiled forms) and J̇ along ζ itself (no current)
        self._exact_possible = self._program is not None and not self.model.has_current
        self._exact = self.jbar_dot == "exact" and self._exact_possible

    def _compile(self) -> TaskProgram | None:
        """The :data:`~uvms.control.program.TaskProgram` of the levels, or None if some task has no compiled form
        (the controller then runs its Python path)."""
        kinds, args, joint_list, floats, external = encode_tasks(self.model, [lv.task for lv in self.levels])
        if external:
            return None
        exact = self.jbar_dot == "exact" and not self.model.has_current
        return TaskProgram(kinds, args, joint_list, floats, self._offsets, self._K, self._D, float(self.fd_step),
                           bool(exact), float(self.singular_value_bound), HAS if HULL in kinds else None, None)

    @property
    def compiled(self) -> bool:
        """Whether :meth:`compute` runs the single-kernel path."""
        return self._program is not None

    @property
    def kernel_program(self) -> TaskProgram:
        """The :data:`~uvms.control.program.TaskProgram` of the compiled step, for callers that run the
        controller kernels inside their own."""
        if self._program is None:
            raise ConfigError("levels", "a task has no compiled form", "the built-in tasks")
        return self._program

    def reference_rows(self, name: str) -> tuple[int, int]:
        """(first, end) rows of the level ``name`` in the stacked task vectors."""
        i = self._level_names.index(name)
        return int(self._offsets[i]), int(self._offsets[i + 1])

    @property
    def jbar_dot_method(self) -> str:
        """``"exact"`` or ``"difference"``: how this controller obtains J̄̇ and Ȧ."""
        return "exact" if self._exact else "difference"

    @property
    def level_names(self) -> tuple[str, ...]:
        return self._level_names

    @property
    def offsets(self) -> np.ndarray:
        return self._offsets

    def stacked_jacobian(self, q) -> np.ndarray:
        """A = J^aug_r: the task Jacobians stacked in priority order."""
        return np.vstack([lv.task.jacobian(self.model, q) for lv in self.levels])

    def _fill_references(self, references: Mapping[str, TaskReference] | None) -> list[tuple[int, TaskReference]]:
        """Write every level's ẋ^d, ẍ^d (and, on the compiled path, x^d) into the reference arrays; returns the
        (level, reference) pairs that have a position reference."""
        self._ref_buffer.fill(0.0)
        self._has_position.fill(0)
        positions = []
        if references:
            for i, (name, position, velocity, acceleration) in enumerate(self._ref_views):
                ref = references.get(name)
                if ref is None:
                    continue
                if ref.velocity is not None:
                    velocity[...] = ref.velocity
                if ref.acceleration is not None:
                    acceleration[...] = ref.acceleration
                if ref.position is not None:
                    self._has_position[i] = 1
                    positions.append((i, ref))
                    if position is not None:
                        position[...] = ref.position  # a 4×4 desired pose for FRAME tasks
        return positions

    def reference_arrays(self, references: Mapping[str, TaskReference] | None) -> References:
        """The :data:`~uvms.control.program.References` of a mapping of task names (copies), as the controller
        kernels take them."""
        if self._program is None:
            raise ConfigError("levels", "a task has no compiled form", "the built-in tasks")
        self._fill_references(references)
        refs = self._ref_buffer
        return References(refs[0].copy(), self._pose_des.copy(), self._has_position.copy(), refs[1].copy(),
                          refs[2].copy())

    def _references(self, q, references: Mapping[str, TaskReference] | None):
        """(ẋ^d, ẍ^d, x̃) of the reference path, x̃ from each task's ``error``."""
        positions = self._fill_references(references)
        x_err = np.zeros(self.model.nv)
        for i, ref in positions:
            x_err[self._offsets[i]:self._offsets[i + 1]] = self.levels[i].task.error(self.model, q, ref)
        return self._ref_buffer[1].copy(), self._ref_buffer[2].copy(), x_err

    def derivatives(self, q, zeta, method: str | None = None):
        """(J̄̇, Ȧ) along ζ by ``method`` (default :attr:`jbar_dot_method`): ``"exact"``, or the directional
        central difference of §4a along q ⊕ ±hζ (zero at rest)."""
        q = np.ascontiguousarray(q, dtype=float)
        zeta = np.ascontiguousarray(zeta, dtype=float)
        if (method or self.jbar_dot_method) == "exact":
            if not self._exact_possible:
                raise ConfigError("jbar_dot", "the exact J̄̇ needs compiled tasks and a model without current",
                                  "'difference'")
            return exact_derivatives_kernel(self.model.arrays, self._program, q, zeta)
        n = self.model.nv
        speed = float(np.linalg.norm(zeta))
        if speed == 0.0:
            return np.zeros((n, n)), np.zeros((n, n))
        h = self.fd_step / speed
        out = []
        for sign in (1.0, -1.0):
            qs = integrate_configuration(q, sign * h * zeta)
            As = self.stacked_jacobian(qs)
            Jbar_s = extended_jacobian_kernel(dynamics.mass_matrix(self.model, qs), As, self._offsets)
            out.append((Jbar_s, As))
        (Jp, Ap), (Jm, Am) = out
        return (Jp - Jm) / (2.0 * h), (Ap - Am) / (2.0 * h)

    def compute(self, t: float, q, zeta, references: Mapping[str, TaskReference] | None = None) -> ControlOutput:
        """τ for the state (q, ζ) and the per-level references (keyed by task name) at time ``t``."""
        q = np.ascontiguousarray(q, dtype=float)
        zeta = np.ascontiguousarray(zeta, dtype=float)
        if self._program is not None:
            return self._compute_compiled(t, q, zeta, references)
        M, C, D, g = dynamics.dynamics_terms(self.model, q, zeta)
        g_law = g  # the relative-velocity law: (C + D)ζ_r + M[ω × R_bᵀv_c; 0] where (C + D)ζ stands
        if np.any(self.model.arrays[3]):
            g_law = g + current_bias(M, C + D, self.model.arrays[3], q, zeta) - (C + D) @ zeta
        A = self.stacked_jacobian(q)
        Jbar, Lam, Jbar_inv, T, A_inv, sigma = decompose_kernel(M, A, self._offsets)
        singular = self._singular_levels(sigma, t)
        Jbar_dot, A_dot = self.derivatives(q, zeta)
        xd, xdd, x_err = self._references(q, references)
        tau, F, xd_err, v_err = compact_torque_kernel(
            Decomposition(self._offsets, A, Jbar, Lam, Jbar_inv, T, A_inv, sigma),
            LawTerms(C + D, g_law, zeta, A_dot, Jbar_dot), LawTargets(xd, xdd, x_err, self._K, self._D))
        p, beta = np.empty(self.model.nv), np.empty(self.model.nv)
        momentum_terms_into(M, C, D, g, dynamics.relative_velocity(self.model, q, zeta), p, beta)
        return self._observed(ControlOutput(tau, self.level_names, self._offsets, x_err, xd_err, v_err, F, sigma,
                                            singular, p, beta))

    def _observed(self, out: ControlOutput) -> ControlOutput:
        """With an observer: update it from this step's p and β, and subtract its compensation from τ."""
        obs = self.observer
        if obs is None:
            return out
        obs.update(out.momentum, out.momentum_bias)
        out.tau_ext_estimate, out.compensation = obs.estimate, obs.compensation
        if obs.compensate:
            out.tau = out.tau - out.compensation
        return out

    def actuated(self, tau_applied) -> None:
        """The generalized force allocated from this period's τ (after saturation), for the observer."""
        if self.observer is not None:
            self.observer.actuated(tau_applied)

    def reset(self) -> None:
        """Forget the observer's state (nothing else of the controller has any)."""
        if self.observer is not None:
            self.observer.reset()

    def _compute_compiled(self, t, q, zeta, references):
        n = self.model.nv
        self._fill_references(references)
        buf = self._ref_buffer
        refs = References(buf[0], self._pose_des, self._has_position, buf[1], buf[2])
        r = len(self.levels)
        out = np.empty(step_output_size(n, r))
        arrays = self.model.arrays
        controller_step_kernel(arrays, model_terms(arrays, q, zeta, TRUE), self._program, refs, q, zeta, out)
        sigma = out[5 * n:5 * n + r]
        singular = () if out[5 * n + r] < 0.0 else self._singular_levels(sigma, t)
        m = 5 * n + r + 1
        return self._observed(ControlOutput(out[0:n], self._level_names, self._offsets, out[2 * n:3 * n],
                                            out[3 * n:4 * n], out[4 * n:5 * n], out[n:2 * n], sigma, singular,
                                            out[m:m + n], out[m + n:m + 2 * n]))

    def _singular_levels(self, sigma, t) -> tuple[int, ...]:
        """Indices of the levels with σ_min below the bound; raises SingularityError (1-based level) in "raise"
        mode. In "report" mode τ may be non-finite when a level is exactly singular: check the output."""
        bound = self.singular_value_bound
        if all(s >= bound for s in sigma.tolist()):  # (a numpy reduction costs more for r ≈ 3)
            return ()
        singular = tuple(int(i) for i in np.flatnonzero(sigma < bound))
        if self.on_singularity == "raise":
            i = singular[0]
            raise SingularityError(i + 1, self.levels[i].name, float(sigma[i]), self.singular_value_bound, t)
        return singular

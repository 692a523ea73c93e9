"""Set-based tasks in the hierarchical compliance controller (the paper's Section IV and V-C/V-D).

Set-based tasks are "emulated" by activating regular tasks: a scalar task σ with safe set [σ_min, σ_max] enters
the **top** of the hierarchy when its absence would take σ out of the extended tangent cone (eq. 18), decided
from the acceleration prior (Algorithm 1, :mod:`uvms.control.activation`). Several set tasks coexist: the
modes (combinations of active set tasks) are tried in priority order and the first one in which every inactive
set task may stay inactive is applied (Moe et al. 2016).

Assumption 1 (Σm_i = nv) is kept by the joint task giving up one joint per active set task:
k = argmin_i |θ_i − θ_C,i| (eq. 26) with the hysteresis θ_δ of eq. 28, chosen only among joints that keep the
hierarchy non-singular (the s_k test of CONTROLLER.md §7: the higher levels restricted to the base and the
dropped joints must be invertible).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from uvms import dynamics
from uvms.control.activation import PaperPolicy, SetTaskState, smoothstep
from uvms.control.compiled import momentum_terms_into
from uvms.control.controller import ControlOutput, HierarchicalComplianceController, Level
from uvms.control.observer import DisturbanceObserver
from uvms.control.tasks.base import Task, TaskReference
from uvms.control.tasks.joints import JointTask
from uvms.errors import ConfigError, SingularityError
from uvms.linalg import dot
from uvms.model.vehicle import VehicleModel


@dataclass(eq=False)
class SetBasedTask:
    """A scalar task with a safe set [lower, upper] and the impedance it gets while active."""

    task: Task
    lower: float = -math.inf
    upper: float = math.inf
    stiffness: float = 100.0  # K while active [N/m]
    damping: float = 200.0  # D while active [N s/m]

    def __post_init__(self):
        if self.task.dim != 1:
            raise ConfigError("set_tasks", f"task {self.task.name!r} has dimension {self.task.dim}", "scalar tasks")
        if not self.lower < self.upper:
            raise ConfigError(f"set_tasks.{self.task.name}", f"empty safe set [{self.lower}, {self.upper}]",
                              "lower < upper")

    @property
    def name(self) -> str:
        return self.task.name


@dataclass(frozen=True)
class SetBasedOutput:
    """τ applied and what the set-based layer decided."""

    tau: np.ndarray  # applied generalized force (blended while a smooth switch is in progress)
    control: ControlOutput  # output of the applied mode's hierarchy
    active: tuple[str, ...]  # active set tasks (top of the hierarchy, in this order)
    excluded_joints: tuple[int, ...]  # joints the joint task gave up (0-based)
    sigma: dict  # σ per set task
    sigma_dot: dict  # σ̇ per set task
    sigma_ddot_prior: dict  # σ̈ under the torque of the mode without the task
    blend: float = 1.0  # α of the torque blend (1: no blend in progress)
    switched: bool = False  # the mode changed at this step
    tau_ext_estimate: np.ndarray | None = None  # r = τ̂_ext of the observer (None: no observer)
    compensation: np.ndarray | None = None  # τ_c subtracted from τ (zeros when the observer does not compensate)
    compensation_frozen: bool = False


@dataclass(eq=False)
class SetBasedController:
    """Hierarchical compliance controller with set-based tasks and joint swapping.

    ``levels`` are the regular levels in priority order; one of them, named ``joint_task``, is a
    :class:`JointTask` that gives up one joint per active set task. ``set_tasks`` are in priority order.
    The joint task's reference (``references[joint_task].position``, θ_C of its joints) drives eq. 26.

    ``observer`` (:class:`~uvms.control.observer.DisturbanceObserver`, optional) is updated once per
    :meth:`compute` (one call per control period; then :meth:`actuated` with the force allocated). Its estimate
    r = τ̂_ext enters Algorithm 1's acceleration prior, ζ̇_pri = M⁻¹(τ_pri + τ̂_ext − Cζ − Dζ − g), when it is
    ``in_prior``; its compensation τ_c is subtracted from the torque of every mode (and of a blend) when it
    ``compensate`` s. A joint-space τ_c acts on each level only through that level's share (J̄_i^{M+})ᵀτ_c, so
    strict priority is kept (docs/controller.md §9).
    """

    model: VehicleModel
    levels: Sequence[Level]
    set_tasks: Sequence[SetBasedTask]
    policy: object = field(default_factory=PaperPolicy)
    joint_task: str = "joints"
    theta_delta_rad: float = 0.05  # θ_δ of eq. 28
    swap_tolerance: float = 0.02  # |s_k| [m/rad] below which joint k may not be dropped (§7)
    singular_value_bound: float = 1e-6
    on_singularity: str = "raise"
    fd_step: float = 1e-6
    jbar_dot: str = "exact"  # how each mode's controller obtains J̄̇ (HierarchicalComplianceController)
    observer: DisturbanceObserver | None = None

    def __post_init__(self):
        self.levels = tuple(self.levels)
        self.set_tasks = tuple(self.set_tasks)
        names = [lv.name for lv in self.levels]
        if self.joint_task not in names:
            raise ConfigError("joint_task", f"no level named {self.joint_task!r}", f"one of {names}")
        self._joint_level = names.index(self.joint_task)
        joints = self.levels[self._joint_level].task
        if not isinstance(joints, JointTask):
            raise ConfigError("joint_task", f"level {self.joint_task!r} is not a JointTask", "a JointTask level")
        if len(self.set_tasks) > joints.dim:
            raise ConfigError("set_tasks", "more set tasks than joints to give up", f"at most {joints.dim}")
        self._controllers: dict = {}
        n = len(self.set_tasks)
        self._modes = [m for size in range(n + 1) for m in itertools.combinations(range(n), size)]
        self._names = tuple(st.name for st in self.set_tasks)
        self.reset()

    # --- state ------------------------------------------------------------------------------------------------
    def reset(self):
        """Forget the mode, the excluded joints, switch times and any blend in progress."""
        self._active: tuple[int, ...] = ()
        self._excluded: tuple[int, ...] = ()
        self._last_excluded: tuple[int, ...] = ()  # k_p of eq. 28, kept across deactivations
        self._switch_time = {i: -math.inf for i in range(len(self.set_tasks))}
        self._blend_from: tuple | None = None  # (mode key, start time)
        if self.observer is not None:
            self.observer.reset()

    def actuated(self, tau_applied) -> None:
        """The generalized force allocated from this period's τ (after saturation), for the observer."""
        if self.observer is not None:
            self.observer.actuated(tau_applied)

    @property
    def idle(self) -> bool:
        """No set task is active and no blend is in progress: the next step starts from the inactive mode."""
        return self._active == () and self._blend_from is None

    def switch_time(self, i: int) -> float:
        """When set task ``i`` last changed state (−inf if never)."""
        return self._switch_time[i]

    # --- hierarchies per mode -----------------------------------------------------------------------------------
    def controller_for(self, active: tuple[int, ...], excluded: tuple[int, ...]) -> HierarchicalComplianceController:
        """The hierarchy of one mode: active set tasks on top, the joint task without the excluded joints."""
        key = (active, excluded)
        ctl = self._controllers.get(key)
        if ctl is None:
            top = [Level(self.set_tasks[i].task, self.set_tasks[i].stiffness, self.set_tasks[i].damping)
                   for i in active]
            regular = list(self.levels)
            jl = regular[self._joint_level]
            reduced = jl.task
            for k in excluded:
                reduced = reduced.without(k)
            dims = reduced.dim
            select = [jl.task.joints.index(j) for j in reduced.joints]
            stiffness, damping = (_sub_gain(g, select, jl.task.dim) for g in (jl.stiffness, jl.damping))
            regular[self._joint_level] = Level(reduced, stiffness, damping)
            assert dims == jl.task.dim - len(excluded)
            ctl = HierarchicalComplianceController(
                self.model, top + regular, singular_value_bound=self.singular_value_bound,
                on_singularity=self.on_singularity, fd_step=self.fd_step, jbar_dot=self.jbar_dot)
            self._controllers[key] = ctl
        return ctl

    def _references(self, active, excluded, sigma, references):
        refs = dict(references or {})
        for i in active:
            st = self.set_tasks[i]
            refs[st.name] = TaskReference(position=np.array([self.policy.setpoint(st.lower, st.upper, sigma[i])]),
                                          velocity=np.zeros(1), acceleration=np.zeros(1))
        jt = self.levels[self._joint_level].task
        ref = refs.get(self.joint_task)
        if ref is not None and excluded:
            keep = [jt.joints.index(j) for j in jt.joints if j not in excluded]
            sub = lambda x: None if x is None else np.asarray(x)[keep]  # noqa: E731
            refs[self.joint_task] = TaskReference(sub(ref.position), sub(ref.velocity), sub(ref.acceleration))
        return refs

    # --- joint swap (eqs. 26-28) ------------------------------------------------------------------------------
    def _top_rows(self, q, active) -> np.ndarray:
        """The Jacobians of every level above the joint task in the mode ``active``."""
        rows = [self.set_tasks[i].task.jacobian(self.model, q) for i in active]
        rows += [lv.task.jacobian(self.model, q) for j, lv in enumerate(self.levels) if j != self._joint_level]
        return np.vstack(rows)

    def _swap_valid(self, top, excluded) -> bool:
        """The s_k test of CONTROLLER.md §7: the levels above the joint task (``top``), restricted to the base and
        the dropped joints, must be invertible, or the active hierarchy is algorithmically singular. For one set
        task on [camera; joints] this determinant is ±s_k (the camera block restricted to the base is an adjoint,
        of determinant 1): the speed of σ per unit rate of joint k with the camera held still [m/rad]."""
        cols = list(range(6)) + [6 + k for k in excluded]
        if top.shape[0] != len(cols):
            return True  # the partition is not the paper's; σ_min of the hierarchy still guards it
        return abs(np.linalg.det(top[:, cols])) > self.swap_tolerance

    def _choose_excluded(self, q, active, theta_C) -> tuple[int, ...]:
        jt = self.levels[self._joint_level].task
        theta = np.asarray(q)[7 + np.array(jt.joints)]
        distance = dict(zip(jt.joints, np.abs(theta - theta_C)))
        chosen: list[int] = []
        previous = list(self._excluded or self._last_excluded)
        for slot in range(len(active)):
            top = self._top_rows(q, active[:slot + 1])
            candidates = [j for j in sorted(distance, key=distance.get) if j not in chosen]
            kp = previous[slot] if slot < len(previous) and previous[slot] in candidates else None
            # nearest first: the nearest valid joint other than k_p, and whether k_p passes the s_k test
            other, kp_valid, kp_tested = None, False, kp is None
            for j in candidates:
                if j == kp:
                    kp_valid, kp_tested = self._swap_valid(top, tuple(chosen + [j])), True
                elif other is None and self._swap_valid(top, tuple(chosen + [j])):
                    other = j
                if other is not None and kp_tested:
                    break
            if other is None and not kp_valid:  # no valid joint: choose among all (σ_min guards the hierarchy)
                other = next((j for j in candidates if j != kp), None)
                kp_valid = kp is not None
            # eq. 28: keep k_p unless it is farther than θ_δ beyond the best other joint
            keep = kp_valid and (other is None or distance[kp] <= self.theta_delta_rad + distance[other])
            pick = kp if keep else other
            chosen.append(pick)
        return tuple(chosen)

    # --- one step ----------------------------------------------------------------------------------------------
    def _set_kinematics(self, q, zeta):
        sig, sd, jd = [], [], []
        for st in self.set_tasks:
            x, J, jdz = st.task.kinematics(self.model, q, zeta)
            sig.append(float(x[0]))
            sd.append(float(dot(J[0], zeta)))
            jd.append((J[0], float(jdz[0])))
        return sig, sd, jd

    def _mode(self, t, q, zeta, active, references, sigma, theta_C):
        excluded = self._choose_excluded(q, active, theta_C) if active else ()
        ctl = self.controller_for(active, excluded)
        out = ctl.compute(t, q, zeta, self._references(active, excluded, sigma, references))
        return excluded, out

    def compute(self, t: float, q, zeta, references: Mapping[str, TaskReference] | None = None) -> SetBasedOutput:
        q = np.ascontiguousarray(q, dtype=float)
        zeta = np.ascontiguousarray(zeta, dtype=float)
        sigma, sigma_dot, jac = self._set_kinematics(q, zeta)
        jt = self.levels[self._joint_level].task
        ref = (references or {}).get(self.joint_task)
        theta_C = (np.asarray(ref.position, dtype=float) if ref is not None and ref.position is not None
                   else np.asarray(q)[7 + np.array(jt.joints)])
        n = len(self.set_tasks)
        modes = self._modes
        prior = {}
        chosen = None
        cache = {}
        obs = self.observer
        observed = obs is None
        compensation = prior_force = None
        for mode in modes:
            try:
                excluded, out = self._mode(t, q, zeta, mode, references, sigma, theta_C)
            except SingularityError:
                if mode == modes[-1]:
                    raise
                continue
            cache[mode] = (excluded, out)
            if not observed:  # once per period, from the first hierarchy computed (p and β are the model's)
                obs.update(out.momentum, out.momentum_bias)
                observed = True
                compensation, prior_force = obs.compensation, obs.prior_force
            if obs is None:
                zeta_dot = dynamics.forward_dynamics(self.model, q, zeta, out.tau)
            else:
                zeta_dot = dynamics.forward_dynamics(self.model, q, zeta, out.tau - compensation, prior_force)
            ok = True
            for i in range(n):
                if i in mode:
                    continue
                J, jdz = jac[i]
                sdd = float(dot(J, zeta_dot) + jdz)
                if mode == ():
                    prior[self.set_tasks[i].name] = sdd
                state = SetTaskState(sigma[i], sigma_dot[i], sdd, i in self._active,
                                     t - self._switch_time[i])
                if not self.policy.may_be_inactive(state, self.set_tasks[i].lower, self.set_tasks[i].upper):
                    ok = False
                    break
            if ok:
                chosen = mode
                break
        if chosen is None:
            chosen = modes[-1]
        excluded, out = cache[chosen]
        switched = chosen != self._active
        if switched:
            for i in set(chosen) ^ set(self._active):
                self._switch_time[i] = t
            if self.policy.blend_time_s > 0.0:
                self._blend_from = ((self._active, self._excluded), t)
        tau = out.tau
        alpha = 1.0
        if self._blend_from is not None:
            (old_active, old_excluded), t0 = self._blend_from
            alpha = smoothstep((t - t0) / self.policy.blend_time_s)
            if alpha >= 1.0:
                self._blend_from = None
            else:
                old = cache.get(old_active)
                if old is None or old[0] != old_excluded:
                    old_ctl = self.controller_for(old_active, old_excluded)
                    old_out = old_ctl.compute(t, q, zeta, self._references(old_active, old_excluded, sigma, references))
                else:
                    old_out = old[1]
                tau = (1.0 - alpha) * old_out.tau + alpha * out.tau
        if obs is not None:
            if not observed:  # (no hierarchy of this period was computed: cannot happen, every mode raised)
                obs.update(*momentum_terms(self.model, q, zeta))
                compensation = obs.compensation
            tau = tau - compensation
        self._active = chosen
        self._excluded = excluded
        if excluded:
            self._last_excluded = excluded
        names = self._names
        return SetBasedOutput(
            tau=tau, control=out, active=tuple(names[i] for i in chosen), excluded_joints=excluded,
            sigma=dict(zip(names, sigma)), sigma_dot=dict(zip(names, sigma_dot)), sigma_ddot_prior=prior,
            blend=alpha, switched=switched,
            tau_ext_estimate=None if obs is None else obs.estimate, compensation=compensation,
            compensation_frozen=obs is not None and obs.frozen,
        )


def momentum_terms(model: VehicleModel, q, zeta) -> tuple[np.ndarray, np.ndarray]:
    """(p, β) = (Mζ_r, Cᵀζ_r − Dζ_r − g) of ``model`` at (q, ζ): the momentum observer's inputs."""
    M, C, D, g = dynamics.dynamics_terms(model, q, zeta)
    p, beta = np.empty(model.nv), np.empty(model.nv)
    momentum_terms_into(M, C, D, g, dynamics.relative_velocity(model, q, zeta), p, beta)
    return p, beta


def _sub_gain(gain, select: list[int], dim: int):
    """The gain of a joint level restricted to the joints it keeps."""
    g = np.asarray(gain, dtype=float)
    if g.ndim == 0:
        return float(g)
    if g.shape == (dim,):
        return g[select]
    return g[np.ix_(select, select)]

"""Set-based tasks in the hierarchical compliance controller (the paper's Section IV and V-C/V-D).

Set-based tasks are "emulated" by activating regular tasks: a scalar task σ with safe set [σ_min, σ_max] enters
the **top** of the hierarchy when its absence would take σ out of the extended tangent cone (eq. 18), decided
from the acceleration prior (Algorithm 1, :mod:`uvms.control.activation`). Several set tasks coexist: the
modes (combinations of active set tasks) are tried in priority order and the first one in which every inactive
set task may stay inactive is applied (Moe et al. 2016).

Assumption 1 (Σm_i = nv) is kept by the joint task giving up one joint per active set task:
k = argmin_i |θ_i − θ_C,i| (eq. 26) with the hysteresis θ_δ of eq. 28, chosen only among joints that keep the
hierarchy non-singular (the s_k test of docs/controller.md §7: the higher levels restricted to the base and the
dropped joints must be invertible), slot by slot for several active set tasks.

When no joint passes the s_k test for a set task (a hull task whose closest point is on the link that carries the
camera: that point moves only with the camera, so no joint moves it while the camera holds still), the
``yielding_task`` level (the camera) gives up the one direction of its value space that the set task needs
instead: a :class:`ReducedTask` of the rows P orthogonal to that direction a, kept while the task still needs
about the same direction (|cos(a, a_kept)| ≥ ``yield_cos``), as eq. 28 keeps its joint. Safety goes before the
camera, as the priorities say.

A hierarchy that turns out singular in an active mode is skipped (logged as a warning; the next mode in order is
tried). A singular *inactive* hierarchy raises: its torque is Algorithm 1's prior, without which no activation can
be decided, and activating a set task because of it would hide the singularity.
"""

from __future__ import annotations

import itertools
import logging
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
from uvms.linalg import abs_determinant, dot
from uvms.model.vehicle import VehicleModel

log = logging.getLogger(__name__)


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


@dataclass(eq=False)
class ReducedTask(Task):
    """``task`` without some directions of its value space: x' = P x with the orthonormal rows ``selection`` P
    (m' × m, constant while a mode holds), so J' = P J and J̇'ζ = P J̇ζ; its error is P x̃ (a position reference
    stays the full task's)."""

    task: Task = None
    selection: np.ndarray = None

    def __post_init__(self):
        self.name = self.task.name
        self.selection = np.ascontiguousarray(self.selection, dtype=float)

    @property
    def dim(self) -> int:
        return self.selection.shape[0]

    def value(self, model, q):
        return self.selection @ self.task.value(model, q)

    def jacobian(self, model, q):
        return self.selection @ self.task.jacobian(model, q)

    def jdot_zeta(self, model, q, zeta):
        return self.selection @ self.task.jdot_zeta(model, q, zeta)

    def kinematics(self, model, q, zeta):
        x, J, jdz = self.task.kinematics(model, q, zeta)
        return self.selection @ x, self.selection @ J, self.selection @ jdz

    def error(self, model, q, reference):
        return self.selection @ self.task.error(model, q, reference)


def complement(directions, m: int) -> np.ndarray:
    """Orthonormal rows spanning the complement of the unit ``directions`` in R^m."""
    if not directions:
        return np.eye(m)
    Q, _ = np.linalg.qr(np.column_stack([np.asarray(d, dtype=float) for d in directions] + [np.eye(m)]))
    return Q[:, len(directions):m].T.copy()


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
    yielded: tuple[int, ...] = ()  # the slots (indices into ``active``) the yielding task gave up a direction for
    skipped_modes: tuple[tuple[str, ...], ...] = ()  # modes whose hierarchy was singular (logged, not chosen)


@dataclass(eq=False)
class SetBasedController:
    """Hierarchical compliance controller with set-based tasks and joint swapping.

    ``levels`` are the regular levels in priority order; one of them, named ``joint_task``, is a
    :class:`JointTask` that gives up one joint per active set task. ``set_tasks`` are in priority order.
    The joint task's reference (``references[joint_task].position``, θ_C of its joints) drives eq. 26.
    ``yielding_task`` (None: none) names the level that gives up a direction instead when no joint passes the
    s_k test for a set task (module docstring).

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
    swap_relative: float = 0.0  # and below this fraction of the largest |s_k| of the slot (0: the paper's test only)
    singular_value_bound: float = 1e-6
    on_singularity: str = "raise"
    fd_step: float = 1e-6
    jbar_dot: str = "exact"  # how each mode's controller obtains J̄̇ (HierarchicalComplianceController)
    observer: DisturbanceObserver | None = None
    yielding_task: str | None = None
    yield_cos: float = 0.9  # keep a yielded direction while |cos(needed, kept)| is at least this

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
        self._yield_level = None
        if self.yielding_task is not None:
            if self.yielding_task not in names or self.yielding_task == self.joint_task:
                raise ConfigError("yielding_task", f"no regular level named {self.yielding_task!r}",
                                  f"one of {[n for n in names if n != self.joint_task]} or None")
            self._yield_level = names.index(self.yielding_task)
        self._controllers: dict = {}
        n = len(self.set_tasks)
        self._modes = [m for size in range(n + 1) for m in itertools.combinations(range(n), size)]
        self._names = tuple(st.name for st in self.set_tasks)
        self.reset()

    # --- state ------------------------------------------------------------------------------------------------
    def reset(self):
        """Forget the mode, the excluded joints, switch times and any blend in progress."""
        self._active: tuple[int, ...] = ()
        self._plan: tuple = ()  # per active slot: a joint index (int) or a yielded direction (tuple of floats)
        self._kept: dict = {}  # per set task, its last entry: k_p of eq. 28 (or its direction), across deactivations
        self._switch_time = {i: -math.inf for i in range(len(self.set_tasks))}
        self._blend_from: tuple | None = None  # (mode key, start time)
        if self.observer is not None:
            self.observer.reset()

    def actuated(self, tau_applied) -> None:
        """The generalized force allocated from this period's τ (after saturation), for the observer."""
        if self.observer is not None:
            self.observer.actuated(tau_applied)

    @property
    def _excluded(self) -> tuple[int, ...]:
        return _joints_of(self._plan)

    @property
    def idle(self) -> bool:
        """No set task is active and no blend is in progress: the next step starts from the inactive mode."""
        return self._active == () and self._blend_from is None

    @property
    def compiled_ready(self) -> bool:
        """The next period's decision can be continued by the compiled kernel (:mod:`uvms.control.setbased_kernel`):
        no blend in progress and no direction yielded."""
        return self._blend_from is None and not _directions_of(self._plan)

    def mode_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(the active tasks, the joints of their plan (−1 padded to the number of set tasks), the kept entry of
        every task: its joint, −1 none, −2 a yielded direction) for :func:`~uvms.control.setbased_kernel.
        set_based_step`."""
        n = len(self.set_tasks)
        current = np.full(n, -1, dtype=np.int64)
        plan = np.full(n, -1, dtype=np.int64)
        current[:len(self._active)] = self._active
        plan[:len(self._plan)] = [e if not isinstance(e, tuple) else -2 for e in self._plan]
        kept = np.array([-1 if self._kept.get(i) is None else (-2 if isinstance(self._kept[i], tuple)
                                                                else self._kept[i]) for i in range(n)],
                        dtype=np.int64)
        return current, plan, kept

    def kernel_options(self) -> np.ndarray:
        """[θ_δ, s_k tolerance, relative tolerance, yielding] of the compiled decision."""
        return np.array([self.theta_delta_rad, self.swap_tolerance, self.swap_relative,
                         1.0 if self._yield_level is not None else 0.0])

    @property
    def modes(self) -> list[tuple[int, ...]]:
        """Every mode, in the order they are tried."""
        return list(self._modes)

    def switch_time(self, i: int) -> float:
        """When set task ``i`` last changed state (−inf if never)."""
        return self._switch_time[i]

    # --- hierarchies per mode -----------------------------------------------------------------------------------
    def controller_for(self, active: tuple[int, ...], plan: tuple) -> HierarchicalComplianceController:
        """The hierarchy of one mode: active set tasks on top, the joint task without the excluded joints of
        ``plan`` and the yielding task without its yielded directions (``plan``: per active slot a joint index
        or a direction; a tuple of joint indices alone is the paper's). The levels and the hierarchy are those
        of :meth:`_set_level`, :meth:`_reduced_level` and :meth:`_hierarchy` (a baseline's own)."""
        key = (active, plan)
        ctl = self._controllers.get(key)
        if ctl is None:
            regular = list(self.levels)
            jl = regular[self._joint_level]
            excluded = _joints_of(plan)
            reduced = jl.task
            for k in excluded:
                reduced = reduced.without(k)
            select = [jl.task.joints.index(j) for j in reduced.joints]
            regular[self._joint_level] = self._reduced_level(jl, reduced,
                                                             lambda g: _sub_gain(g, select, jl.task.dim))
            directions = _directions_of(plan)
            if directions:
                yl = regular[self._yield_level]
                P = complement(directions, yl.task.dim)
                regular[self._yield_level] = self._reduced_level(yl, ReducedTask(task=yl.task, selection=P),
                                                                 lambda g: _projected_gain(g, P))
            ctl = self._hierarchy([self._set_level(i) for i in active] + regular)
            if directions and len(self._controllers) > 256:  # (yielded directions are continuous: bound the cache)
                self._controllers = {k: v for k, v in self._controllers.items() if not _directions_of(k[1])}
            self._controllers[key] = ctl
        return ctl

    def _set_level(self, i: int) -> Level:
        """The level of set task ``i`` while it is active: its task with its stiffness and damping."""
        st = self.set_tasks[i]
        return Level(st.task, st.stiffness, st.damping)

    @staticmethod
    def _reduced_level(level: Level, task, reduce) -> Level:
        """``level`` on ``task``, a reduced form of its task (joints dropped, directions yielded), each gain mapped
        by ``reduce``."""
        return Level(task, reduce(level.stiffness), reduce(level.damping))

    def _hierarchy(self, levels) -> HierarchicalComplianceController:
        """The controller of one mode's ``levels``."""
        return HierarchicalComplianceController(
            self.model, levels, singular_value_bound=self.singular_value_bound, on_singularity=self.on_singularity,
            fd_step=self.fd_step, jbar_dot=self.jbar_dot)

    def _cone_rates(self, out, J, jdz: float, sigma_dot: float, zeta_dot) -> tuple[float, float]:
        """(σ̇, σ̈) that the activation test of an inactive set task takes in a candidate mode whose output is
        ``out``: the measured σ̇ and the acceleration prior σ̈_pri = Jζ̇_pri + J̇ζ (Algorithm 1)."""
        return sigma_dot, float(dot(J, zeta_dot) + jdz)

    def _references(self, active, plan, sigma, references):
        refs = dict(references or {})
        for i in active:
            st = self.set_tasks[i]
            refs[st.name] = TaskReference(position=np.array([self.policy.setpoint(st.lower, st.upper, sigma[i])]),
                                          velocity=np.zeros(1), acceleration=np.zeros(1))
        jt = self.levels[self._joint_level].task
        ref = refs.get(self.joint_task)
        excluded = _joints_of(plan)
        if ref is not None and excluded:
            keep = [jt.joints.index(j) for j in jt.joints if j not in excluded]
            sub = lambda x: None if x is None else np.asarray(x)[keep]  # noqa: E731
            refs[self.joint_task] = TaskReference(sub(ref.position), sub(ref.velocity), sub(ref.acceleration))
        directions = _directions_of(plan)
        if directions and refs.get(self.yielding_task) is not None:
            P = complement(directions, self.levels[self._yield_level].task.dim)
            ref = refs[self.yielding_task]
            project = lambda x: None if x is None else P @ np.asarray(x, dtype=float)  # noqa: E731
            refs[self.yielding_task] = TaskReference(ref.position, project(ref.velocity), project(ref.acceleration))
        return refs

    # --- joint swap (eqs. 26-28) and the yielded directions ----------------------------------------------------
    def _top_rows(self, q, active, directions=()) -> np.ndarray:
        """The Jacobians of every level above the joint task in the mode ``active`` (the yielding task without
        ``directions``)."""
        rows = [self.set_tasks[i].task.jacobian(self.model, q) for i in active]
        for j, lv in enumerate(self.levels):
            if j == self._joint_level:
                continue
            J = lv.task.jacobian(self.model, q)
            if j == self._yield_level and directions:
                J = complement(directions, lv.task.dim) @ J
            rows.append(J)
        return np.vstack(rows)

    def _swap_measure(self, top, excluded) -> float:
        """|det| of the s_k test (below), +inf where the partition is not the paper's."""
        cols = list(range(6)) + [6 + k for k in excluded]
        if top.shape[0] != len(cols):
            return math.inf
        return float(abs_determinant(np.ascontiguousarray(top[:, cols])))

    def _swap_valid(self, top, excluded) -> bool:
        """The s_k test of docs/controller.md §7: the levels above the joint task (``top``), restricted to the base and
        the dropped joints, must be invertible, or the active hierarchy is algorithmically singular. For one set
        task on [camera; joints] this determinant is ±s_k (the camera block restricted to the base is an adjoint,
        of determinant 1): the speed of σ per unit rate of joint k with the camera held still [m/rad]."""
        return self._swap_measure(top, excluded) > self.swap_tolerance  # (inf: the partition is not the paper's;
        # σ_min of the hierarchy still guards it)

    def _needed_direction(self, q, active, slot, chosen) -> tuple[float, ...] | None:
        """The direction a (unit, in the yielding task's value space) that set task ``active[slot]`` needs of the
        yielding task: its row restricted to the base and the joints dropped so far, as a combination of the
        yielding task's rows there (least squares), without the directions yielded already."""
        cols = list(range(6)) + [6 + k for k in _joints_of(chosen)]
        S = self.set_tasks[active[slot]].task.jacobian(self.model, q)[0]
        Y = self.levels[self._yield_level].task.jacobian(self.model, q)
        a = np.linalg.lstsq(Y[:, cols].T, S[cols], rcond=None)[0]
        before = _directions_of(chosen)
        if before:
            P = complement(before, Y.shape[0])
            a = P.T @ (P @ a)
        norm = float(np.linalg.norm(a))
        return None if norm == 0.0 else tuple(float(x) for x in a / norm)

    def _choose_plan(self, q, active, theta_C) -> tuple:
        """Per active slot, the joint the joint task gives up (eqs. 26-28 with the s_k test) or, when no joint
        passes it and a yielding task is set, a direction that task gives up."""
        jt = self.levels[self._joint_level].task
        theta = np.asarray(q)[7 + np.array(jt.joints)]
        distance = dict(zip(jt.joints, np.abs(theta - theta_C)))
        chosen: list = []
        for slot in range(len(active)):
            kept = self._kept.get(active[slot])
            if isinstance(kept, tuple) and self._yield_level is not None:  # keep the yielded direction (eq. 28's kin)
                need = self._needed_direction(q, active, slot, tuple(chosen))
                top = self._top_rows(q, active[:slot + 1], _directions_of(tuple(chosen)) + (kept,))
                if (need is not None and abs(float(np.dot(need, kept))) >= self.yield_cos
                        and self._swap_valid(top, _joints_of(tuple(chosen)))):
                    chosen.append(kept)
                    continue
            top = self._top_rows(q, active[:slot + 1], _directions_of(tuple(chosen)))
            done = _joints_of(tuple(chosen))
            candidates = [j for j in sorted(distance, key=distance.get) if j not in done]
            kp = kept if isinstance(kept, int) and kept in candidates else None
            if self.swap_relative > 0.0:  # valid: |s_k| beyond the tolerance and that fraction of the best
                measure = {j: self._swap_measure(top, done + (j,)) for j in candidates}
                best = max(measure.values(), default=0.0)
                bound = max(self.swap_tolerance, self.swap_relative * best)
                kept_bound = max(self.swap_tolerance, 0.5 * self.swap_relative * best)  # (hysteresis for k_p)
                valid = lambda j: measure[j] > (kept_bound if j == kp else bound)  # noqa: E731
            else:
                valid = lambda j: self._swap_valid(top, done + (j,))  # noqa: E731
            # nearest first: the nearest valid joint other than k_p, and whether k_p passes the s_k test
            other, kp_valid, kp_tested = None, False, kp is None
            for j in candidates:
                if j == kp:
                    kp_valid, kp_tested = valid(j), True
                elif other is None and valid(j):
                    other = j
                if other is not None and kp_tested:
                    break
            if other is None and not kp_valid:
                need = self._needed_direction(q, active, slot, tuple(chosen)) if self._yield_level is not None \
                    else None
                if need is not None:  # no joint can: the yielding task gives up the direction the set task needs
                    chosen.append(need)
                    continue
                other = next((j for j in candidates if j != kp), None)  # choose among all (σ_min guards it)
                kp_valid = kp is not None
            # eq. 28: keep k_p unless it is farther than θ_δ beyond the best other joint
            keep = kp_valid and (other is None or distance[kp] <= self.theta_delta_rad + distance[other])
            chosen.append(kp if keep else other)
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
        plan = self._choose_plan(q, active, theta_C) if active else ()
        ctl = self.controller_for(active, plan)
        out = ctl.compute(t, q, zeta, self._references(active, plan, sigma, references))
        return plan, out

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
        skipped = []
        # a set task may be active only on or beyond its boundary, or while it is active (Algorithm 1 activates
        # nothing inside the set; regulating an inside task to its boundary would pull it out): other modes skipped
        candidate = [i in self._active or not (self.set_tasks[i].lower < sigma[i] < self.set_tasks[i].upper)
                     for i in range(n)]
        for mode in modes:
            if not all(candidate[i] for i in mode):
                continue
            try:
                plan, out = self._mode(t, q, zeta, mode, references, sigma, theta_C)
            except SingularityError as exc:
                if mode == ():  # Algorithm 1's prior is this hierarchy's torque: nothing can be decided without it
                    log.error("t = %.3f s: the inactive hierarchy is singular (%s); no set task is activated for "
                              "it", t, exc)
                    raise exc.with_note("(in the inactive mode: Algorithm 1's prior is this hierarchy's torque, so "
                                        "no set task is activated for it)") from exc
                if mode == modes[-1] or not any(all(candidate[i] for i in m) for m in modes[modes.index(mode) + 1:]):
                    raise
                log.warning("t = %.3f s: mode %s skipped, its hierarchy is singular: %s", t,
                            [self._names[i] for i in mode], exc)
                skipped.append(tuple(self._names[i] for i in mode))
                continue
            cache[mode] = (plan, out)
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
                if mode == ():
                    prior[self.set_tasks[i].name] = float(dot(J, zeta_dot) + jdz)
                sd, sdd = self._cone_rates(out, J, jdz, sigma_dot[i], zeta_dot)
                state = SetTaskState(sigma[i], sd, sdd, i in self._active, t - self._switch_time[i])
                if not self.policy.may_be_inactive(state, self.set_tasks[i].lower, self.set_tasks[i].upper):
                    ok = False
                    break
            if ok:
                chosen = mode
                break
        if chosen is None:  # no mode keeps every inactive task in its cone: the most active one evaluated
            chosen = max(cache, key=lambda m: (len(m), [-i for i in m]))
        plan, out = cache[chosen]
        switched = chosen != self._active
        if switched:
            for i in set(chosen) ^ set(self._active):
                self._switch_time[i] = t
            if self.policy.blend_time_s > 0.0:
                self._blend_from = ((self._active, self._plan), t)
        tau = out.tau
        alpha = 1.0
        if self._blend_from is not None:
            (old_active, old_plan), t0 = self._blend_from
            alpha = smoothstep((t - t0) / self.policy.blend_time_s)
            if alpha >= 1.0:
                self._blend_from = None
            else:
                old = cache.get(old_active)
                if old is None or old[0] != old_plan:
                    old_ctl = self.controller_for(old_active, old_plan)
                    old_out = old_ctl.compute(t, q, zeta, self._references(old_active, old_plan, sigma, references))
                else:
                    old_out = old[1]
                tau = (1.0 - alpha) * old_out.tau + alpha * out.tau
        if obs is not None:
            if not observed:  # (no hierarchy of this period was computed: cannot happen, every mode raised)
                obs.update(*momentum_terms(self.model, q, zeta))
                compensation = obs.compensation
            tau = tau - compensation
        self._active = chosen
        self._plan = plan
        self._kept.update(zip(chosen, plan))
        names = self._names
        return SetBasedOutput(
            tau=tau, control=out, active=tuple(names[i] for i in chosen), excluded_joints=_joints_of(plan),
            sigma=dict(zip(names, sigma)), sigma_dot=dict(zip(names, sigma_dot)), sigma_ddot_prior=prior,
            blend=alpha, switched=switched, yielded=tuple(k for k, e in enumerate(plan) if isinstance(e, tuple)),
            skipped_modes=tuple(skipped),
            tau_ext_estimate=None if obs is None else obs.estimate, compensation=compensation,
            compensation_frozen=obs is not None and obs.frozen,
        )


def momentum_terms(model: VehicleModel, q, zeta) -> tuple[np.ndarray, np.ndarray]:
    """(p, β) = (Mζ_r, Cᵀζ_r − Dζ_r − g) of ``model`` at (q, ζ): the momentum observer's inputs."""
    M, C, D, g = dynamics.dynamics_terms(model, q, zeta)
    p, beta = np.empty(model.nv), np.empty(model.nv)
    momentum_terms_into(M, C, D, g, dynamics.relative_velocity(model, q, zeta), p, beta)
    return p, beta


def _joints_of(plan) -> tuple[int, ...]:
    """The joints a plan gives up (its int entries)."""
    return tuple(e for e in plan if not isinstance(e, tuple))


def _directions_of(plan) -> tuple[tuple[float, ...], ...]:
    """The directions a plan's yielding task gives up (its tuple entries)."""
    return tuple(e for e in plan if isinstance(e, tuple))


def _projected_gain(gain, P: np.ndarray):
    """A gain of the yielding task on the rows P: P G Pᵀ."""
    G = np.asarray(gain, dtype=float)
    m = P.shape[1]
    G = G * np.eye(m) if G.ndim == 0 else (np.diag(G) if G.ndim == 1 else G)
    return P @ G @ P.T


def _sub_gain(gain, select: list[int], dim: int):
    """The gain of a joint level restricted to the joints it keeps."""
    g = np.asarray(gain, dtype=float)
    if g.ndim == 0:
        return float(g)
    if g.shape == (dim,):
        return g[select]
    return g[np.ix_(select, select)]

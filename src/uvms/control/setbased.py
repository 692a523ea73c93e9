"""Set-based tasks in the hierarchical compliance controller (the paper's Section IV and V-C/V-D).

Set-based tasks are "emulated" by activating regular tasks: a scalar task σ with safe set [σ_min, σ_max] enters
the **top** of the hierarchy when its absence would take σ out of the extended tangent cone (eq. 18), decided
from the acceleration prior (Algorithm 1, :mod:`uvms.control.activation`). Several set tasks coexist: the
modes (combinations of active set tasks) are tried in priority order and the first one in which every inactive
set task may stay inactive is applied (Moe et al. 2016).

Assumption 1 (Σm_i = nv) is kept by the joint task giving up one joint per active set task:
k = argmin_i |θ_i − θ_C,i| (eq. 26) with the hysteresis θ_δ of eq. 28, chosen only among joints that keep the
hierarchy non-singular (the s_k test of docs/controller.md §7: the higher levels restricted to the base, the
joints outside the joint task and the dropped joints must be invertible), slot by slot for several active set tasks. There may be more set tasks than
the joint task has joints (one limit task per joint of an arm over a posture of two): the modes then hold at most
that many active tasks at once.

When no joint passes the s_k test for a set task (a hull task whose closest point is on the link that carries the
camera: that point moves only with the camera, so no joint moves it while the camera holds still), the
``yielding_task`` level (the camera) gives up the one direction of its value space that the set task needs
instead: a :class:`ReducedTask` of the rows P orthogonal to that direction a, kept while the task still needs
about the same direction (|cos(a, a_kept)| ≥ ``yield_cos``), as eq. 28 keeps its joint. Safety goes before the
camera, as the priorities say.

A hierarchy that turns out singular in an active mode is skipped (logged as a warning; the next mode in order is
tried). A singular *inactive* hierarchy raises: its torque is Algorithm 1's prior, without which no activation can
be decided, and activating a set task because of it would hide the singularity.

The decision itself is compiled (:func:`uvms.control.decision.decide`), one implementation for this class and
for the engine's compiled loop; this class holds the configuration, builds the records the decision takes
(:meth:`SetBasedController.params`), keeps its state (:attr:`SetBasedController.state`) and turns a decision
into a :class:`SetBasedOutput`. A task without a compiled form (one of the user's, in Python) is evaluated here
each period and given to the decision as rows (the §4a difference then gives its J̄̇).
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from uvms import dynamics
from uvms.control.activation import PaperPolicy
from uvms.control.baseline_kernels import reads_dynamics
from uvms.control.compiled import momentum_terms_into, step_output_size
from uvms.control.controller import ControlOutput, HierarchicalComplianceController, Level, gain_matrix
from uvms.control.decision import (
    NO_JOINT,
    OK,
    SINGULAR_INACTIVE,
    YIELDED,
    Controller,
    ControllerState,
    Decision,
    Mode,
    Options,
    Policy,
    SetTasks,
    commit,
    decide,
)
from uvms.control.observer import NO_OBSERVER, DisturbanceObserver
from uvms.control.program import EXTERNAL, HAS, HULL, JOINTS, ExternalRows, TaskProgram, encode_references, \
    encode_tasks, level_offsets
from uvms.control.tasks.base import Task, TaskReference
from uvms.control.tasks.joints import JointTask
from uvms.dynamics.integrator import integrate_configuration
from uvms.errors import ConfigError, SingularityError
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
    skipped_modes: int = 0  # modes whose hierarchy was singular this period (logged, not chosen)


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
        self._yield_level = None
        if self.yielding_task is not None:
            if self.yielding_task not in names or self.yielding_task == self.joint_task:
                raise ConfigError("yielding_task", f"no regular level named {self.yielding_task!r}",
                                  f"one of {[n for n in names if n != self.joint_task]} or None")
            self._yield_level = names.index(self.yielding_task)
        self._controllers: dict = {}
        n = len(self.set_tasks)
        # at most as many set tasks active at once as the joint task has joints to give up
        self._modes = [m for size in range(min(n, joints.dim) + 1) for m in itertools.combinations(range(n), size)]
        self._names = tuple(st.name for st in self.set_tasks)
        self._build_records()
        self.reset()

    # --- the records of the compiled decision ---------------------------------------------------------------------
    def _build_records(self) -> None:
        """The :data:`~uvms.control.decision.Controller` record, the state and the decision's output buffers."""
        model, nv = self.model, self.model.nv
        regular = [lv.task for lv in self.levels]
        set_tasks = [st.task for st in self.set_tasks]
        kinds, args, joint_list, floats, external = encode_tasks(model, regular)
        set_kinds, set_args, set_joints, set_floats, set_external = encode_tasks(model, set_tasks)
        self._external_tasks = [("level", i) for i in external] + [("set", i) for i in set_external]
        dims = [t.dim for t in regular]
        offsets = level_offsets(dims)
        K = np.zeros((nv, nv))
        D = np.zeros((nv, nv))
        for i, lv in enumerate(self.levels):
            a, b = offsets[i], offsets[i + 1]
            K[a:b, a:b] = gain_matrix(lv.stiffness, lv.task.dim, f"levels[{i}].stiffness") if hasattr(
                lv, "stiffness") else 0.0
            D[a:b, a:b] = gain_matrix(lv.damping, lv.task.dim, f"levels[{i}].damping") if hasattr(
                lv, "damping") else 0.0
        n_external = sum(t.dim for t in regular if t.compiled(model) is None) + len(set_external)
        self._external = None
        if n_external:
            self._external = ExternalRows(np.zeros((n_external, nv)), np.zeros((n_external, nv)),
                                          np.zeros((n_external, nv)), np.zeros(n_external), np.zeros(n_external),
                                          np.full(n_external, np.nan))
        hull = HAS if HULL in kinds or HULL in set_kinds else None
        exact = self.jbar_dot == "exact" and not model.has_current and self._external is None
        self.program = TaskProgram(kinds, args, joint_list, floats, offsets, K, D, float(self.fd_step), bool(exact),
                                   float(self.singular_value_bound), hull, self._external)
        self._level_kinds = kinds
        # the set tasks: a hull task's floats after the regular ones' offsets are its own; EXTERNAL rows follow
        # the regular levels' EXTERNAL rows
        n_regular_external = n_external - len(set_external)
        table = np.full((n, 5), np.nan) if (n := len(self.set_tasks)) else np.zeros((0, 5))
        task_args = np.array(set_args, dtype=np.int64)
        for i, st in enumerate(self.set_tasks):
            centre = getattr(st.task, "center_m", None)
            if centre is not None:
                table[i, 0:3] = centre
            table[i, 3], table[i, 4] = st.lower, st.upper
            if set_kinds[i] == JOINTS:
                task_args[i] = set_joints[set_args[i]]
            elif set_kinds[i] == EXTERNAL:
                task_args[i] += n_regular_external
        p = self.policy
        family, look_ahead, tolerance, hysteresis, dwell = p.parameters
        modes = np.full((len(self._modes), max(n, 1)), -1, dtype=np.int64)
        for m, mode in enumerate(self._modes):
            modes[m, :len(mode)] = mode
        self.sets = SetTasks(
            set_kinds, task_args, table, set_floats, *self._set_gains(), Policy(int(family), float(look_ahead),
                                                                                float(tolerance), float(hysteresis),
                                                                                float(dwell), float(p.blend_time_s)),
            Options(float(self.theta_delta_rad), float(self.swap_tolerance), float(self.swap_relative),
                    float(self.yield_cos)),
            modes, np.array([len(m) for m in self._modes], dtype=np.int64), int(self._joint_level),
            -1 if self._yield_level is None else int(self._yield_level), HAS if HULL in set_kinds else None)
        obs = self.observer
        baseline = self._baseline()
        self._params = Controller(model.arrays, self.program, baseline, self.sets,
                                  NO_OBSERVER if obs is None else obs.parameters, reads_dynamics(baseline))
        if obs is not None:
            observer, flags = obs.state, obs.flags
        else:
            observer, flags = np.zeros((5, nv)), np.zeros(2)
        self.state = ControllerState(_new_mode(n), _new_mode(n), observer, flags, np.zeros_like(observer),
                                     np.zeros_like(flags))
        r_max = n + len(self.levels)
        self._decision = Decision(np.zeros(nv), np.full((n, 3), np.nan), np.zeros(n), np.zeros(n), np.ones(1),
                                  np.zeros(1), np.zeros(len(self.levels)), np.zeros(nv), np.zeros(1), np.zeros(2),
                                  np.zeros(step_output_size(nv, r_max)), np.zeros(r_max + 1, dtype=np.int64),
                                  np.zeros(1, dtype=np.int64))

    def _set_gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(stiffness, damping, TPIK's CLIK gains, the OSF's desired inertias) of the set tasks (a baseline's
        subclass gives its own)."""
        n = len(self.set_tasks)
        return (np.array([st.stiffness for st in self.set_tasks], dtype=float).reshape(n),
                np.array([st.damping for st in self.set_tasks], dtype=float).reshape(n), np.ones(n),
                np.full(n, np.nan))

    def _baseline(self):
        """The baseline's parameters record of the hierarchy (None: the compliance law; its type is the baseline's
        kind, :mod:`uvms.control.baseline_kernels`)."""
        return None

    def params(self) -> Controller:
        """The :data:`~uvms.control.decision.Controller` record of the compiled decision."""
        return self._params

    @property
    def external(self) -> ExternalRows | None:
        """The rows of the tasks in Python (None: every task is compiled); :meth:`evaluate_python_tasks` fills
        them each period."""
        return self._external

    def reference_arrays(self, references: Mapping[str, TaskReference] | None):
        """The :data:`~uvms.control.program.References` of the regular hierarchy for a mapping of task names."""
        return encode_references([lv.name for lv in self.levels], self._level_kinds, self.program.offsets,
                                 references)

    def evaluate_python_tasks(self, q, zeta, references) -> None:
        """The rows, values, errors and J̇ζ of the tasks without a compiled form at q (and at q ⊕ ±hζ, for the
        difference of J̄̇), into :attr:`external`."""
        ext = self._external
        if ext is None:
            return
        speed = float(np.linalg.norm(zeta))
        h = self.fd_step / speed if speed > 0.0 else 0.0
        q_plus = integrate_configuration(q, h * zeta) if h else q
        q_minus = integrate_configuration(q, -h * zeta) if h else q
        row = 0
        for kind, i in self._external_tasks:
            task = self.levels[i].task if kind == "level" else self.set_tasks[i].task
            x, J, jdz = task.kinematics(self.model, q, zeta)
            m = task.dim
            ext.rows[row:row + m] = J
            ext.rows_plus[row:row + m] = task.jacobian(self.model, q_plus)
            ext.rows_minus[row:row + m] = task.jacobian(self.model, q_minus)
            ext.jdz[row:row + m] = jdz
            ext.values[row:row + m] = x
            if kind == "level":
                ref = (references or {}).get(task.name)
                ext.errors[row:row + m] = task.error(self.model, q, ref)
            row += m

    # --- state ----------------------------------------------------------------------------------------------------
    def reset(self):
        """Forget the mode, the excluded joints, switch times and any blend in progress (the state's arrays are
        kept: the engine's loop state holds them)."""
        for mode in (self.state.mode, self.state.next):
            _reset_mode(mode)
        if self.observer is not None:
            self.observer.reset()
        else:
            self.state.observer[:] = 0.0
            self.state.observer_flags[:] = 0.0

    def actuated(self, tau_applied) -> None:
        """The generalized force allocated from this period's τ (after saturation), for the observer."""
        if self.observer is not None:
            self.observer.actuated(tau_applied)

    @property
    def active_mode(self) -> tuple[tuple[int, ...], tuple]:
        """(the active set tasks, the plan: per slot the joint given up or the yielded direction as a tuple)."""
        mode = self.state.mode
        k = int(mode.n_active[0])
        plan = tuple(tuple(float(x) for x in mode.directions[s]) if mode.plan[s] == YIELDED else int(mode.plan[s])
                     for s in range(k))
        return tuple(int(i) for i in mode.active[:k]), plan

    @property
    def modes(self) -> list[tuple[int, ...]]:
        """Every mode, in the order they are tried."""
        return list(self._modes)

    def switch_time(self, i: int) -> float:
        """When set task ``i`` last changed state (−inf if never)."""
        return float(self.state.mode.switch_times[i])

    # --- one step ---------------------------------------------------------------------------------------------
    def compute(self, t: float, q, zeta, references: Mapping[str, TaskReference] | None = None) -> SetBasedOutput:
        """The decision of this period (module docstring), kept: τ and what was decided."""
        q = np.ascontiguousarray(q, dtype=float)
        zeta = np.ascontiguousarray(zeta, dtype=float)
        self.evaluate_python_tasks(q, zeta, references)
        out = self._decision
        skipped = int(self.state.mode.skipped[0])
        status = decide(self._params, self.state, self.reference_arrays(references), q, zeta, float(t), out)
        if status != OK:
            raise self.singularity(status, t)
        commit(self._params, self.state)
        n_skipped = int(self.state.mode.skipped[0]) - skipped
        if n_skipped:
            log.warning("t = %.3f s: %d mode(s) skipped, their hierarchy is singular", t, n_skipped)
        return self.output(out, n_skipped)

    def singularity(self, status: int, t: float) -> SingularityError:
        """The error of a decision that found the inactive hierarchy (or every mode left) singular."""
        level, sigma = int(self._decision.problem[0]), float(self._decision.problem[1])
        names = [lv.name for lv in self.levels]
        if status == SINGULAR_INACTIVE:
            error = SingularityError(level, names[level - 1] if level <= len(names) else "?", sigma,
                                     self.singular_value_bound, t)
            log.error("t = %.3f s: the inactive hierarchy is singular (%s); no set task is activated for it", t,
                      error)
            return error.with_note("(in the inactive mode: Algorithm 1's prior is this hierarchy's torque, so no "
                                   "set task is activated for it)")
        return SingularityError(level, "a level of the last mode left", sigma, self.singular_value_bound, t)

    def output(self, out: Decision, skipped: int = 0) -> SetBasedOutput:
        """A decision as a :class:`SetBasedOutput`."""
        nv = self.model.nv
        active, plan = self.active_mode
        k = len(active)
        r = int(out.n_levels[0])
        step = out.step
        names = tuple(self._names[i] for i in active) + tuple(lv.name for lv in self.levels)
        m = 5 * nv + r + 1
        control = ControlOutput(step[0:nv].copy(), names, out.offsets[:r + 1].copy(), step[2 * nv:3 * nv].copy(),
                                step[3 * nv:4 * nv].copy(), step[4 * nv:5 * nv].copy(), step[nv:2 * nv].copy(),
                                step[5 * nv:5 * nv + r].copy(), (), step[m:m + nv].copy(), step[m + nv:m + 2 * nv].copy())
        values = out.set_values
        obs = self.observer
        return SetBasedOutput(
            tau=out.tau.copy(), control=control, active=tuple(self._names[i] for i in active),
            excluded_joints=tuple(e for e in plan if not isinstance(e, tuple)),
            sigma={n: float(values[i, 0]) for i, n in enumerate(self._names)},
            sigma_dot={n: float(values[i, 1]) for i, n in enumerate(self._names)},
            sigma_ddot_prior={n: float(values[i, 2]) for i, n in enumerate(self._names)},  # NaN: not evaluated
            blend=float(out.blend[0]), switched=bool(out.switched[0]),
            yielded=tuple(s for s in range(k) if isinstance(plan[s], tuple)), skipped_modes=skipped,
            tau_ext_estimate=None if obs is None else obs.estimate,
            compensation=None if obs is None else obs.compensation, compensation_frozen=obs is not None and obs.frozen)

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



def _new_mode(n: int) -> Mode:
    mode = Mode(np.full(max(n, 1), -1, dtype=np.int64), np.zeros(1, dtype=np.int64),
                np.full(max(n, 1), NO_JOINT, dtype=np.int64), np.zeros((max(n, 1), 6)),
                np.full(max(n, 1), NO_JOINT, dtype=np.int64), np.zeros((max(n, 1), 6)), np.full(max(n, 1), -math.inf),
                np.full(1, np.nan), np.full(max(n, 1), -1, dtype=np.int64), np.zeros(1, dtype=np.int64),
                np.full(max(n, 1), NO_JOINT, dtype=np.int64), np.zeros((max(n, 1), 6)), np.zeros(1, dtype=np.int64))
    return mode


def _reset_mode(mode: Mode) -> None:
    fresh = _new_mode(mode.active.shape[0])
    for a, b in zip(mode, fresh):
        a[...] = b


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

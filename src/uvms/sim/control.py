"""The controller part: a built-in controller (the compliance hierarchy with set tasks, or a baseline) in the loop.

:func:`control_stage` is the controller's step in compiled code: the set-based decision continued from the mode
applied now, the torque of that mode, the observer's update. When the decision changes anything (a set task in
or out, a joint swapped, a blend, a yielded direction, a singular level) it reports it, and the period's control
runs in Python (:meth:`BuiltinController.decide`), which takes the decision and keeps its bookkeeping.

The part logs its set tasks (σ, σ̇, the acceleration prior, the activity, the excluded joint of each slot, the
blend), σ_min of the levels of its inactive hierarchy, and the observer's estimate τ̂_ext.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from uvms.control.baseline_kernels import controller_parameters
from uvms.control.compiled import HULL, SPHERE
from uvms.control.controller import HierarchicalComplianceController
from uvms.control.observer import APPLIED, ESTIMATE, FROZEN, P_DELIVERED, P_ENABLED, disabled_observer_arrays
from uvms.control.setbased import SetBasedController
from uvms.control.setbased_kernel import CONTINUED, NEEDS_DECISION, set_based_step
from uvms.control.tasks.base import TaskReference
from uvms.control.tasks.distance import SphereDistanceTask
from uvms.control.tasks.hull import HullDistanceTask
from uvms.records import record
from uvms.sim import channels as ch
from uvms.sim.mission import References
from uvms.spatial import jit

TaskProgram = record("TaskProgram", "kinds args joint_list floats offsets K D fd_step exact sigma_bound step",
                     """A hierarchy as the controller kernels take it (:attr:`~uvms.control.
HierarchicalComplianceController.kernel_program`): the task kinds and their arguments, the joint list and the
tasks' floats, the level offsets, the block-diagonal K and D, the central-difference step and whether J̄̇ is
exact, the bound on σ_min, and the controller's (code, parameters) (the compliance law or a baseline's).""")

SetTable = record("SetTable", "table policy floats gains options mode_tasks mode_sizes theta_C joints", """The set
tasks of a set-based controller as its compiled decision takes them (:func:`~uvms.control.setbased_kernel.
set_based_step`): one row per task [kind, centre (3), lower, upper, offset of a hull task's floats], the
policy, the hull tasks' floats, [K, D] per task, [θ_δ, s_k tolerance, relative tolerance, yielding], the modes
in the order they are tried, θ_C and the joints of the joint level.""")

ControlParams = record("ControlParams", "model program sets observer logged_levels", """The controller's
constants: its model's :class:`~uvms.model.vehicle.ModelArrays`, the :data:`TaskProgram` of its inactive
hierarchy, its :data:`SetTable`, its observer's parameters (None: none), and the levels of the inactive
hierarchy whose σ_min is logged.""")

ControlLog = record("ControlLog", "n_set logged_levels observing delivered", """What the controller logs
(whichever runs its step): its number of set tasks, the levels of its inactive hierarchy whose σ_min is logged (−1:
not a level), whether it has an observer (its estimate and freeze flag), and whether the observer's τ is the force
delivered through the actuators' lag (else the allocated one).""")

ControlState = record("ControlState", "switch_times current plan kept observer observer_flags observer_next "
                      "observer_flags_next", """What the controller carries from period to period: when each set
task last changed state, the active tasks and the joints of their plan (−1 padded), the joint each task kept (−1
none, −2 a yielded direction), the observer's state (5 × nv: τ̂_ext, τ_c, p, β, τ) and flags [has a sample,
frozen], and the period's new observer state and flags (committed with the period).""")


@jit
def control_stage(ctl, state, q, zeta, t, io):
    """τ of the period into ``io.tau`` with what the controller logs (``io.set_values``, ``io.set_active``,
    ``io.excluded``, ``io.level_sigma``, ``io.observer``); returns CONTINUED, or NEEDS_DECISION when the mode
    changes (the period's control is then Python's; or None: the controller's step is Python's)."""
    if ctl is None:
        return NEEDS_DECISION
    io.control_in_python[0] = 0.0
    m, p, s = ctl.model, ctl.program, ctl.sets
    program = (p.kinds, p.args, p.joint_list, p.floats, p.offsets, io.x_des, io.pose_des, io.has_position, io.xd,
               io.xdd, p.K, p.D, p.fd_step, p.exact, p.sigma_bound, p.step[0], p.step[1])
    sets = (s.table, s.policy, state.switch_times, s.floats, s.gains, s.options, s.mode_tasks, s.mode_sizes,
            state.current, state.plan, state.kept, s.theta_C, s.joints)
    observer = (ctl.observer, state.observer, state.observer_flags, state.observer_next, state.observer_flags_next)
    status = set_based_step(m.body, m.frames, m.ints, m.current, q, zeta, t, program, io.xd, io.xdd, sets,
                            observer, io.tau, io.set_values, io.level_sigma, io.set_active, io.excluded)
    if status != CONTINUED:
        return status
    io.blend[0] = 1.0
    io.switched[0] = 0.0
    nv = zeta.shape[0]
    if ctl.observer[P_ENABLED] != 0.0:
        for j in range(nv):
            io.observer[j] = state.observer_next[ESTIMATE, j]
        io.observer[nv] = state.observer_flags_next[FROZEN]
    return status


@jit
def control_commit(log, state, io):
    """Keep the period's observer update (made by the compiled stage; a step in Python keeps its own); its
    τ_{k−1} is the force allocated (or delivered) in this period."""
    if not log.observing or io.control_in_python[0] != 0.0:
        return
    state.observer[:, :] = state.observer_next
    # τ_{k−1} of the next update: the force allocated in this period, or the one delivered through the lag
    state.observer[APPLIED, :] = io.applied if log.delivered else io.allocated
    state.observer_flags[:] = state.observer_flags_next


@jit
def control_log(log, io, row, o):
    """The set tasks [σ, σ̇, σ̈_prior, active] each, the excluded joint of each slot and the blend; σ_min of the
    logged levels; the observer's τ̂_ext and its freeze flag."""
    n_set = log.n_set
    for i in range(n_set):
        row[o], row[o + 1], row[o + 2] = io.set_values[i, 0], io.set_values[i, 1], io.set_values[i, 2]
        row[o + 3] = io.set_active[i]
        o += 4
    if n_set > 0:
        for i in range(n_set):
            row[o + i] = io.excluded[i]
        row[o + n_set] = io.blend[0]
        o += n_set + 1
    levels = log.logged_levels
    for j in range(levels.shape[0]):
        row[o + j] = io.level_sigma[levels[j]] if levels[j] >= 0 else np.nan
    o += levels.shape[0]
    if log.observing:
        o = ch.copy_into(row, o, io.observer)
    return o


@dataclass
class ControlStep:
    """What a controller gives for one period: τ (nv) and, for the log, the set-based bookkeeping.

    ``set_values`` (n_set, 3) = [σ, σ̇, σ̈_prior] per set task, ``set_active`` and ``excluded`` (n_set,) the
    activity flags and the excluded joint of each slot (1-based, 0: none), ``blend`` the blend's α, ``switched``
    whether the mode changed in this period, ``sigma_min`` σ_min per level name, ``tau_ext_estimate`` the
    observer's estimate (None: none)."""

    tau: np.ndarray
    set_values: np.ndarray | None = None
    set_active: np.ndarray | None = None
    excluded: np.ndarray | None = None
    blend: float = 1.0
    switched: bool = False
    sigma_min: dict | None = None
    tau_ext_estimate: np.ndarray | None = None
    compensation_frozen: bool = False


@dataclass(eq=False)
class BuiltinController:
    """A built-in controller as a loop part: a :class:`~uvms.control.SetBasedController` (or a baseline's
    set-based form), or a plain :class:`~uvms.control.HierarchicalComplianceController` (or a baseline),
    without set tasks. ``logged_levels`` name the levels whose σ_min is logged (default: every level of the
    inactive hierarchy)."""

    controller: object
    logged_levels: tuple[str, ...] | None = None
    name: str = "controller"

    def __post_init__(self):
        self._first = self.controller
        self.set_based = isinstance(self.controller, SetBasedController)
        tasks = self.controller.set_tasks if self.set_based else ()
        self.set_task_names = tuple(st.name for st in tasks)
        if self.logged_levels is None:
            self.logged_levels = tuple(self.base.level_names)
        self._set_columns()

    def _set_columns(self) -> None:
        self.columns = tuple(ch.set_task_columns(self.set_task_names,
                                                 [SphereDistanceTask.quantity] * len(self.set_task_names))
                             + [f"sigma_min_{n}" for n in self.logged_levels]
                             + (ch.observer_columns(self.base.model.nv - 6) if self.observer is not None else []))

    # --- the controller ---------------------------------------------------------------------------------------
    @property
    def model(self):
        return self.controller.model

    @property
    def observer(self):
        """The controller's momentum observer of τ_ext (None: it has none)."""
        return getattr(self.controller, "observer", None)

    @property
    def base(self) -> HierarchicalComplianceController:
        """The hierarchy of the inactive mode (what the compiled stage starts from)."""
        return self.controller.controller_for((), ()) if self.set_based else self.controller

    def level_index(self, name: str) -> int:
        names = self.base.level_names
        return names.index(name) if name in names else -1

    def reset(self) -> None:
        """Back to the first hierarchy (:meth:`use` may have changed it), its state forgotten."""
        if self.controller is not self._first:
            self.use(self._first)
        reset = getattr(self.controller, "reset", None)
        if reset is not None:
            reset()

    def use(self, controller) -> None:
        """Go on with another hierarchy of the same set tasks and levels (a mission's phase: new gains, a task in
        pose mode); its observer must be this one's."""
        was = self.columns
        obs = self.observer
        self.controller = controller
        self.set_based = isinstance(controller, SetBasedController)
        self._set_columns()
        if self.columns != was or getattr(controller, "observer", None) is not obs:
            raise ValueError("a phase's controller must log what the first one logs, with the same observer")

    def python_state(self) -> dict:
        """The controller's Python state (its hierarchy, the set-based mode), for a snapshot."""
        c = self.controller
        names = ("_active", "_plan", "_kept", "_switch_time", "_blend_from")
        return {"controller": c, "mode": {n: copy.deepcopy(getattr(c, n)) for n in names if hasattr(c, n)}}

    def restore_python_state(self, state: dict) -> None:
        if state["controller"] is not self.controller:
            self.use(state["controller"])
        for name, value in state["mode"].items():
            setattr(self.controller, name, copy.deepcopy(value))

    def freeze_compensation(self, frozen: bool) -> None:
        if self.observer is not None:
            self.observer.freeze(frozen)

    # --- records ----------------------------------------------------------------------------------------------
    @property
    def compiled(self) -> bool:
        """Whether its step runs in :func:`control_stage` (every task and set task has a compiled form)."""
        tasks = self.controller.set_tasks if self.set_based else ()
        return self.base.compiled and all(isinstance(st.task, SphereDistanceTask | HullDistanceTask) for st in tasks)

    def references(self, refs: Mapping[str, TaskReference]) -> References:
        """The references of a mapping of task names, as the compiled stage takes them."""
        return References(*self.base.reference_arrays(refs))

    def route_row(self, task: str | None) -> int:
        """The first reference row of task ``task`` (−1: none, or not a level of the inactive hierarchy)."""
        if task is None or task not in self.base.level_names:
            return -1
        return self.base.reference_rows(task)[0]

    def params(self) -> ControlParams | None:
        """The compiled stage's constants (None: the controller has no compiled form)."""
        if not self.compiled:
            return None
        ctl = self.base
        kinds, args, joint_list, floats, offsets, K, D, fd_step, exact = ctl.kernel_program
        program = TaskProgram(kinds, args, joint_list, floats, offsets, K, D, float(fd_step), bool(exact),
                              float(ctl.singular_value_bound), controller_parameters(ctl))
        observer = self.observer.parameters if self.observer is not None else disabled_observer_arrays(
            ctl.model.nv)[0]
        levels = np.array([self.level_index(n) for n in self.logged_levels], dtype=np.int64)
        return ControlParams(ctl.model.arrays, program, self._set_table(), observer, levels)

    def control_log(self) -> ControlLog:
        obs = self.observer
        return ControlLog(len(self.set_task_names), np.array([self.level_index(n) for n in self.logged_levels],
                                                              dtype=np.int64),
                          obs is not None, obs is not None and obs.applied_force == "delivered")

    def _set_table(self) -> SetTable:
        c = self.controller
        tasks = c.set_tasks if self.set_based else ()
        table, set_floats = [], []
        for st in tasks:
            if isinstance(st.task, HullDistanceTask):  # [HULL, its body's centre or NaN, lower, upper, offset]
                centre = st.task.center_m if st.task.center_m is not None else (math.nan,) * 3
                table.append([HULL, *centre, st.lower, st.upper, len(set_floats)])
                set_floats += st.task.compiled(c.model)[2]
            else:
                table.append([SPHERE, *st.task.center_m, st.lower, st.upper, 0.0])
        policy = c.policy.parameters if self.set_based else (0, 0.0, 0.0, 0.0, 0.0)
        n = len(tasks)
        modes = c.modes if self.set_based else [()]
        mode_tasks = np.full((len(modes), n), -1, dtype=np.int64)
        for m, mode in enumerate(modes):
            mode_tasks[m, :len(mode)] = mode
        gains = np.array([[st.stiffness, st.damping] for st in tasks], dtype=float).reshape(-1, 2)
        options = c.kernel_options() if self.set_based else np.zeros(4)
        theta_C, joints = np.zeros(0), np.zeros(0, dtype=np.int64)
        if self.set_based:
            jt = c.levels[c._joint_level].task
            joints = np.array(jt.joints, dtype=np.int64)
        return SetTable(np.array(table, dtype=float).reshape(-1, 7), np.array(policy, dtype=float),
                        np.array(set_floats + [0.0]), gains, options, mode_tasks,
                        np.array([len(m) for m in modes], dtype=np.int64), theta_C, joints)

    def with_theta_C(self, params: ControlParams, refs: Mapping[str, TaskReference]) -> ControlParams:
        """``params`` with θ_C of the joint task's reference (without one, θ_C is the state's: the active modes
        then run in Python)."""
        if not self.set_based or params is None:
            return params
        ref = refs.get(self.controller.joint_task)
        theta_C = np.zeros(0) if ref is None or ref.position is None else np.asarray(ref.position, dtype=float)
        return params._replace(sets=params.sets._replace(theta_C=theta_C.copy()))

    def new_state(self):
        n = len(self.set_task_names)
        obs = self.observer
        if obs is None:
            _, state, flags = disabled_observer_arrays(self.base.model.nv)
        else:
            state, flags = obs.state, obs.flags
        return ControlState(np.full(n, -math.inf), np.full(n, -1, dtype=np.int64), np.full(n, -1, dtype=np.int64),
                            np.full(n, -1, dtype=np.int64), state, flags, np.zeros_like(state), np.zeros_like(flags))

    def sync_mode(self, state: ControlState) -> None:
        """Copy the mode the Python controller applies now into the compiled stage's state."""
        if not self.set_based:
            return
        c = self.controller
        current, plan, kept = c.mode_state()
        state.current[:] = current
        state.plan[:] = plan
        state.kept[:] = kept
        state.switch_times[:] = [c.switch_time(i) for i in range(len(self.set_task_names))]

    @property
    def compiled_ready(self) -> bool:
        """The compiled stage can continue the controller's mode (no blend in progress, no yielded direction)."""
        return not self.set_based or self.controller.compiled_ready

    # --- the Python step --------------------------------------------------------------------------------------
    def decide(self, t: float, q, zeta, refs: Mapping[str, TaskReference]) -> ControlStep:
        """The period's control in Python: the decision and its bookkeeping, τ and what it logs."""
        out = self.controller.compute(t, q, zeta, refs)
        obs = self.observer
        frozen = obs is not None and obs.frozen
        if not self.set_based:
            return ControlStep(out.tau, sigma_min=dict(zip(out.level_names, out.sigma_min)),
                               tau_ext_estimate=getattr(out, "tau_ext_estimate", None), compensation_frozen=frozen)
        n = len(self.set_task_names)
        values = np.full((n, 3), math.nan)
        active = np.zeros(n)
        excluded = np.zeros(n)
        for i, name in enumerate(self.set_task_names):
            values[i] = out.sigma[name], out.sigma_dot[name], out.sigma_ddot_prior.get(name, math.nan)
            active[i] = float(name in out.active)
        joints = iter(out.excluded_joints)
        c = self.controller
        for slot in range(len(out.active)):  # a slot the yielding task took reads n_joints + 1
            excluded[slot] = len(c.levels[c._joint_level].task.joints) + 1 if slot in out.yielded else \
                next(joints) + 1
        return ControlStep(out.tau, values, active, excluded, float(out.blend), bool(out.switched),
                           dict(zip(out.control.level_names, out.control.sigma_min)), out.tau_ext_estimate, frozen)

    def actuated(self, allocated, delivered) -> None:
        """After a Python step: the observer's τ_{k−1} (the allocated force, or the delivered one)."""
        obs = self.observer
        if obs is not None:
            self.controller.actuated(delivered if obs.applied_force == "delivered" else allocated)

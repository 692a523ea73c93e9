"""The controller part: a built-in controller (the compliance hierarchy with set tasks, a plain hierarchy, or a
baseline) in the loop.

:func:`control_stage` is the controller's step in compiled code: the set-based decision and the torque of the
mode it applies (:func:`uvms.control.decision.decide`), the same kernel that :meth:`~uvms.control.setbased.
SetBasedController.compute` runs. The decision and the observer's update are kept with the period
(:func:`control_commit`). The part logs its set tasks (σ, σ̇, the acceleration prior, the activity, the excluded
joint of each slot, the blend), σ_min of the levels of its regular hierarchy, and the observer's estimate τ̂_ext.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from uvms.control.baseline_kernels import controller_step, reads_dynamics
from uvms.control.compiled import model_terms, step_output_size
from uvms.control.decision import (
    OK,
    YIELDED,
    Controller,
    ControllerState,
    Decision,
    commit_mode,
    observer_actuated,
    plain_decision,
    set_based_decision,
)
from uvms.control.observer import NO_OBSERVER
from uvms.control.program import References
from uvms.control.setbased import SetBasedController, _new_mode
from uvms.control.tasks.base import TaskReference
from uvms.records import by_part, by_type, field_type, is_none, record
from uvms.sim import channels as ch
from uvms.spatial import inlined, jit

ControlLog = record("ControlLog", "n_set logged_levels observing", """What the controller logs (whichever runs its
step): its number of set tasks, the levels of its regular hierarchy whose σ_min is logged (−1: not a level), and
whether it has an observer (its estimate and freeze flag).""")

NEEDS_PYTHON = -1  # the stage's report when the controller's step is Python's (a controller of the user's)


def _python_step(ctl, state, q, zeta, t, refs, decision, in_python):
    return NEEDS_PYTHON


def _plain_step(ctl, state, q, zeta, t, refs, decision, in_python):
    in_python[0] = 0.0
    return plain_decision(ctl, state, refs, q, zeta, decision)


def _set_based_step(ctl, state, q, zeta, t, refs, decision, in_python):
    in_python[0] = 0.0
    return set_based_decision(ctl, ctl.sets, state, refs, q, zeta, t, decision)


def _step_of(ctl, *_):
    """The stage's code for a controller's type: none (its step is Python's), a plain hierarchy, or one with
    set tasks (the decision inlined: one library between the loop and the controller's kernels)."""
    if is_none(ctl):
        return _python_step
    return _plain_step if is_none(field_type(ctl, "sets")) else _set_based_step


@inlined
def control_stage(ctl, state, q, zeta, t, io):
    """τ of the period and what the controller logs, into ``io.decision``
    (:func:`~uvms.control.decision.decide`); returns OK, the decision's error, or NEEDS_PYTHON when the
    controller's step is Python's (``ctl`` None). The step gets the period's references, its decision and the
    flag it clears, not the whole ``io`` (docs/engine.md, "What a period costs")."""
    return _control_step(ctl, state, q, zeta, t, io.refs, io.decision, io.control_in_python)


@by_type(_step_of)
def _control_step(ctl, state, q, zeta, t, refs, decision, in_python):
    """:func:`control_stage`'s kernel, for the controller's type."""


def _no_controller_step(ctl, q, zeta, refs, decision):
    return


@by_part("ctl", absent=_no_controller_step, inline=True)
def controller_step_of(ctl, q, zeta, refs, decision):
    """The step of the controller's hierarchy (below its decision) into ``decision.step``, with the types
    :func:`control_stage` calls it with: typed on its own, it compiles (and caches) apart from the decision
    (:data:`uvms.sim.loop.COMPILE_GROUPS`). Never run."""
    controller_step(ctl.model, model_terms(ctl.model, q, zeta, ctl.dynamics), ctl.program, refs, ctl.baseline, q,
                    zeta, decision.step)


def _no_commit(ctl, state, io):
    return


@by_part("ctl", absent=_no_commit, inline=True)
def control_commit(ctl, state, io):
    """Keep the period's decision and the observer's update; its τ_{k−1} is the force allocated (or delivered)
    in this period (a step in Python keeps its own)."""
    _commit(ctl.observer, state, io.control_in_python, io.allocated, io.applied)


@jit
def _commit(observer, state, in_python, allocated, applied):
    if in_python[0] != 0.0:
        return
    commit_mode(observer, state)
    observer_actuated(observer, state, allocated, applied)


@jit
def control_log(log, d, row, o):
    """The set tasks [σ, σ̇, σ̈_prior, active] each, the excluded joint of each slot and the blend; σ_min of the
    logged levels; the observer's τ̂_ext and its freeze flag (from the period's decision ``d``)."""
    n_set = log.n_set
    for i in range(n_set):
        row[o], row[o + 1], row[o + 2] = d.set_values[i, 0], d.set_values[i, 1], d.set_values[i, 2]
        row[o + 3] = d.active[i]
        o += 4
    if n_set > 0:
        for i in range(n_set):
            row[o + i] = d.excluded[i]
        row[o + n_set] = d.blend[0]
        o += n_set + 1
    levels = log.logged_levels
    for j in range(levels.shape[0]):
        row[o + j] = d.level_sigma[levels[j]] if levels[j] >= 0 else np.nan
    o += levels.shape[0]
    if log.observing:
        o = ch.copy_into(row, o, d.estimate)
        row[o] = d.frozen[0]
        o += 1
    return o


def new_decision(nv: int, n_set: int, n_levels: int) -> Decision:
    """The buffers of one decision (:data:`~uvms.control.decision.Decision`)."""
    r_max = n_set + n_levels
    return Decision(np.zeros(nv), np.full((n_set, 3), np.nan), np.zeros(n_set), np.zeros(n_set), np.ones(1),
                    np.zeros(1), np.full(max(n_levels, 1), np.nan), np.zeros(nv), np.zeros(1), np.zeros(2),
                    np.zeros(step_output_size(nv, r_max)), np.zeros(r_max + 1, dtype=np.int64),
                    np.zeros(1, dtype=np.int64))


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
    set-based form), or a plain :class:`~uvms.control.HierarchicalComplianceController` (or a baseline), without
    set tasks. ``logged_levels`` name the levels whose σ_min is logged (default: every regular level)."""

    controller: object
    logged_levels: tuple[str, ...] | None = None
    name: str = "controller"

    def __post_init__(self):
        self._first = self.controller
        self._state = None
        self._setup()

    def _setup(self) -> None:
        c = self.controller
        self.set_based = isinstance(c, SetBasedController)
        tasks = c.set_tasks if self.set_based else ()
        self.set_task_names = tuple(st.name for st in tasks)
        levels = c.levels
        self.level_names = tuple(lv.name for lv in levels)
        if self.logged_levels is None:
            self.logged_levels = self.level_names
        self._offsets = c.program.offsets if self.set_based else c.offsets
        self.columns = tuple(ch.set_task_columns(self.set_task_names, [st.task.quantity for st in tasks])
                             + [f"sigma_min_{n}" for n in self.logged_levels]
                             + (ch.observer_columns(c.model.nv - 6) if self.observer is not None else []))
        self._params = self._build_params()
        if self._state is None:
            self._state = c.state if self.set_based else self._plain_state()
        elif self.set_based:
            c.state = self._state  # a phase's hierarchy goes on in the same state (its mode, its observer)

    # --- the controller ---------------------------------------------------------------------------------------
    @property
    def model(self):
        return self.controller.model

    @property
    def observer(self):
        """The controller's momentum observer of τ_ext (None: it has none)."""
        return getattr(self.controller, "observer", None)

    def level_index(self, name: str) -> int:
        return self.level_names.index(name) if name in self.level_names else -1

    def reset(self) -> None:
        """Back to the first hierarchy (:meth:`use` may have changed it), its state forgotten."""
        if self.controller is not self._first:
            self.use(self._first)
        reset = getattr(self.controller, "reset", None)
        if reset is not None:
            reset()
        if not self.set_based and self.observer is None:
            self._state.observer[:] = 0.0

    def use(self, controller) -> None:
        """Go on with another hierarchy of the same set tasks and levels (a mission's phase: new gains, a task in
        pose mode), in the same state: the mode and the observer go on from where they are."""
        was = self.columns
        self.controller = controller
        self._setup()
        if self.columns != was:
            raise ValueError("a phase's controller must log what the first one logs")

    def freeze_compensation(self, frozen: bool) -> None:
        if self.observer is not None:
            self.observer.freeze(frozen)

    # --- records ----------------------------------------------------------------------------------------------
    @property
    def compiled(self) -> bool:
        """Whether its step runs in :func:`control_stage` (always, for a built-in controller: tasks in Python are
        evaluated by :meth:`before_control` each period)."""
        return self._params is not None

    @property
    def needs_python(self) -> bool:
        """Whether each period needs Python before the compiled step (tasks of the user's in Python)."""
        return self.set_based and self.controller.external is not None

    def before_control(self, q, zeta, refs) -> None:
        """The rows of the tasks in Python at this period's state."""
        if self.needs_python:
            self.controller.evaluate_python_tasks(q, zeta, refs)

    def _build_params(self) -> Controller | None:
        c = self.controller
        if self.set_based:
            return c.params()
        if not c.compiled:
            return None
        obs = self.observer
        baseline = getattr(c, "baseline", None)
        return Controller(c.model.arrays, c.kernel_program, baseline, None,
                          NO_OBSERVER if obs is None else obs.parameters, reads_dynamics(baseline))

    def params(self) -> Controller | None:
        """The compiled stage's constants (None: a plain hierarchy with a task of the user's: its Python path)."""
        return self._params

    def _plain_state(self) -> ControllerState:
        obs = self.observer
        nv = self.model.nv
        observer, flags = (obs.state, obs.flags) if obs is not None else (np.zeros((5, nv)), np.zeros(2))
        return ControllerState(_new_mode(0), _new_mode(0), observer, flags, np.zeros_like(observer),
                               np.zeros_like(flags))

    def new_state(self) -> ControllerState:
        """The controller's state (the loop holds the very arrays the controller keeps)."""
        return self._state

    def new_decision(self) -> Decision:
        return new_decision(self.model.nv, len(self.set_task_names), len(self.level_names))

    def control_log(self) -> ControlLog:
        return ControlLog(len(self.set_task_names),
                          np.array([self.level_index(n) for n in self.logged_levels], dtype=np.int64),
                          self.observer is not None)

    def references(self, refs: Mapping[str, TaskReference]) -> References:
        """The references of a mapping of task names, as the compiled stage takes them."""
        return self.controller.reference_arrays(refs)

    def route_row(self, task: str | None) -> int:
        """The first reference row of task ``task`` (−1: none, or not a level of the regular hierarchy)."""
        i = self.level_index(task) if task is not None else -1
        return -1 if i < 0 else int(self._offsets[i])

    def python_state(self):
        """What a snapshot keeps of the part besides the loop state (which holds the controller's): the
        hierarchy in use."""
        return self.controller

    def restore_python_state(self, controller) -> None:
        if controller is not self.controller:
            self.use(controller)

    # --- the Python step (the reference loop, and a plain hierarchy of the user's tasks) ----------------------
    def decide(self, t: float, q, zeta, refs: Mapping[str, TaskReference]) -> ControlStep:
        """The period's control through the controller's Python API (its ``compute``, the same kernel where it
        is compiled): τ and what it logs."""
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
            excluded[slot] = c.model.n_joints + 1 if slot in out.yielded else \
                next(joints) + 1
        return ControlStep(out.tau, values, active, excluded, float(out.blend), bool(out.switched),
                           dict(zip(out.control.level_names, out.control.sigma_min)), out.tau_ext_estimate, frozen)

    def actuated(self, allocated, delivered) -> None:
        """After a step in Python: the observer's τ_{k−1} (the allocated force, or the delivered one)."""
        obs = self.observer
        if obs is not None:
            self.controller.actuated(delivered if obs.applied_force == "delivered" else allocated)

    def raise_problem(self, status: int, t: float, decision: Decision) -> None:
        """Raise the error a compiled decision reported (a singular hierarchy)."""
        if self.set_based:
            c = self.controller
            c._decision.problem[:] = decision.problem
            raise c.singularity(status, t)
        from uvms.errors import SingularityError

        level = int(decision.problem[0])
        raise SingularityError(level, self.level_names[level - 1], float(decision.problem[1]),
                               float(self.controller.singular_value_bound), t)



__all__ = ["OK", "YIELDED", "BuiltinController", "ControlLog", "ControlStep", "control_commit", "control_log",
           "control_stage"]

"""One control period of the closed loop in compiled code, and chunks of periods.

A period (zero-order hold) is a fixed sequence of stages, each a part's jitted stage over its named records:

    SENSE       the camera measures the plant and computes its IBVS twist          (:mod:`uvms.sim.camera`)
    REFERENCES  the mission's references of the period, the routed twist added      (:mod:`uvms.sim.mission`)
    CONTROL     the controller's step: the set-based decision continued, τ          (:mod:`uvms.sim.control`)
    ACTUATE     allocation, saturation and the lag: the force the plant gets      (:mod:`uvms.sim.actuation`)
    PLANT       the plant's RK4 substeps under the held force, with contact         (:mod:`uvms.sim.plant`)
    COMMIT      the divergence check, the log row, the event's count, and the period kept

:func:`run_chunk` runs the stages ``first`` … ``last`` of each period until one needs Python. Both loops of
:class:`~uvms.sim.engine.Simulation` go through it: the compiled chunk for the periods in which nothing needs
Python (whole periods), the Python step for the others (one period), which runs the stages around the parts
that are Python's (a controller or a sensor of the user's, a decision that changes the hierarchy, an
error to raise with its message). A stage that cannot finish its period says so, and nothing of the period is
kept: the stages write into the period's :data:`PeriodIO` and the parts' ``next_`` buffers, and only COMMIT
keeps them.

A part that is absent is ``None`` in :data:`LoopParams` (no camera, a controller in Python, no contact, no ramp,
no observer, no lag); numba compiles the loop for the kinds of parts present, so a run compiles only the code of
the parts it has. On a cold cache, two processes compile the loop's kernels (:data:`COMPILE_GROUPS`) before
:func:`run_chunk` itself compiles (:func:`uvms.sim.compiling.compile_loop`).
"""

from __future__ import annotations

import math

from uvms._refcounts import plain_reference_counts
from uvms.records import copy_vector, record
from uvms.sim.actuation import actuation_commit, actuation_log, actuation_stage
from uvms.sim.camera import OK, camera_commit, camera_log, camera_stage
from uvms.sim.channels import copy_into, criteria_met, state_into
from uvms.sim.control import control_commit, control_log, control_stage, controller_step_of
from uvms.sim.mission import mission_log, references_stage
from uvms.sim.plant import plant_commit, plant_log, plant_stage
from uvms.spatial import inlined, jit

SENSE, REFERENCES, CONTROL, ACTUATE, PLANT, COMMIT = range(6)
KEEP_DIVERGED = COMMIT + 1  # as the last stage: COMMIT keeps a diverged period (the Python step, which then raises)
# what a period or a chunk reports (the stages' own codes are mapped to these)
COMPLETED, NEEDS_PYTHON, EVENT, DIVERGED, LOST, RANK_DEFICIENT, CONTROL_PROBLEM = range(7)
SATURATED, CONTROL_STEPS, EVENT_COUNT = range(3)  # entries of the loop's counters

LoopParams = record("LoopParams", "period_s plant camera mission control control_log actuation limits "
                    "python_columns", """The constants of a loop: the control period [s], the parts' parameters
(:data:`~uvms.sim.plant.PlantParams`, :data:`~uvms.sim.camera.CameraParams` or None, :data:`~uvms.sim.mission.
MissionParams`, :data:`~uvms.sim.control.ControlParams` or None when the controller's step is Python's, what the
controller logs (:data:`~uvms.sim.control.ControlLog`), :data:`~uvms.sim.actuation.ActuationParams`), the
divergence limits [m/s, rad/s] and where the columns of the Python parts start in the row (their values are
copied from the state's ``python_columns``).""")

LoopState = record("LoopState", "q zeta counters camera control actuation plant python_columns", """Everything
that changes during a run: the state (q, ζ), the counters [saturated periods, control periods, consecutive periods
meeting the mission's criteria], the parts' states (:data:`~uvms.sim.camera.CameraState` or None, :data:`~uvms.
sim.control.ControlState` or None, :data:`~uvms.sim.actuation.ActuationState`, :data:`~uvms.sim.plant.
PlantState`) and the latest values of the Python parts' log columns.""")

PeriodIO = record("PeriodIO", "features filtered twist twist_rate refs decision control_in_python u applied allocated "
                  "saturated q_next zeta_next stats acc", """What the stages of one period hand each other: the
camera's features, filtered features, twist and its derivative; the period's :data:`~uvms.control.program.
References`; the controller's :data:`~uvms.control.decision.Decision` (τ and its bookkeeping) and whether its step
was Python's; the actuators' command, the applied and the allocated force, the saturation flag; the plant's next
state, its contact state at the period's start and the accumulators.""")


@jit
def run_chunk(loop, state, io, k0, n, rows, first, last):
    """Periods k0 … k0 + n − 1, stages ``first`` … ``last`` of each, while each completes (the rows into
    ``rows``); returns (periods kept, COMPLETED or why the next one stopped, EVENT after the period whose
    criteria held long enough). The compiled chunk runs whole periods (SENSE … COMMIT); the Python step runs
    one period's stages around its Python parts (n = 1). One entry point for both: numba compiles the loop's
    tree of kernels once.

    A period stops (nothing of it kept) with LOST or RANK_DEFICIENT (the camera), CONTROL_PROBLEM (a singular
    hierarchy, or a controller whose step is Python's) or DIVERGED (the plant's next state; COMMIT keeps it then
    all the same when ``last`` is KEEP_DIVERGED: the Python step, which raises). The period is written here, in
    the loop, rather than as a function of the three records: an inlined function with a branch costs a
    reference count for each of their arrays (docs/engine.md, "What a period costs"), every period."""
    m = loop.plant.model
    mission = loop.mission
    for i in range(n):
        k = k0 + i
        t = k * loop.period_s
        if first <= SENSE <= last:
            status = camera_stage(loop.camera, state.camera, m, state.q, k, t, io)
            if status != OK:
                return i, LOST if status == 1 else RANK_DEFICIENT
        if first <= REFERENCES <= last:
            references_stage(mission, loop.camera, t, io)
        if first <= CONTROL <= last:
            if control_stage(loop.control, state.control, state.q, state.zeta, t, io) != 0:
                return i, CONTROL_PROBLEM
        if first <= ACTUATE <= last:
            actuation_stage(loop.actuation, state.actuation, m, state.q, io)
        if first <= PLANT <= last:
            plant_stage(loop.plant, state.plant, state.q, state.zeta, io)
        if first <= COMMIT <= last:
            diverged = _diverged(loop.limits, io.q_next, io.zeta_next)
            if diverged and last < KEEP_DIVERGED:  # (the compiled chunk: Python redoes the period and raises)
                return i, DIVERGED
            row = rows[i]
            write_row(loop, state, io, t, row)
            commit(loop, state, io, t)
            if diverged:
                return i, DIVERGED
            if mission.watch_events:
                met = mission.criteria_columns.shape[0] > 0 and criteria_met(row, mission.criteria_columns,
                                                                              mission.thresholds)
                state.counters[EVENT_COUNT] = state.counters[EVENT_COUNT] + 1 if met else 0
                if state.counters[EVENT_COUNT] > mission.settle_periods:
                    return i + 1, EVENT
    return n, COMPLETED


plain_reference_counts(run_chunk)  # it runs with the GIL held: its arrays' counts need no atomic instruction


@jit
def _diverged(limits, q, zeta):
    """Not finite, or the base speed or any angular or joint rate beyond the limits."""
    finite, speed, rate = state_speeds(q, zeta)
    return not finite or speed > limits[0] or rate > limits[1]


@jit
def state_speeds(q, zeta):
    """(finite, base speed ‖v‖ [m/s], largest rate max|ζ_{3:}|): what the divergence check compares."""
    finite = True
    for j in range(q.shape[0]):
        finite = finite and math.isfinite(q[j])
    rate = 0.0
    for j in range(zeta.shape[0]):
        finite = finite and math.isfinite(zeta[j])
        if j >= 3:
            rate = max(rate, abs(zeta[j]))
    return finite, math.sqrt(zeta[0] ** 2 + zeta[1] ** 2 + zeta[2] ** 2), rate


@inlined
def write_row(loop, state, io, t, row):
    """The period's row: the state at its start, then each part's columns in the loop's order (the mission's
    metrics, the camera, the controller, the actuators, the plant's contact), then the Python parts'. (Calls
    only, no branch or loop of its own or of what it inlines: see :func:`run_chunk`.)"""
    m = loop.plant.model
    o = state_into(row, 0, t, state.q, state.zeta)
    o = mission_log(loop.mission, m, state.q, io.stats, row, o)
    o = camera_log(loop.camera, state.camera, io, t, row, o)
    o = control_log(loop.control_log, io.decision, row, o)
    o = actuation_log(io, row, o)
    o = plant_log(loop.plant, io, row, o)
    copy_into(row, loop.python_columns, state.python_columns)


@inlined
def commit(loop, state, io, t):
    """Keep the period: the parts' new states, the counters, the next (q, ζ). (Calls only, as
    :func:`write_row`.)"""
    camera_commit(loop.camera, state.camera, t, io.decision.switched[0] != 0.0)
    control_commit(loop.control, state.control, io)
    actuation_commit(loop.actuation, state.actuation, io)
    plant_commit(loop.plant, state.plant, io)
    _keep(state.counters, io.saturated, state.q, state.zeta, io.q_next, io.zeta_next)


@jit
def _keep(counters, saturated, q, zeta, q_next, zeta_next):
    """The counters of a kept period, and its next (q, ζ)."""
    counters[SATURATED] += 1 if saturated[0] != 0.0 else 0
    counters[CONTROL_STEPS] += 1
    copy_vector(q, q_next)
    copy_vector(zeta, zeta_next)


# --- the loop's kernels, compiled in two processes (uvms.sim.compiling.compile_loop) -------------------------
def _dynamics_group(loop, state, io, rows, k, t):
    """The kernels of the controller's step, the actuators and the plant, as :func:`run_chunk` calls them."""
    controller_step_of(loop.control, state.q, state.zeta, io.refs, io.decision)
    actuation_stage(loop.actuation, state.actuation, loop.plant.model, state.q, io)
    plant_stage(loop.plant, state.plant, state.q, state.zeta, io)


def _decision_group(loop, state, io, rows, k, t):
    """The kernels of the camera, the references, the controller's decision, the log row and the commit, as
    :func:`run_chunk` calls them (the controller's step among them: see :data:`COMPILE_GROUPS`)."""
    camera_stage(loop.camera, state.camera, loop.plant.model, state.q, k, t, io)
    references_stage(loop.mission, loop.camera, t, io)
    control_stage(loop.control, state.control, state.q, state.zeta, t, io)
    write_row(loop, state, io, t, rows[0])
    commit(loop, state, io, t)


COMPILE_GROUPS = (_dynamics_group, _decision_group)
"""The kernels of :func:`run_chunk` in two groups of about equal compile time, for two processes: the arguments of
each are run_chunk's (``k`` and ``t`` as the period's), and typing a group compiles and caches every kernel its
stages call, which run_chunk's compile then loads. They are typed, never run, nor compiled themselves (their own
code would be optimized with the whole tree below it, which run_chunk does anyway). The first group goes to a
helper process; the second, in the process that runs the loop, types the camera and the references first, and
reaches the controller's step (within the decision) after the helper has compiled it. A stage whose call here
differs from run_chunk's costs a compile of its kernels in run_chunk, never a wrong result."""

"""The mission part: a scenario's task references, its phases and events, and the metrics it logs.

A :class:`Mission` holds the references of its current phase that do not come from a sensor (a pose to hold, θ_C
of the joint task, a velocity offset): each period (:func:`references_stage`) they are copied into the period's
references, the routed sensor outputs are added to them (the camera's ν_c and ν̇_c to its task's velocity and
acceleration references), and a moving pose reference (:class:`PoseRamp`) moves its task's position.

An *event* is the mission's ``criteria`` (logged columns below their thresholds) held for more than
``settle_periods``, watched when ``watch_events``; :meth:`Mission.on_event` says what it means: True ends the run,
False goes on in a new phase. A phase changes the mission's parameters and the parts' state through the
simulation (:meth:`~uvms.sim.engine.Simulation.configure`), never the simulation's parts themselves, so that
:meth:`~uvms.sim.engine.Simulation.reset` brings back the first phase whole.

The mission also logs its metrics: frames' poses against targets (the camera against its docked pose), and an
insertion's probe in its funnel.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from uvms.control.tasks.base import TaskReference
from uvms.dynamics.kernels import frame_pose_kernel
from uvms.geometry.contact import FORCE
from uvms.records import by_part, copy_matrix, copy_vector, record
from uvms.sim import channels as ch
from uvms.spatial import inlined, jit, rotation_about_axis, rotation_log

RampParams = record("RampParams", "level row p0 direction speed_m_s t0_s length_m R0 axis angle_per_m", """A pose
reference that moves (:class:`PoseRamp`): its level and first reference row, the start position p0 and the unit
direction (world), the speed [m/s], the start time [s] and the length [m] of the motion, the start rotation R0
(world) and the turn that goes with it: about the unit ``axis`` (in R0's frame) by ``angle_per_m`` [rad/m] of the
motion. No ramp: level −1 (:data:`NO_RAMP`); the loop compiles one kernel for a mission with a ramp or
without.""")

ProbeParams = record("ProbeParams", "frame T_world_funnel length_m target_force_N seat_body", """An insertion's
probe for the log: ``length_m`` ahead of ``frame`` along its z axis, in a funnel whose pose is ``T_world_funnel``
(x its axis, out of the station); the contact force of body ``seat_body`` against the target force. No probe:
frame −1 (:data:`NO_PROBE`).""")

NO_RAMP = RampParams(-1, -1, np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, np.eye(3), np.array([1.0, 0.0, 0.0]), 0.0)
NO_PROBE = ProbeParams(-1, np.eye(4), 0.0, 0.0, 0)

MissionParams = record("MissionParams", "refs route_row ramp target_frames targets probe criteria_columns "
                       "thresholds settle_periods watch_events", """The mission's constants in the current phase:
its :data:`~uvms.control.program.References` (None: the controller takes no compiled references, a controller in Python), the first
reference row of the task the camera's twist is routed to (−1: none), a :data:`RampParams` (:data:`NO_RAMP`:
none), the frames whose pose the log compares with ``targets`` (4 × 4 each), a :data:`ProbeParams`
(:data:`NO_PROBE`: none), and the
event: the logged columns, their thresholds, the periods they must hold, and whether events are watched.""")


@jit
def ramp_state(ramp, t):
    """(position (3), rotation (3 × 3), twist in the task frame (6)) of a pose ramp at time t: p0 + s·dir and
    R0 exp(s κ [a]×) with s = clip(speed·(t − t0), 0, length), κ the angle per metre and a the axis; moving
    (twist ≠ 0) while 0 ≤ s < length: v = Rᵀ dir · speed, ω = a κ speed (the axis is fixed in the moving frame)."""
    s = min(max(ramp.speed_m_s * (t - ramp.t0_s), 0.0), ramp.length_m)
    moving = t >= ramp.t0_s and s < ramp.length_m
    R = ramp.R0 @ rotation_about_axis(ramp.axis, s * ramp.angle_per_m)
    p = np.empty(3)
    twist = np.zeros(6)
    for r in range(3):
        p[r] = ramp.p0[r] + s * ramp.direction[r]
    if moving:
        for c in range(3):
            v = 0.0
            for r in range(3):
                v += R[r, c] * ramp.direction[r]
            twist[c] = ramp.speed_m_s * v
            twist[3 + c] = ramp.speed_m_s * ramp.angle_per_m * ramp.axis[c]
    return p, R, twist


@inlined
def references_stage(mission, cam, t, io):
    """The period's references into ``io.refs``: the phase's, plus the camera's
    twist and its derivative on the routed task's rows, the ramp's position and velocity on its task's (none
    without compiled references: a controller in Python takes them by task name). Each kernel gets the arrays
    it reads and writes, not the period's ``io`` (docs/engine.md, "What a period costs")."""
    _references(mission.refs, mission, cam, t, io)


def _no_references(refs, mission, cam, t, io):
    return


@by_part("refs", absent=_no_references, inline=True)
def _references(refs, mission, cam, t, io):
    """:func:`references_stage` with the phase's references ``refs`` (None: nothing to do)."""
    _copy_references(io.refs, refs)
    route_twist(cam, mission.route_row, io)
    apply_ramp(mission.ramp, t, io.refs)


@jit
def _copy_references(out, refs):
    """The phase's references into ``out`` (element by element: a slice assignment checks the two sides'
    overlap, reference counts and all, at several times the copy's cost)."""
    copy_vector(out.x_des, refs.x_des)
    copy_vector(out.has_position, refs.has_position)
    copy_vector(out.xd, refs.xd)
    copy_vector(out.xdd, refs.xdd)
    pose, pose_des = out.pose_des, refs.pose_des
    for lvl in range(pose_des.shape[0]):
        copy_matrix(pose[lvl], pose_des[lvl])


def _no_twist(cam, row, io):
    return


@by_part("cam", absent=_no_twist, inline=True)
def route_twist(cam, row, io):
    """The camera's twist and its derivative added to the routed task's velocity and acceleration references."""
    _add_twist(row, io.twist, io.twist_rate, io.refs)


@jit
def _add_twist(row, twist, twist_rate, refs):
    if row < 0:
        return
    for j in range(6):
        refs.xd[row + j] += twist[j]
        refs.xdd[row + j] += twist_rate[j]


@jit
def apply_ramp(ramp, t, refs):
    """The ramp's pose into its level's, its twist added to the level's rows (of the period's ``refs``)."""
    if ramp.level < 0:
        return
    p, R, twist = ramp_state(ramp, t)
    for r in range(3):
        refs.pose_des[ramp.level, r, 3] = p[r]
        for c in range(3):
            refs.pose_des[ramp.level, r, c] = R[r, c]
    for r in range(6):
        refs.xd[ramp.row + r] += twist[r]


@jit
def mission_log(mission, model, q, stats, row, o):
    """The frames' poses against their targets, then the probe: its tip in the funnel frame (axial, across,
    radial) and |the seat's contact force − the target force| (``stats``: the contact state, one row per body)."""
    for i in range(mission.target_frames.shape[0]):
        o = ch.frame_pose_into(row, o, model.body, model.frames, model.ints, q, mission.target_frames[i],
                               mission.targets[i])
    return probe_log(mission.probe, model, q, stats, row, o)


@jit
def probe_log(probe, model, q, stats, row, o):
    """The probe's tip in the funnel frame (axial, across, radial) and |the seat's force − the target force|."""
    if probe.frame < 0:
        return o
    R, pf = frame_pose_kernel(model.body, model.frames, model.ints, q, probe.frame)
    T = probe.T_world_funnel
    d = np.empty(3)
    for c in range(3):
        d[c] = 0.0
        for r in range(3):
            d[c] += T[r, c] * (pf[r] + probe.length_m * R[r, 2] - T[r, 3])
    row[o], row[o + 1], row[o + 2] = d[0], d[1], d[2]
    row[o + 3] = math.sqrt(d[1] ** 2 + d[2] ** 2)
    s = probe.seat_body
    force = math.sqrt(stats[s, FORCE] ** 2 + stats[s, FORCE + 1] ** 2 + stats[s, FORCE + 2] ** 2)
    row[o + 4] = abs(force - probe.target_force_N)
    return o + 5


def own_rates(reference: TaskReference | None, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(ẋ^d, ẍ^d) of a task's reference, zeros where it has none: what a ramp's own twist is added to."""
    zero = np.zeros(dim)
    if reference is None:
        return zero, zero.copy()
    velocity = zero if reference.velocity is None else np.asarray(reference.velocity, dtype=float)
    acceleration = zero if reference.acceleration is None else np.asarray(reference.acceleration, dtype=float)
    return velocity.copy(), acceleration.copy()


@dataclass(frozen=True, eq=False)
class PoseRamp:
    """A pose reference that moves: the pose ``T0`` (4×4, world) translated by s·``direction`` (world, unit) with
    s = clip(``speed_m_s``·(t − ``t0_s``), 0, ``length_m``) and, with ``R1``, turned from T0's rotation to R1 in
    proportion (about the fixed axis of R0ᵀR1); the twist of that motion is the velocity reference (in the moving
    reference's frame, the task's frame at x̃ = 0) while it moves."""

    task: str
    T0: np.ndarray
    direction: np.ndarray
    speed_m_s: float
    t0_s: float
    length_m: float
    R1: np.ndarray | None = None  # the rotation at the end of the motion (None: T0's throughout)

    def params(self, level: int, row: int) -> RampParams:
        d = np.asarray(self.direction, dtype=float)
        T0 = np.asarray(self.T0, dtype=float)
        R0 = T0[:3, :3].copy()
        axis, angle_per_m = np.array([1.0, 0.0, 0.0]), 0.0
        if self.R1 is not None and self.length_m > 0.0:
            phi = rotation_log(R0.T @ np.asarray(self.R1, dtype=float))
            angle = float(np.linalg.norm(phi))
            if angle > 0.0:
                axis, angle_per_m = phi / angle, angle / float(self.length_m)
        return RampParams(int(level), int(row), T0[:3, 3].copy(), d.copy(), float(self.speed_m_s),
                          float(self.t0_s), float(self.length_m), R0, axis, angle_per_m)

    def reference(self, t: float) -> TaskReference:
        p, R, twist = ramp_state(self.params(0, 0), float(t))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        return TaskReference(T, twist, np.zeros(6))


@dataclass(frozen=True)
class FrameTarget:
    """A frame whose pose the mission logs against a target pose (columns ``<name>_x_m`` …
    ``<name>_attitude_error_deg``)."""

    name: str
    frame: int
    T_world_target: np.ndarray


@dataclass(frozen=True)
class Probe:
    """The probe of an insertion, for the log (:data:`ProbeParams`)."""

    frame: int
    length_m: float
    T_world_funnel: np.ndarray
    seat_body: int
    target_force_N: float


@dataclass(eq=False)
class Mission:
    """A scenario's references, phases, events and metrics (module docstring).

    ``references`` map task names to the :class:`~uvms.control.tasks.base.TaskReference` of the current phase;
    the camera's twist is added to its routed task's. ``criteria`` map logged columns to thresholds; the event
    holds once they all stay below for more than ``settle_periods`` periods (watched when ``watch_events``).
    ``ramp``: a moving pose reference. ``targets``: frames logged against target poses; ``probe``: an
    insertion's probe. ``freeze_compensation``: when the phase starts, True freezes the controller's
    compensation of τ̂_ext where it is, False lets it follow the estimate again, None leaves it.

    Subclasses with phases override :meth:`on_event`, and name in :attr:`state_fields` the attributes of their
    own that change with the phase (:meth:`reset` brings back their first values, :meth:`phase_state` copies
    them)."""

    state_fields: ClassVar[tuple[str, ...]] = ()

    references: dict = field(default_factory=dict)
    criteria: Mapping[str, float] = field(default_factory=dict)
    settle_periods: int = 0
    watch_events: bool = False
    event_reason: str = "the mission's criteria held"
    ramp: PoseRamp | None = None
    freeze_compensation: bool | None = None
    targets: tuple[FrameTarget, ...] = ()
    probe: Probe | None = None

    def __post_init__(self):
        self._first_phase = self.phase_state()

    def phase_state(self) -> dict:
        """A copy of what changes with the phase: the references, the criteria, the ramp, … and the subclass's
        :attr:`state_fields`."""
        names = ("references", "criteria", "settle_periods", "watch_events", "event_reason", "ramp",
                 "freeze_compensation") + tuple(self.state_fields)
        return {name: copy.copy(getattr(self, name)) for name in names}

    def restore_phase_state(self, state: dict) -> None:
        for name, value in state.items():
            setattr(self, name, copy.copy(value))

    @property
    def columns(self) -> tuple[str, ...]:
        out = []
        for target in self.targets:
            out += ch.frame_pose_columns(target.name)
        return tuple(out + (ch.probe_columns() if self.probe is not None else []))

    def reset(self) -> None:
        """Back to the first phase (its references, criteria, ramp, … as the mission was built)."""
        self.restore_phase_state(self._first_phase)

    def references_at(self, t: float, routed: Mapping[str, tuple] | None = None) -> dict:
        """The references of period t as a mapping of task names (for a controller in Python): the phase's, the
        ramp's, plus the routed sensor outputs ``routed`` (task → (velocity, acceleration)) added to their
        tasks' velocity and acceleration references."""
        refs = dict(self.references)
        if self.ramp is not None:  # the ramp's pose and twist, the task's own velocity and acceleration added
            ramp = self.ramp.reference(t)
            velocity, acceleration = own_rates(refs.get(self.ramp.task), 6)
            refs[self.ramp.task] = TaskReference(ramp.position, ramp.velocity + velocity,
                                                 ramp.acceleration + acceleration)
        for task, (velocity, acceleration) in (routed or {}).items():
            base = refs.get(task)
            v = velocity if base is None or base.velocity is None else velocity + base.velocity
            a = acceleration if base is None or base.acceleration is None else acceleration + base.acceleration
            refs[task] = TaskReference(None if base is None else base.position, v, a)
        return refs

    def on_event(self, t: float, sim=None) -> bool:
        """The criteria held at time t: True ends the run; False goes on (a new phase, set through ``sim``)."""
        return True

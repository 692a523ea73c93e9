"""The closed-loop engine: one loop for every scenario, in Python and compiled.

One control period (zero-order hold, docs/architecture.md, "Data flow"): sensors measure the plant → the mission
gives the task references of its phase (plus the routed sensor twist) → the controller computes τ → actuation
allocates, saturates and lags it → the plant integrates ``substeps`` RK4 steps of ``dt_s`` under the held force
→ the period is logged through the scenario's :class:`~uvms.sim.channels.LogSpec`, checked for divergence and for
the mission's event.

:meth:`Simulation.step` is that period in Python (the reference loop). :meth:`Simulation.advance` runs chunks of
periods through :func:`uvms.sim.compiled.run_chunk` while nothing needs a decision, whenever every part has a
compiled form; both take the same decisions with the same kernels. :meth:`Simulation.run_for` drives either and
never raises on a failed run: the :class:`Run` says why it ended.

Interrupts (Ctrl-C, SIGTERM) are held while periods run (:meth:`Simulation.run_periods`) and delivered between
them, and between slices of at most ``CHUNK_SUBSTEPS`` RK4 substeps within a period, so a run ends within a few
tens of milliseconds at a period boundary, its state, counts and log in step (:mod:`uvms.interrupts` says why an
interrupt must not land inside a compiled kernel).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uvms.control.tasks.base import TaskReference
from uvms.errors import DivergenceError, UVMSError
from uvms.interrupts import hold_interrupts, interrupt_of, safe_point
from uvms.sim import compiled
from uvms.sim.channels import LogSpec, criteria_met, write_row
from uvms.sim.parts import (
    CHUNK_SUBSTEPS,
    Actuation,
    CameraIBVS,
    Measurement,
    Mission,
    Plant,
    SetBasedPart,
    no_sensor_program,
    no_sensor_state,
)
from uvms.sim.trajectory import Trajectory

CHUNK = 100  # control periods per compiled call at most (Ctrl-C and the progress bar act between calls)
# CHUNK_SUBSTEPS (uvms.sim.parts): RK4 substeps per compiled call at most, so that a tiny dt_s still returns often;
# a period of more substeps runs in Python, whose plant step is interruptible between slices of that many


@dataclass(frozen=True)
class DivergenceLimits:
    """The divergence check: the run fails once the base speed or any angular or joint rate exceeds these."""

    max_speed_m_s: float = 5.0
    max_rate_rad_s: float = 10.0


@dataclass
class Run:
    """The outcome of a run: the log, the final state, why it ended, and the counts the summary reports.

    ``closest_m`` is the smallest distance of the base origin to each sphere set task's centre over every RK4
    substep (the paper's collision measure). ``contact`` holds, per environment body of the plant
    (``contact_bodies``) and then for all of them, the hull's smallest clearance [m] (at every period's start and
    every contact substep), the largest total contact force [N] and the time in contact [s]
    (:meth:`contact_summary`).
    ``setup_time_s`` is the wall time of building and of the first period (any JIT compile or cache load),
    ``wall_time_s`` of the whole run.
    """

    trajectory: Trajectory
    status: str = "ok"
    reason: str = ""
    t_end_s: float = 0.0
    q: np.ndarray | None = None
    zeta: np.ndarray | None = None
    closest_m: dict = field(default_factory=dict)
    contact_bodies: tuple[str, ...] = ()
    contact: np.ndarray = field(default_factory=lambda: np.array([[math.inf, 0.0, 0.0]]))
    set_task_activations: int = 0
    activations_by_task: list = field(default_factory=list)  # per set task, in the controller's order
    excluded_joint_switches: int = 0
    saturated_steps: int = 0
    control_steps: int = 0
    event: bool = False
    wall_time_s: float = 0.0
    setup_time_s: float = 0.0
    scenario: object = None  # the built scenario that ran (set by the scenario layer)
    scene: dict | None = None  # what its figures draw besides the log (scene.json; set by the scenario layer)

    def contact_summary(self) -> tuple[dict, dict]:
        """({"min_hull_clearance_m", "max_contact_force_N", "contact_time_s"} over all bodies (the time: in
        contact with any), the same per body name)."""
        def fields(row):
            return {"min_hull_clearance_m": float(row[0]), "max_contact_force_N": float(row[1]),
                    "contact_time_s": float(row[2])}
        return fields(self.contact[-1]), {name: fields(row) for name, row in zip(self.contact_bodies, self.contact)}

    def real_time_factor(self, period_s: float) -> float:
        """Simulated over wall time for the periods after the first (which carries setup and JIT work)."""
        loop_s = self.wall_time_s - self.setup_time_s
        steps_s = self.t_end_s - period_s
        return steps_s / loop_s if loop_s > 0.0 and steps_s > 0.0 else math.nan


@dataclass(eq=False)
class Simulation:
    """A closed loop assembled from parts; steps it one control period at a time.

    ``sensor`` is a :class:`~uvms.sim.parts.CameraIBVS` or None; ``controller`` a
    :class:`~uvms.sim.parts.SetBasedPart` (or any part with its interface and no ``compiled``: Python only);
    ``log`` the scenario's log; ``q0``, ``zeta0`` the initial state; ``log_dir`` where the log spills the rows
    beyond its in-memory bound (:class:`~uvms.sim.trajectory.Trajectory`; None: the temp dir).
    """

    plant: Plant
    controller: SetBasedPart
    actuation: Actuation
    mission: Mission
    log: LogSpec
    q0: np.ndarray
    zeta0: np.ndarray
    period_s: float
    sensor: CameraIBVS | None = None
    limits: DivergenceLimits = field(default_factory=DivergenceLimits)
    use_compiled: bool = True
    log_dir: str | Path | None = None

    def __post_init__(self):
        self._sigma_names = self.log.sigma_levels
        self._spheres = [(st.name, np.array(st.task.center_m, dtype=float))
                         for st in getattr(self.controller.controller, "set_tasks", ())
                         if getattr(st.task, "center_m", None) is not None]
        self.reset()

    # --- state -------------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial state with an empty log (the parts forget their state)."""
        self.trajectory = Trajectory(self.log.columns, spill_dir=self.log_dir)
        self.run = Run(self.trajectory, q=np.array(self.q0, dtype=float), zeta=np.array(self.zeta0, dtype=float),
                       closest_m={name: math.inf for name, _ in self._spheres},
                       contact_bodies=self.plant.body_names, contact=self.plant.new_accumulators(),
                       activations_by_task=[0] * len(self.controller.set_task_names))
        self.event_count = 0  # consecutive logged periods that met the mission's criteria
        self.k = 0  # the next period
        self._previous_active = np.zeros(len(self.controller.set_task_names))
        self._previous_excluded = 0
        self.controller.reset()
        self.actuation.reset()
        if self.sensor is not None:
            self.sensor.reset()
        self.mission_changed()

    def mission_changed(self) -> None:
        """Read the mission's criteria and references again: at the start, after a phase change, and whenever a
        caller changed them (an agent's action)."""
        columns = self.log.columns
        self._criteria_columns = np.array([columns.index(c) for c in self.mission.criteria], dtype=np.int64)
        self._criteria = np.array(list(self.mission.criteria.values()), dtype=float)
        freeze = getattr(self.mission, "freeze_compensation", None)
        if freeze is not None and hasattr(self.controller, "freeze_compensation"):
            self.controller.freeze_compensation(bool(freeze))
        self._fast = self.compiled_loop() if self.use_compiled else None

    # --- the Python loop body ----------------------------------------------------------------------------------
    def step(self) -> None:
        """Control period k: sense, reference, control, actuate, integrate, log, check.

        The period's row and counts are committed after the plant step, which delivers held interrupts between
        its slices: an interrupted period leaves no trace in the run's log and counts (the parts may have moved
        on; the run ends there). A diverged period is logged, then raises."""
        run, k = self.run, self.k
        t = k * self.period_s
        q, zeta = run.q, run.zeta
        measurement = self.sensor.measure(t, k, q) if self.sensor is not None else Measurement()
        refs = self.mission.references_for(measurement, self.sensor.route if self.sensor is not None else None, t)
        out = self.controller.compute(t, q, zeta, refs)
        if out.switched and self.sensor is not None:
            self.sensor.on_switch()
        u, applied, saturated, allocated = self.actuation.apply(q, out.tau)
        actuated = getattr(self.controller, "actuated", None)
        if actuated is not None:
            actuated(allocated, applied)
        contact = run.contact.copy()
        q_next, zeta_next, path = self.plant.step(q, zeta, applied, t, contact)
        row = np.empty(len(self.log.columns))
        twist = measurement.twist if measurement.twist is not None else np.zeros(6)
        filtered = measurement.features if measurement.features_filtered is None else measurement.features_filtered
        observer = np.zeros(len(zeta) + 1)
        estimate = getattr(out, "tau_ext_estimate", None)
        if estimate is not None:
            observer[:-1] = estimate
            observer[-1] = float(out.compensation_frozen)
        p_star = self.sensor.p_star if self.sensor is not None else np.zeros(0)
        body, frames, ints, _ = self.plant.model.arrays
        write_row(row, self.log.program, self.log.frames, self.log.targets, self.log.params, body, frames, ints, t,
                  q, zeta,
                  np.ascontiguousarray(measurement.features, dtype=float), p_star,
                  np.ascontiguousarray(twist, dtype=float), np.ascontiguousarray(out.set_values, dtype=float),
                  np.ascontiguousarray(out.set_active, dtype=float), np.ascontiguousarray(out.excluded, dtype=float),
                  float(out.blend), np.ascontiguousarray(u, dtype=float), float(saturated),
                  np.array([out.sigma_min.get(name, math.nan) for name in self._sigma_names], dtype=float),
                  np.ascontiguousarray(filtered, dtype=float), observer, self.plant.stats)
        run.contact = contact
        self._count_switches(out.set_active, out.excluded)
        run.saturated_steps += int(saturated)
        run.control_steps += 1
        self.trajectory.append_array(row)
        for name, center in self._spheres:
            run.closest_m[name] = min(run.closest_m[name], compiled.closest_distance(center, q, path))
        self._check_divergence(t + self.period_s, q_next, zeta_next)
        run.q, run.zeta = q_next, zeta_next
        self.k = k + 1
        run.t_end_s = self.k * self.period_s
        if self.mission.watch_events:  # (the compiled chunk counts only then, too)
            self.event_count = self.event_count + 1 if self._criteria_met(row) else 0

    def _criteria_met(self, row) -> bool:
        return len(self._criteria) > 0 and bool(criteria_met(row, self._criteria_columns, self._criteria))

    def _count_switches(self, active, excluded) -> None:
        """Activations of set tasks, and switches of the excluded joint (the first slot: it differs from the last
        one excluded, also across deactivations)."""
        run = self.run
        rising = (active > 0.0) & (self._previous_active == 0.0)
        run.set_task_activations += int(np.sum(rising))
        for i in np.flatnonzero(rising):
            run.activations_by_task[i] += 1
        self._previous_active = np.array(active, dtype=float)
        first = int(excluded[0]) if len(excluded) else 0
        if first:
            run.excluded_joint_switches += int(self._previous_excluded != 0 and first != self._previous_excluded)
            self._previous_excluded = first

    def _check_divergence(self, t, q, zeta):
        finite, speed, rate = compiled.state_speeds(q, zeta)
        lim = self.limits
        if not finite:
            raise DivergenceError(f"t = {t:.3f} s: the state is not finite; lower simulation.dt_s")
        if speed > lim.max_speed_m_s or rate > lim.max_rate_rad_s:
            raise DivergenceError(
                f"t = {t:.3f} s: the simulation diverged (base speed {speed:.3g} m/s, largest rate {rate:.3g} rad/s; "
                f"limits simulation.max_speed_m_s = {lim.max_speed_m_s}, simulation.max_rate_rad_s = "
                f"{lim.max_rate_rad_s})")

    # --- the compiled loop -------------------------------------------------------------------------------------
    def compiled_loop(self) -> dict | None:
        """The constant tuples of :func:`~uvms.sim.compiled.run_chunk` for this loop, or None when a part has no
        compiled form (the loop then runs in Python)."""
        plant = self.plant.compiled
        refs = dict(self.mission.references)
        if self.mission.ramp is not None:  # its pose (the kernel moves the position) and no velocity of its own
            T0, zero = self.mission.ramp.T0, np.zeros(6)
            refs[self.mission.ramp.task] = TaskReference(np.array(T0, dtype=float), zero, zero)
        ctl = self.controller.compiled(refs) if hasattr(self.controller, "compiled") else None
        if plant is None or ctl is None:
            return None
        program, sets = ctl
        if self.sensor is not None:
            sensor = self.sensor.compiled(self.controller.base.reference_rows(self.sensor.route)[0])
        else:
            sensor = no_sensor_program()
        sigma_levels = np.array([self.controller.level_index(n) for n in self._sigma_names], dtype=np.int64)
        ramp = self.mission.ramp
        if ramp is not None:
            level = self.controller.level_index(ramp.task)
            ramp = ramp.program(level, self.controller.base.reference_rows(ramp.task)[0])
        lim = self.limits
        return dict(
            plant=plant, model=self.controller.base.model.arrays, sensor=sensor, program=program,
            ramp=np.zeros(0) if ramp is None else ramp, sets=sets,
            observer=self.controller.observer_arrays(), actuation=self.actuation.compiled(),
            log=(self.log.program, self.log.frames, self.log.targets, self.log.params, sigma_levels),
            checks=(np.array([lim.max_speed_m_s, lim.max_rate_rad_s]), bool(self.mission.watch_events),
                    self._criteria_columns, self._criteria, float(self.mission.settle_periods)),
        )

    def fast_path_ready(self) -> bool:
        """Whether the next periods may run compiled: the controller's mode can be continued (no blend, no yielded
        direction), the actuators and the sensor have their state."""
        return (self._fast is not None and self.controller.compiled_ready and self.actuation.ready
                and (self.sensor is None or self.sensor.ready))

    def advance(self, n_max: int) -> int:
        """Run up to ``n_max`` periods compiled; returns why it stopped (``compiled.COMPLETED``,
        ``NEEDS_PYTHON``: call :meth:`step` next, or ``EVENT``)."""
        run, f = self.run, self._fast
        k0 = self.k
        q, zeta = run.q.copy(), run.zeta.copy()
        rows = np.empty((n_max, len(self.log.columns)))
        if self.sensor is not None:
            sensor_state, noise = self.sensor.compiled_state(), self.sensor.noise_rows(k0, n_max)
        else:
            sensor_state, noise = no_sensor_state(), np.zeros((n_max, 0, 2))
        counters = np.array([float(run.saturated_steps), float(run.control_steps), float(self.event_count)])
        closest = np.array([run.closest_m.get(name, math.inf) for name in self.controller.set_task_names])
        contact = run.contact.copy()
        lag_state = self.actuation.lag_state()
        done, why = compiled.run_chunk(
            k0, n_max, self.period_s, f["plant"], f["model"], f["sensor"], sensor_state, noise, f["program"], f["ramp"],
            self.controller.sets(f["sets"]), f["observer"], f["actuation"], lag_state, f["log"], f["checks"],
            counters, closest, contact, q, zeta, rows)
        if done:
            if self.sensor is not None:
                self.sensor.commit_compiled_state(sensor_state)
            run.saturated_steps, run.control_steps = int(counters[0]), int(counters[1])
            self.event_count = int(counters[2])
            for name, value in zip(self.controller.set_task_names, closest):
                if name in run.closest_m:
                    run.closest_m[name] = float(value)
            run.contact = contact
            run.q, run.zeta = q, zeta
            self.k = k0 + done
            run.t_end_s = self.k * self.period_s
            self.trajectory.extend(rows[:done])
        return why

    # --- driving a run -----------------------------------------------------------------------------------------
    def run_periods(self, n: int, *, fast: bool = True, on_periods: Callable[[int], None] | None = None) -> bool:
        """Advance ``n`` control periods (fewer if the mission's event ends the run); True when it ended so.

        SIGINT and SIGTERM are held meanwhile and delivered at the end of a period or of a compiled chunk (and
        between slices of a long plant step): Ctrl-C raises ``KeyboardInterrupt`` there, with the state and the
        log in step. Raises what the Python step raises (a singular level, divergence, a lost marker);
        :meth:`run_for` turns it into the run's status.
        """
        with hold_interrupts(at_safe_points=True):
            return self._periods(n, fast=fast, on_periods=on_periods)

    def _chunk_periods(self) -> int:
        """Periods per compiled call: at most CHUNK and CHUNK_SUBSTEPS substeps; 0 when one period has more
        substeps (it then runs in Python, interruptible between slices of its plant step)."""
        return min(CHUNK, CHUNK_SUBSTEPS // max(1, self.plant.max_substeps))

    def _periods(self, n: int, *, fast: bool, on_periods: Callable[[int], None] | None) -> bool:
        """The loop of :meth:`run_periods`, with a safe point (:func:`~uvms.interrupts.safe_point`) after every
        compiled chunk and every Python period."""
        end = self.k + n
        chunk = self._chunk_periods()
        fast = fast and chunk > 0
        while self.k < end:
            if fast and self.k > 0 and self.fast_path_ready():
                k_before = self.k
                why = self.advance(min(chunk, end - self.k))
                if on_periods is not None:
                    on_periods(self.k - k_before)
                safe_point()
                if why == compiled.EVENT:
                    if self._event():
                        return True
                    continue
                if why == compiled.COMPLETED or self.k == end:
                    continue
            self.step()
            if on_periods is not None:
                on_periods(1)
            safe_point()
            if self.mission.watch_events and self.event_count > self.mission.settle_periods and self._event():
                return True
        return False

    def _event(self) -> bool:
        """The mission's criteria held: ask the mission (True: the run ends), and count afresh."""
        self.event_count = 0
        if self.mission.on_event(self.k * self.period_s, self):
            self.run.event = True
            return True
        self.mission_changed()
        return False

    def run_for(self, duration_s: float, *, fast: bool = True, progress: Callable[[int], None] | None = None,
                on_first_period: Callable[[], None] | None = None, start: float | None = None) -> Run:
        """Simulate ``duration_s`` from the current state; failures end the run with ``status = "failed"`` and
        the reason (never raises). ``fast=False`` steps every period in Python (the reference loop)."""
        start = time.perf_counter() if start is None else start
        run = self.run
        n_steps = int(round(duration_s / self.period_s))
        try:
            if n_steps > 0 and self.k == 0:  # the setup: interrupts are not held while the kernels compile
                ended = self._periods(1, fast=False, on_periods=None)
                if fast and self._chunk_periods() > 0 and self.fast_path_ready():  # load the compiled chunk now,
                    self.advance(0)  # outside the timed loop
                run.setup_time_s = time.perf_counter() - start
                if on_first_period is not None:
                    on_first_period()
                n_steps -= 1
            else:
                ended = False
            if not ended:
                ended = self.run_periods(n_steps, fast=fast, on_periods=progress)
            run.reason = self.mission.event_reason if ended else "completed the configured duration"
        except UVMSError as exc:
            run.status, run.reason = "failed", f"{type(exc).__name__}: {exc}"
        except np.linalg.LinAlgError as exc:  # e.g. the actuators lose rank in some configuration
            run.status, run.reason = "failed", f"a factorization failed at t = {run.t_end_s:.3f} s: {exc}"
        except (KeyboardInterrupt, SystemError) as exc:  # Ctrl-C, or SIGTERM turned into one (named in its message)
            interrupt = interrupt_of(exc)  # (in the setup, one that came inside a kernel shows as a SystemError)
            if interrupt is None:
                raise
            by = str(interrupt) or "the user (Ctrl-C)"
            run.status, run.reason = "failed", f"interrupted by {by} at t = {run.t_end_s:.3f} s"
        finally:
            run.wall_time_s = time.perf_counter() - start
        return run


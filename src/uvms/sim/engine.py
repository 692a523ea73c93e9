"""The closed-loop engine: one loop for every scenario, compiled wherever the parts allow it.

A :class:`Simulation` is a set of parts — the plant, the sensors (the camera, and any of the user's), the
controller (a built-in one, or the user's), the actuation, the mission — and one loop state (:data:`~uvms.sim.
loop.LoopState`), stepped a control period at a time by the stages of :mod:`uvms.sim.loop`:

* :meth:`Simulation.advance` runs chunks of periods in one compiled call (:func:`~uvms.sim.loop.run_chunk`)
  while nothing needs Python;
* :meth:`Simulation.step` runs one period in Python: the same compiled stages, around the parts that are
  Python's (a controller or a sensor of the user's, a decision that changes the hierarchy, an error to raise with
  its message). The user's parts' results are checked before any kernel reads them (:mod:`uvms.sim.plugins`).

Everything that changes during a run is the loop state and the parts' Python state (the mission's phase, the
random streams, the user's parts' own state): :meth:`Simulation.reset` restores all of it, :meth:`snapshot` and
:meth:`restore` copy it. :meth:`Simulation.run_for` drives a run and never raises on a failed one: the
:class:`Run` says why it ended.

Interrupts (Ctrl-C, SIGTERM) are held while periods run (:meth:`Simulation.run_periods`) and delivered between
them, and between slices of at most ``CHUNK_SUBSTEPS`` RK4 substeps within a period, so a run ends within a few
tens of milliseconds at a period boundary, its state, counts and log in step (:mod:`uvms.interrupts` says why an
interrupt must not land inside a compiled kernel).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uvms.errors import DivergenceError, SingularityError, UVMSError, VisibilityError
from uvms.geometry.contact import ACC_WIDTH, STATS_WIDTH
from uvms.interrupts import hold_interrupts, interrupt_of, safe_point
from uvms.control.tasks.base import TaskReference
from uvms.records import copy_record, restore_record
from uvms.sim import channels as ch
from uvms.sim import loop as L
from uvms.sim.actuation import Actuation
from uvms.sim.camera import CameraIBVS
from uvms.control.program import References
from uvms.sim.control import BuiltinController, ControlLog, ControlStep, new_decision
from uvms.sim.mission import NO_PROBE, NO_RAMP, Mission, MissionParams, ProbeParams, own_rates
from uvms.sim.plant import CHUNK_SUBSTEPS, Plant
from uvms.sim.plugins import PluginController
from uvms.sim.trajectory import Trajectory

CHUNK = 100  # control periods per compiled call at most (Ctrl-C and the progress bar act between calls)
SCENARIO_LOOP = None  # the scenario layer's builder of a scenario's loop (uvms.scenarios.base.scenario_loop)


@dataclass(frozen=True)
class DivergenceLimits:
    """The divergence check: the run fails once the base speed or any angular or joint rate exceeds these."""

    max_speed_m_s: float = 5.0
    max_rate_rad_s: float = 10.0


@dataclass
class Run:
    """The outcome of a run: the log, the final state, why it ended, and the counts the summary reports.

    ``contact`` holds, per environment body of the plant (``contact_bodies``) and then for all of them, the
    hull's smallest clearance [m] (at every period's start and every contact substep), the largest total contact
    force [N] and the time in contact [s] (:meth:`contact_summary`). ``periods_compiled`` and ``periods_python``
    count the control periods each loop ran. ``setup_time_s`` is the wall time of building and of the first
    period (any JIT compile or cache load), ``wall_time_s`` of the whole run.
    """

    trajectory: Trajectory
    status: str = "ok"
    reason: str = ""
    t_end_s: float = 0.0
    q: np.ndarray | None = None
    zeta: np.ndarray | None = None
    contact_bodies: tuple[str, ...] = ()
    contact: np.ndarray = field(default_factory=lambda: np.array([[math.inf, 0.0, 0.0]]))
    saturated_steps: int = 0
    control_steps: int = 0
    periods_compiled: int = 0
    periods_python: int = 0
    event: bool = False
    wall_time_s: float = 0.0
    setup_time_s: float = 0.0
    scenario: object = None  # the built scenario that ran (set by the scenario layer)
    scene: dict | None = None  # what its figures draw besides the log (scene.json; set by the scenario layer)
    camera_frames: list = field(default_factory=list)  # a rendered camera's saved frames [(t_s, PNG bytes)]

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
    """A closed loop assembled from parts (module docstring).

    ``sensors``: at most one :class:`~uvms.sim.camera.CameraIBVS` (compiled) and any :class:`~uvms.sim.plugins.
    PluginSensor` s; ``controller`` a :class:`~uvms.sim.control.BuiltinController` or a :class:`~uvms.sim.
    plugins.PluginController`; ``q0``, ``zeta0`` the initial state; ``log_dir`` where the log spills the rows
    beyond its in-memory bound (:class:`~uvms.sim.trajectory.Trajectory`; None: the temp dir).
    """

    plant: Plant
    controller: BuiltinController | PluginController
    actuation: Actuation
    mission: Mission
    q0: np.ndarray
    zeta0: np.ndarray
    period_s: float
    sensors: Sequence = ()
    limits: DivergenceLimits = field(default_factory=DivergenceLimits)
    use_compiled: bool = True
    log_dir: str | Path | None = None

    def __post_init__(self):
        self.sensors = tuple(self.sensors)
        cameras = [s for s in self.sensors if isinstance(s, CameraIBVS)]
        if len(cameras) > 1:
            raise ValueError("at most one camera sensor of the built-in kind (others may be the user's)")
        self.camera: CameraIBVS | None = cameras[0] if cameras else None
        self.python_sensors = tuple(s for s in self.sensors if not isinstance(s, CameraIBVS))
        self.reference_loop = False  # every period's control in Python (run_for(fast=False))
        self.q0 = np.array(self.q0, dtype=float)
        self.zeta0 = np.array(self.zeta0, dtype=float)
        for sensor in self.python_sensors:
            sensor.discover(self.q0, self.zeta0)
        self._loop_checked = False  # whether the compiled loop was checked for a cold cache (compile_loop)
        self.reset()

    @classmethod
    def from_scenario(cls, scenario, *, controller=None, sensors=(), overrides: Sequence[str] | None = None
                      ) -> Simulation:
        """The loop of a scenario (a packaged name such as ``"station-keeping"``, a scenario file, or a config),
        with ``controller`` (an object of the controller protocol of :mod:`uvms.sim.plugins`) in place of the
        scenario's, and ``sensors`` (objects of the sensor protocol) added to its own. The scenario layer, above
        this one, provides it (importing :mod:`uvms.scenarios`, as ``uvms.Simulation`` does, registers it)."""
        if SCENARIO_LOOP is None:
            raise RuntimeError("Simulation.from_scenario needs the scenarios: use uvms.Simulation, or import "
                               "uvms.scenarios first")
        return SCENARIO_LOOP(scenario, controller=controller, sensors=sensors, overrides=overrides)

    # --- what the loop logs ----------------------------------------------------------------------------------
    @property
    def columns(self) -> tuple[str, ...]:
        """The log's columns: the state, the mission's metrics, the camera, the controller, the actuators, the
        plant's contact, then the Python sensors'."""
        out = ch.state_columns(self.plant.model.n_joints) + list(self.mission.columns)
        if self.camera is not None:
            out += list(self.camera.columns)
        out += list(self.controller.columns) + list(self.actuation.columns) + list(self.plant.columns)
        for sensor in self.python_sensors:
            out += list(sensor.columns)
        return tuple(out)

    @property
    def set_task_names(self) -> tuple[str, ...]:
        return self.controller.set_task_names

    # --- state --------------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial state with an empty log: the mission's first phase, the parts' initial state, the
        random streams from their seeds, the user's parts reset."""
        self.mission.reset()
        self.controller.reset()  # (a built-in one goes back to its first hierarchy)
        for sensor in self.python_sensors:
            sensor.reset()
        self.state = self._new_state()
        self.k = 0
        self.periods = {"compiled": 0, "python": 0}
        self.trajectory = Trajectory(self.columns, spill_dir=self.log_dir)
        self.run = Run(self.trajectory, q=self.state.q, zeta=self.state.zeta, contact_bodies=self.plant.body_names,
                       contact=self.state.plant.acc)
        self.mission_changed()

    def _new_state(self) -> L.LoopState:
        n_python = sum(len(s.columns) for s in self.python_sensors)
        control = self.controller.new_state() if isinstance(self.controller, BuiltinController) else None
        camera = self.camera.new_state() if self.camera is not None else None
        state = L.LoopState(self.q0.copy(), self.zeta0.copy(), np.zeros(3, dtype=np.int64), camera, control,
                            self.actuation.new_state(), self.plant.new_state(), np.zeros(n_python))
        self._io = self._new_io()
        self._rows = np.empty((1, len(self.columns)))  # the Python step's period, as a chunk of one
        self._row = self._rows[0]
        return state

    def _new_io(self) -> L.PeriodIO:
        nv, nq = self.plant.model.nv, self.plant.model.nq
        m = 2 * (self.camera.n_markers if self.camera is not None else 0)
        builtin = isinstance(self.controller, BuiltinController)
        levels = max(len(self.controller.level_names) if builtin else 0, 1)
        decision = self.controller.new_decision() if builtin else new_decision(nv, len(self.set_task_names), 0)
        refs = References(np.zeros(nv), np.zeros((levels, 4, 4)), np.zeros(levels, dtype=np.int64), np.zeros(nv),
                          np.zeros(nv))
        n_bodies = len(self.plant.body_names)
        return L.PeriodIO(np.zeros(m), np.zeros(m), np.zeros(6), np.zeros(6), refs, decision, np.zeros(1),
                          np.zeros(self.actuation.n_actuators), np.zeros(nv), np.zeros(nv), np.zeros(1), np.zeros(nq),
                          np.zeros(nv), np.full((n_bodies, STATS_WIDTH), np.nan), np.zeros((n_bodies + 1, ACC_WIDTH)))

    def snapshot(self) -> dict:
        """A copy of everything that changes during a run (the loop state, the period, the mission's phase, the
        controller's and the sensors' Python state, the random streams); :meth:`restore` puts it back."""
        return {"state": copy_record(self.state), "k": self.k, "mission": self.mission.phase_state(),
                "controller": self.controller.python_state(),
                "camera_rng": None if self.camera is None else copy.deepcopy(self.camera.rng.bit_generator.state),
                "frames": None if self.camera is None or self.camera.frames is None
                else self.camera.frames.python_state(),
                "periods": dict(self.periods)}

    def restore(self, snap: dict) -> None:
        """Go on from a :meth:`snapshot`, with an empty log."""
        if self.camera is not None:  # its pixel noise, of as many periods as the chunks since then asked for
            self.state = self.state._replace(camera=self.state.camera._replace(noise=snap["state"].camera.noise.copy()))
        restore_record(self.state, snap["state"])
        if self.camera is not None:
            self.camera.rng.bit_generator.state = copy.deepcopy(snap["camera_rng"])
            if self.camera.frames is not None:
                self.camera.frames.restore_python_state(snap["frames"])
        self.k = snap["k"]
        self.mission.restore_phase_state(snap["mission"])
        self.controller.restore_python_state(snap["controller"])
        self.periods = dict(snap["periods"])
        self.trajectory = Trajectory(self.columns, spill_dir=self.log_dir)
        self.run = Run(self.trajectory, q=self.state.q, zeta=self.state.zeta, contact_bodies=self.plant.body_names,
                       contact=self.state.plant.acc, t_end_s=self.k * self.period_s)
        self.mission_changed()

    def mission_changed(self) -> None:
        """Read the mission's references, criteria and ramp again: at the start, after a phase change, and
        whenever a caller changed them (an agent's action)."""
        columns = self.columns
        mission = self.mission
        missing = [c for c in mission.criteria if c not in columns]
        if missing:
            raise ValueError(f"the mission's criteria name columns the log does not have: {missing}")
        freeze = mission.freeze_compensation
        if freeze is not None:
            self.controller.freeze_compensation(bool(freeze))
        ctl = self.controller
        refs, route_row, ramp, control = None, -1, NO_RAMP, None
        if isinstance(ctl, BuiltinController):
            base_refs = dict(mission.references)
            if mission.ramp is not None:  # its pose (the stage moves it), the ramp's twist added to the task's own
                own = mission.references.get(mission.ramp.task)
                base_refs[mission.ramp.task] = TaskReference(np.array(mission.ramp.T0, dtype=float),
                                                             *own_rates(own, 6))
                level = ctl.level_index(mission.ramp.task)
                ramp = mission.ramp.params(level, ctl.route_row(mission.ramp.task))
            if ctl.compiled:
                refs = ctl.references(base_refs)
                control = ctl.params()
            route_row = ctl.route_row(self.camera.route) if self.camera is not None else -1
        targets = mission.targets
        probe = mission.probe
        mission_params = MissionParams(
            refs, int(route_row), ramp, np.array([t.frame for t in targets], dtype=np.int64),
            np.array([t.T_world_target for t in targets], dtype=float).reshape(-1, 4, 4),
            NO_PROBE if probe is None else ProbeParams(int(probe.frame), np.array(probe.T_world_funnel, dtype=float),
                                                       float(probe.length_m), float(probe.target_force_N),
                                                       int(probe.seat_body)),
            np.array([columns.index(c) for c in mission.criteria], dtype=np.int64),
            np.array(list(mission.criteria.values()), dtype=float), int(mission.settle_periods),
            bool(mission.watch_events))
        lim = self.limits
        python_start = len(columns) - len(self.state.python_columns)
        control_log = ctl.control_log() if isinstance(ctl, BuiltinController) else _plugin_log(ctl)
        self.params = L.LoopParams(float(self.period_s), self.plant.params(),
                                   None if self.camera is None else self.camera.params(), mission_params, control,
                                   control_log, self.actuation.params(),
                                   np.array([lim.max_speed_m_s, lim.max_rate_rad_s]), int(python_start))

    # --- the Python loop body ---------------------------------------------------------------------------------
    def step(self) -> None:
        """Control period k in Python: the compiled stages around the Python parts (module docstring).

        The period's row and counts are committed at its end, after the plant step, which delivers held
        interrupts between its slices: an interrupted period leaves no trace in the run's log and counts. A
        diverged period is logged, then raises."""
        k, t = self.k, self.k * self.period_s
        p, io, row = self.params, self._io, self._row
        self._frames(k)
        st = self._camera_noise(k, 1) if self.camera is not None else self.state
        io.control_in_python[0] = 0.0
        # as few calls as the Python parts allow (each call of a compiled stage from Python costs some 30 µs)
        routed = []
        ctl = self.controller
        compiled_control = p.control is not None and not self.reference_loop
        python_first = isinstance(ctl, BuiltinController) and ctl.needs_python  # tasks of the user's in Python
        after_sensing = L.CONTROL if compiled_control and not python_first else L.REFERENCES
        last = L.SENSE if self.python_sensors else after_sensing
        status = self._stages(L.SENSE, last)
        if status in (L.LOST, L.RANK_DEFICIENT):
            if status == L.LOST:
                self.camera.explain(st.q, t)
            self.camera.minimum_norm_twist(p.camera, st.camera, st.q, k, t, io)
            status = self._stages(L.REFERENCES, L.REFERENCES if self.python_sensors else after_sensing)
        if self.python_sensors:
            routed = self._python_sensors(t, st)
            self._stages(L.REFERENCES, L.REFERENCES)
            for task, velocity, acceleration in routed:
                self._route_into_arrays(task, velocity, acceleration, io)
        if compiled_control and (self.python_sensors or python_first):
            if python_first:
                ctl.before_control(st.q, st.zeta, self._references(t, io, routed))
            status = self._stages(L.CONTROL, L.CONTROL)
        if status != L.COMPLETED or not compiled_control:  # (a singular hierarchy raises there, with its message)
            self._control_in_python(t, st, io, routed)
        if self.plant.compiled:
            status = self._stages(L.ACTUATE, L.KEEP_DIVERGED)
        else:
            self._stages(L.ACTUATE, L.ACTUATE)
            self.plant.step_python(p.plant, st.plant, st.q, st.zeta, t, io)
            status = self._stages(L.COMMIT, L.KEEP_DIVERGED)
        if io.control_in_python[0] != 0.0 and isinstance(self.controller, BuiltinController):
            self.controller.actuated(io.allocated.copy(), io.applied.copy())
        self.trajectory.append_array(row)
        self.k = k + 1
        self.periods["python"] += 1
        self._sync_run()
        if status == L.DIVERGED:
            self._raise_divergence(t + self.period_s, io.q_next, io.zeta_next)

    def _stages(self, first: int, last: int) -> int:
        """Stages ``first`` … ``last`` of the current period, through the compiled chunk's own entry point;
        returns the period's status (COMPLETED, EVENT, or why it stopped)."""
        return self._run_chunk(self.k, 1, self._rows, first, last)[1]

    def _frames(self, k: int) -> int:
        """A rendered camera's captures and arrivals at period k (:mod:`uvms.sim.frames`); returns the next
        period after k at which it has work (the compiled loop stops there), or a large number."""
        frames = self.camera.frames if self.camera is not None else None
        if frames is None or self.state.camera.active[0] == 0.0:
            return 1 << 62
        if frames.due(k):
            frames.sample(k, self.state.q, self.state.camera)
        return frames.next_stop(k + 1)

    def _camera_noise(self, k: int, n: int) -> L.LoopState:
        camera = self.camera.with_noise(self.state.camera, k, n)
        if camera is not self.state.camera:
            self.state = self.state._replace(camera=camera)
        return self.state

    def _python_sensors(self, t: float, st) -> list:
        """Measure with the user's sensors; their values into the log's Python columns; what they route."""
        routed = []
        o = 0
        for sensor in self.python_sensors:
            outputs = sensor.measure(t, st.q, st.zeta)
            values = sensor.row_values(outputs)
            st.python_columns[o:o + len(values)] = values
            o += len(values)
            route = sensor.routed(outputs)
            if route is not None:
                routed.append(route)
        return routed

    def _route_into_arrays(self, task: str, velocity, acceleration, io) -> None:
        ctl = self.controller
        if not isinstance(ctl, BuiltinController):
            return
        row = ctl.route_row(task)
        if row < 0:
            raise UVMSError(f"a sensor routes its outputs to task {task!r}, which the controller does not have "
                            f"(its levels: {list(ctl.level_names)})")
        for values, target in ((velocity, io.refs.xd), (acceleration, io.refs.xdd)):
            if values is not None:
                target[row:row + len(values)] += values

    def _references(self, t: float, io, routed) -> dict:
        """The period's references by task name, for a controller's step in Python: the mission's, with the
        camera's twist and the user's sensors' routed outputs added."""
        extra: dict[str, list] = {}
        if self.camera is not None and self.state.camera.active[0] != 0.0:
            extra[self.camera.route] = [io.twist.copy(), io.twist_rate.copy()]
        for task, velocity, acceleration in routed:
            sums = extra.setdefault(task, [None, None])
            for i, value in enumerate((velocity, acceleration)):
                if value is not None:
                    sums[i] = value.copy() if sums[i] is None else sums[i] + value
        for sums in extra.values():  # a velocity without an acceleration (or the converse) adds zeros there
            size = len(sums[0] if sums[0] is not None else sums[1])
            sums[:] = [np.zeros(size) if v is None else v for v in sums]
        return self.mission.references_at(t, {task: tuple(sums) for task, sums in extra.items()})

    def _control_in_python(self, t: float, st, io, routed) -> None:
        """The period's control in Python: a built-in controller's decision, or the user's controller."""
        refs = self._references(t, io, routed)
        ctl = self.controller
        if isinstance(ctl, BuiltinController):
            out = ctl.decide(t, st.q, st.zeta, refs)
        else:
            out = ctl.compute(t, st.q, st.zeta, refs)
        io.control_in_python[0] = 1.0
        self._write_control_step(out, io.decision)

    def _write_control_step(self, out: ControlStep, d) -> None:
        d.tau[:] = out.tau
        d.set_values[:] = np.nan if out.set_values is None else out.set_values
        d.active[:] = 0.0 if out.set_active is None else out.set_active
        d.excluded[:] = 0.0 if out.excluded is None else out.excluded
        d.blend[0] = out.blend
        d.switched[0] = 1.0 if out.switched else 0.0
        if isinstance(self.controller, BuiltinController):
            sigma = out.sigma_min or {}
            for j, name in enumerate(self.controller.level_names):
                d.level_sigma[j] = sigma.get(name, math.nan)
        if out.tau_ext_estimate is not None:
            d.estimate[:] = out.tau_ext_estimate
            d.frozen[0] = float(out.compensation_frozen)

    def _sync_run(self) -> None:
        run, st = self.run, self.state
        run.t_end_s = self.k * self.period_s
        run.saturated_steps = int(st.counters[L.SATURATED])
        run.control_steps = int(st.counters[L.CONTROL_STEPS])
        run.periods_compiled, run.periods_python = self.periods["compiled"], self.periods["python"]
        if self.camera is not None and self.camera.frames is not None:
            run.camera_frames = self.camera.frames.stats.images

    def _raise_divergence(self, t, q, zeta):
        finite, speed, rate = L.state_speeds(q, zeta)
        lim = self.limits
        if not finite:
            raise DivergenceError(f"t = {t:.3f} s: the state is not finite; lower simulation.dt_s")
        raise DivergenceError(
            f"t = {t:.3f} s: the simulation diverged (base speed {speed:.3g} m/s, largest rate {rate:.3g} rad/s; "
            f"limits simulation.max_speed_m_s = {lim.max_speed_m_s}, simulation.max_rate_rad_s = "
            f"{lim.max_rate_rad_s})")

    @property
    def event_count(self) -> int:
        return int(self.state.counters[L.EVENT_COUNT])

    # --- the compiled loop ------------------------------------------------------------------------------------
    def fast_path_ready(self) -> bool:
        """Whether the next periods may run compiled: every part has its compiled stage, and none needs Python
        each period (a sensor of the user's, a task of the user's in Python)."""
        return (self.use_compiled and not self.reference_loop and self.params.control is not None
                and not self.python_sensors and self.plant.compiled and not self.controller.needs_python)

    def advance(self, n_max: int) -> int:
        """Run up to ``n_max`` periods compiled; returns why it stopped (``COMPLETED``, ``EVENT``, or another
        code: the next period needs :meth:`step`)."""
        k0 = self.k
        n_max = min(n_max, self._frames(k0) - k0)
        if self.camera is not None:
            self._camera_noise(k0, max(n_max, 1))
        rows = np.empty((n_max, len(self.columns)))
        done, why = self._run_chunk(k0, n_max, rows, L.SENSE, L.COMMIT)
        if done:
            self.trajectory.extend(rows[:done])
            self.k = k0 + done
            self.periods["compiled"] += done
            self._sync_run()
        return why

    def _run_chunk(self, k0: int, n: int, rows: np.ndarray, first: int, last: int) -> tuple[int, int]:
        """:func:`~uvms.sim.loop.run_chunk` on this loop's records. Before its first call: on a cold cache, the
        loop's kernels compile in two processes (:func:`uvms.sim.compiling.compile_loop`). Once per simulation:
        a later phase whose parts differ in kind compiles its loop in this process."""
        if not self._loop_checked:
            from uvms.sim.compiling import compile_loop

            self._loop_checked = True
            compile_loop(self.params, self.state, self._io, self._rows)
        return L.run_chunk(self.params, self.state, self._io, k0, n, rows, first, last)

    # --- driving a run -----------------------------------------------------------------------------------------
    def run_periods(self, n: int, *, fast: bool = True, on_periods: Callable[[int], None] | None = None) -> bool:
        """Advance ``n`` control periods (fewer if the mission's event ends the run); True when it ended so.

        SIGINT and SIGTERM are held meanwhile and delivered at the end of a period or of a compiled chunk (and
        between slices of a long plant step): Ctrl-C raises ``KeyboardInterrupt`` there, with the state and the
        log in step. Raises what the Python step raises (a singular level, divergence, a lost marker, a part of
        the user's); :meth:`run_for` turns it into the run's status.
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
                if why == L.EVENT:
                    if self._event():
                        return True
                    continue
                if why == L.COMPLETED or self.k == end:
                    continue
            self.step()
            if on_periods is not None:
                on_periods(1)
            safe_point()
            mission = self.mission
            if mission.watch_events and self.event_count > mission.settle_periods and self._event():
                return True
        return False

    def _event(self) -> bool:
        """The mission's criteria held: ask the mission (True: the run ends), and count afresh."""
        self.state.counters[L.EVENT_COUNT] = 0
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
        self.reference_loop = not fast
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
            self.reference_loop = False
            run.wall_time_s = time.perf_counter() - start
            self._sync_run()
        return run


def _plugin_log(ctl: PluginController) -> ControlLog:
    return ControlLog(len(ctl.set_task_names), np.zeros(0, dtype=np.int64), False)


__all__ = ["DivergenceError", "DivergenceLimits", "Run", "Simulation", "SingularityError", "VisibilityError"]

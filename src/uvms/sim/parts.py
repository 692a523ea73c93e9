"""The parts of a closed loop: plant, sensors, controller, actuation, mission.

Each part has a Python form (the reference loop of :class:`uvms.sim.engine.Simulation` calls it period by period)
and, for the built-in parts, a ``compiled`` form: the tuple of arrays that :func:`uvms.sim.compiled.run_chunk`
interprets. A part without a compiled form (a user's Python part) returns None there, and the whole loop then
runs in Python, with the same results.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from uvms import dynamics
from uvms.actuators import FirstOrderLag, ThrusterAllocator, actuator_matrix
from uvms.control.baseline_kernels import controller_parameters
from uvms.control.compiled import HULL, SPHERE
from uvms.control.controller import HierarchicalComplianceController
from uvms.control.observer import DisturbanceObserver, disabled_observer_arrays
from uvms.control.setbased import SetBasedController
from uvms.control.tasks.base import TaskReference
from uvms.control.tasks.distance import SphereDistanceTask
from uvms.control.tasks.hull import HullDistanceTask
from uvms.dynamics.integrator import rk4_rollout_path_kernel
from uvms.geometry.contact import (
    ACC_CLEARANCE,
    ACC_WIDTH,
    STATS_WIDTH,
    ContactModel,
    accumulate,
    contact_rollout,
    contact_state,
    contact_state_workspace,
    near_contact,
    no_contact,
    plant_period,
)
from uvms.interrupts import safe_point
from uvms.model.vehicle import VehicleModel
from uvms.sim.compiled import CAMERA_IBVS, NO_SENSOR, ramp_state
from uvms.vision import IBVS, FilteredDerivative, PinholeCamera
from uvms.vision.camera import MIN_DEPTH_M
from uvms.vision.ibvs import low_pass_step

NOISE_BLOCK = 256  # control periods of pixel noise drawn at a time (the stream does not depend on it)
CHUNK_SUBSTEPS = 2000
"""RK4 substeps per call of a compiled kernel at most (about 10-40 ms): held interrupts are delivered between
calls, so a tiny ``dt_s`` still stops within that time (the engine's compiled chunks keep to it too)."""


# --- plant ---------------------------------------------------------------------------------------------------
class ExternalForce(Protocol):
    """A source of external generalized force τ_ext (nv) acting on the plant (contact, a tether, a user's force)."""

    def generalized_force(self, model: VehicleModel, q: np.ndarray, zeta: np.ndarray, t: float) -> np.ndarray:
        """τ_ext at (q, ζ, t), in the convention of τ (base wrench in the base frame, then joint torques)."""


@dataclass(eq=False)
class Plant:
    """The simulated vehicle: its model (quadratic drag, current and parameter errors as the scenario sets
    them), ``substeps`` RK4 steps of ``dt_s`` per control period, the contact with the environment's bodies
    (:class:`~uvms.geometry.contact.ContactModel`), and the external force sources.

    The actuators' force is held over the control period (ZOH). Near contact a period runs in the contact
    substeps, each RK4 stage with its own contact force (:func:`~uvms.geometry.contact.plant_period`). A
    source in ``forces`` is held over each substep, evaluated at its start; a plant with sources has no compiled
    form. :attr:`stats` is the contact state at the start of the last period stepped (what the log records).

    :meth:`step` integrates in slices of at most :data:`CHUNK_SUBSTEPS` substeps with a
    :func:`~uvms.interrupts.safe_point` after each, so that an interrupt held by the engine ends even a period
    of very many substeps within tens of milliseconds (the slices give the same result as one call).
    """

    model: VehicleModel
    dt_s: float
    substeps: int
    forces: Sequence[ExternalForce] = ()
    contact: ContactModel | None = None

    def __post_init__(self):
        self.body_names = () if self.contact is None else self.contact.body_names
        self.stats = np.full((len(self.body_names), STATS_WIDTH), np.nan)

    @property
    def period_s(self) -> float:
        return float(self.dt_s) * int(self.substeps)

    @property
    def contact_program(self) -> tuple:
        """The contact's compiled tuple (:meth:`~uvms.geometry.contact.ContactModel.compiled`)."""
        c = self.contact
        return no_contact(self.model.n_bodies) if c is None else c.compiled(self.period_s)

    @property
    def max_substeps(self) -> int:
        """RK4 substeps of a period at most: the contact substeps when contact forces can act."""
        c = self.contact
        if c is None or not c.enabled or not c.bodies:
            return int(self.substeps)
        return max(int(self.substeps), c.substeps(self.period_s))

    def _workspace(self):
        if getattr(self, "_ws", None) is None:
            self._ws = contact_state_workspace(self.model.n_bodies, self.model.nv)
        return self._ws

    def new_accumulators(self) -> np.ndarray:
        """Per body, then for all of them: [smallest clearance (m), largest contact force (N), time in contact
        (s)] of a run so far (:func:`~uvms.geometry.contact.accumulate`)."""
        acc = np.zeros((len(self.body_names) + 1, ACC_WIDTH))
        acc[:, ACC_CLEARANCE] = np.inf
        return acc

    def step(self, q, zeta, tau, t: float, acc: np.ndarray | None = None):
        """(q, ζ, base positions after each substep) after one control period under the held force τ; the
        period's contact is folded into ``acc`` (:meth:`new_accumulators`)."""
        body, _, ints, vc = self.model.arrays
        q = np.asarray(q, dtype=float)
        zeta = np.asarray(zeta, dtype=float)
        tau = np.asarray(tau, dtype=float)
        acc = self.new_accumulators() if acc is None else acc
        dt, substeps, contact, period = float(self.dt_s), int(self.substeps), self.contact_program, self.period_s
        if not self.forces and self.max_substeps <= CHUNK_SUBSTEPS:
            return plant_period(body, ints, vc, dt, substeps, contact, period, q, zeta, tau, self.stats, acc,
                                self._workspace())
        contact_state(body, ints, contact, q, zeta, self.stats, self._workspace())
        accumulate(acc, self.stats, 0.0)
        near = near_contact(contact, zeta, period, self.stats)
        n = self.max_substeps if near else substeps
        h = period / n if near else dt

        def rollout(q, zeta, force, count):
            if near:
                return contact_rollout(body, ints, vc, contact, q, zeta, force, h, count, acc)
            return rk4_rollout_path_kernel(body, ints, vc, q, zeta, force, h, count)

        path = np.empty((n, 3))
        for first in range(0, n, CHUNK_SUBSTEPS):
            stop = min(first + CHUNK_SUBSTEPS, n)
            if self.forces:
                for s in range(first, stop):
                    total = tau.copy()
                    for source in self.forces:
                        total += source.generalized_force(self.model, q, zeta, t + s * h)
                    q, zeta, path[s:s + 1] = rollout(q, zeta, total, 1)
            else:
                q, zeta, path[first:stop] = rollout(q, zeta, tau, stop - first)
            safe_point()
        return q, zeta, path

    @property
    def compiled(self):
        if self.forces:
            return None
        return (*self.model.arrays, float(self.dt_s), int(self.substeps), self.contact_program)


# --- sensors -------------------------------------------------------------------------------------------------
@dataclass
class Measurement:
    """What the sensors report in one period: image features p (2N), the IBVS twist and its filtered derivative
    (camera frame), and the low-pass filtered features (2N; the raw ones without a filter)."""

    features: np.ndarray = field(default_factory=lambda: np.zeros(0))
    twist: np.ndarray | None = None
    twist_rate: np.ndarray | None = None
    features_filtered: np.ndarray | None = None


@dataclass(eq=False)
class CameraIBVS:
    """The end-effector camera seeing the station's markers, and IBVS of eq. 22 on their features.

    Each period: the camera pose of the plant, the markers projected (a marker leaving the image or coming too
    close raises :class:`~uvms.errors.VisibilityError`), white pixel noise from the run's generator, the twist
    ν_c = λE⁺(p* − p) and its filtered derivative (docs/controller.md §8). ``route`` names the task whose velocity
    and acceleration references receive ν_c and ν̇_c. The noise is drawn from a generator seeded by ``seed`` in
    blocks of periods, the same stream whichever loop runs.

    ``feature_filter_s`` (T_f) low-passes the measured features for the docking criteria (not for IBVS):
    p_f ← a p_f + (1 − a) p with a = exp(−h/T_f), p_f = p at the first sample (0: p_f = p).
    ``integral_gain_per_s2`` (k_I) adds integral action to IBVS, ν_c = λE⁺(p* − p) + k_I E⁺∫(p* − p)dt, the
    integral running only while the twist is not capped (:meth:`~uvms.vision.IBVS.velocity_with_integral`).
    """

    plant_model: VehicleModel
    camera: PinholeCamera
    markers_world: np.ndarray
    ibvs: IBVS
    p_star: np.ndarray
    Z_star: np.ndarray
    derivative_tau_s: float
    pixel_noise_px: float = 0.0
    margin_px: float = 0.0
    frame: str = "camera"
    route: str = "camera"
    seed: int = 0  # of the pixel noise stream
    feature_filter_s: float = 0.0  # T_f of the filtered features [s] (0: none)
    integral_gain_per_s2: float = 0.0  # k_I of the IBVS integral action [1/s²] (0: none)
    active: bool = True  # off: no features (NaN) and no twist (a phase that does without the camera)

    def __post_init__(self):
        self.markers_world = np.ascontiguousarray(self.markers_world, dtype=float)
        self.p_star = np.ascontiguousarray(self.p_star, dtype=float)
        self.Z_star = np.ascontiguousarray(self.Z_star, dtype=float)
        self.derivative = FilteredDerivative(self.derivative_tau_s)
        self._noise_scale = self.camera.noise_scale(self.pixel_noise_px)
        self.reset()

    def reset(self) -> None:
        """Forget the derivative, the filtered features and the integral; restart the noise stream from the seed."""
        self.derivative.reset()
        self.rng = np.random.default_rng(self.seed)
        self._noise = np.zeros((0, len(self.markers_world), 2))
        self._noise_start = 0
        self._t_last: float | None = None  # of the last measurement
        self._extra = np.zeros((2, 2 * len(self.markers_world)))  # [p_f; ∫(p* − p) dt]

    def on_switch(self) -> None:
        """The controller changed its mode: restart the derivative (no kick from the switch)."""
        self.derivative.reset()

    def noise_rows(self, k: int, n: int) -> np.ndarray:
        """Standard-normal pixel noise (n, markers, 2) of periods k … k + n − 1, drawn from the run's generator in
        period order whichever loop asks (periods are asked for in order)."""
        if not self.pixel_noise_px > 0.0:
            return np.zeros((n,) + self._noise.shape[1:])
        while k + n > self._noise_start + len(self._noise):
            keep = self._noise[k - self._noise_start:]
            self._noise_start = k
            self._noise = np.concatenate([keep, self.rng.standard_normal((NOISE_BLOCK,) + keep.shape[1:])])
        return self._noise[k - self._noise_start:k - self._noise_start + n]

    def _observe(self, q, t: float | None = None):
        """The markers seen from the camera pose of the plant at q (raises VisibilityError)."""
        T_wc = dynamics.frame_pose(self.plant_model, q, self.frame)
        return self.camera.observe(T_wc, self.markers_world, t=t, margin_px=self.margin_px)

    def features_at(self, q) -> np.ndarray:
        """The noise-free features p (2N) the camera sees at q (no state changes; raises VisibilityError)."""
        return np.array(self._observe(q).features)

    def measure(self, t: float, k: int, q) -> Measurement:
        if not self.active:
            if self.pixel_noise_px > 0.0:
                self.noise_rows(k, 1)  # the stream stays in period order, as the compiled loop draws it
            off = np.full(2 * len(self.markers_world), np.nan)
            return Measurement(off, None, None, off.copy())
        obs = self._observe(q, t)
        p = obs.features
        if self.pixel_noise_px > 0.0:
            p = self.camera.apply_pixel_noise(np.array(obs.normalized), self._noise_scale,
                                              self.noise_rows(k, 1)[0]).reshape(-1)
        p = np.array(p, dtype=float)
        h = 0.0 if self._t_last is None else t - self._t_last
        filtered = self._extra[0]
        if self._t_last is None or not self.feature_filter_s > 0.0:
            filtered[:] = p
        else:
            low_pass_step(filtered, p, math.exp(-h / self.feature_filter_s))
        if self.integral_gain_per_s2 > 0.0:
            nu_c = self.ibvs.velocity_with_integral(p, self.p_star, obs.depth_m, self.Z_star, self._extra[1], h,
                                                    self.integral_gain_per_s2)
        else:
            nu_c = self.ibvs.velocity(p, self.p_star, obs.depth_m, self.Z_star)
        self._t_last = float(t)
        return Measurement(p, nu_c, self.derivative.update(t, nu_c), filtered.copy())

    @property
    def ready(self) -> bool:
        """The compiled loop continues the derivative from a stored sample (or the camera is off)."""
        return not self.active or self.derivative.state is not None

    def compiled(self, route_row: int) -> tuple:
        ibvs_code, ibvs_floats = self.ibvs.kernel_parameters
        options = np.array([self.feature_filter_s, self.integral_gain_per_s2 / self.ibvs.integral_ratio])
        return (CAMERA_IBVS if self.active else NO_SENSOR, self.plant_model.frame_index(self.frame),
                np.array(self.camera.projection_parameters(self.margin_px, MIN_DEPTH_M)), self.markers_world,
                self._noise_scale, ibvs_code, ibvs_floats, self.p_star, self.Z_star, route_row, options)

    def compiled_state(self) -> tuple:
        """([τ, t of the derivative's last sample, t of the last measurement], the derivative's last sample, its
        estimate, [p_f; ∫(p* − p) dt]): live arrays, but for the times (:meth:`commit_compiled_state`)."""
        if self.derivative.state is None:  # the camera is off (and was never on)
            return np.zeros(3), np.zeros(6), np.zeros(6), self._extra
        t_last, last, estimate = self.derivative.state
        return np.array([self.derivative.tau_s, t_last, self._t_last]), last, estimate, self._extra

    def commit_compiled_state(self, state: tuple) -> None:
        if self.active:
            self.derivative.time_s = state[0][1]
            self._t_last = float(state[0][2])


def no_sensor_program() -> tuple:
    """The ``sensor`` tuple of a loop without a camera (same types as :meth:`CameraIBVS.compiled`)."""
    return (NO_SENSOR, -1, np.zeros(8), np.zeros((0, 3)), np.zeros(2), 0, np.zeros(7), np.zeros(0), np.zeros(0), 0,
            np.zeros(2))


def no_sensor_state() -> tuple:
    return np.zeros(3), np.zeros(6), np.zeros(6), np.zeros((2, 0))


# --- controller ----------------------------------------------------------------------------------------------
@dataclass
class ControlStep:
    """What the controller decided in one period, as the engine logs and counts it."""

    tau: np.ndarray
    set_values: np.ndarray  # (n_set, 3): σ, σ̇, σ̈_prior per set task
    set_active: np.ndarray  # (n_set,) 1.0 where active
    excluded: np.ndarray  # (n_set,) excluded joint per slot, 1-based (0: none; n_joints + 1: the yielding task's)
    blend: float
    switched: bool
    sigma_min: dict  # σ_min per level name of the applied hierarchy
    tau_ext_estimate: np.ndarray | None = None  # r = τ̂_ext of the controller's observer (None: none)
    compensation_frozen: bool = False


class Controller(Protocol):
    """Anything that maps time, state and task references to the generalized force τ. It may also have
    ``actuated(tau_allocated, tau_delivered)`` (told the force allocated in the period, after saturation, and the
    one delivered through the actuators' lag) and
    ``freeze_compensation(frozen)`` (a mission's phase freezes or releases the compensation of τ̂_ext)."""

    set_task_names: tuple[str, ...]

    def reset(self) -> None: ...

    def compute(self, t: float, q, zeta, references: Mapping[str, TaskReference]) -> ControlStep: ...


@dataclass(eq=False)
class SetBasedPart:
    """The set-based hierarchical compliance controller (Section IV, eqs. 26-28) as a loop part. A plain
    :class:`~uvms.control.HierarchicalComplianceController` is wrapped the same way, without set tasks."""

    controller: SetBasedController | HierarchicalComplianceController

    def __post_init__(self):
        self._set_based = isinstance(self.controller, SetBasedController)
        tasks = self.controller.set_tasks if self._set_based else ()
        self.set_task_names = tuple(st.name for st in tasks)

    def reset(self) -> None:
        reset = getattr(self.controller, "reset", None)  # (a plain baseline keeps no state)
        if reset is not None:
            reset()

    @property
    def observer(self) -> DisturbanceObserver | None:
        """The controller's momentum observer of τ_ext (None: it has none, or is a baseline that takes none)."""
        return getattr(self.controller, "observer", None)

    def actuated(self, tau_allocated, tau_delivered=None) -> None:
        """The generalized force allocated in this period (after saturation) and the one delivered through the
        actuators' lag: the observer's τ is the one its ``applied_force`` names."""
        obs = self.observer
        if obs is None:  # nothing to tell a controller without an observer
            return
        if obs.applied_force == "delivered" and tau_delivered is not None:
            self.controller.actuated(tau_delivered)
        else:
            self.controller.actuated(tau_allocated)

    def freeze_compensation(self, frozen: bool) -> None:
        """Hold the compensation of τ̂_ext where it is (True), or let it follow the estimate again (False); for a
        mission's phase such as an insertion, whose contact force must meet the task's compliance."""
        if self.observer is not None:
            self.observer.freeze(frozen)

    @property
    def idle(self) -> bool:
        return not self._set_based or self.controller.idle

    @property
    def compiled_ready(self) -> bool:
        """The compiled chunk can continue the controller's mode (:meth:`SetBasedController.compiled_ready`)."""
        return not self._set_based or self.controller.compiled_ready

    @property
    def base(self) -> HierarchicalComplianceController:
        """The hierarchy of the inactive mode (what the compiled chunk runs)."""
        return self.controller.controller_for((), ()) if self._set_based else self.controller

    def compute(self, t: float, q, zeta, references) -> ControlStep:
        out = self.controller.compute(t, q, zeta, references)
        obs = self.observer
        frozen = obs is not None and obs.frozen
        if not self._set_based:
            return ControlStep(out.tau, np.zeros((0, 3)), np.zeros(0), np.zeros(0), 1.0, False,
                               dict(zip(out.level_names, out.sigma_min)), getattr(out, "tau_ext_estimate", None),
                               frozen)
        n = len(self.set_task_names)
        values = np.full((n, 3), math.nan)
        active = np.zeros(n)
        excluded = np.zeros(n)
        for i, name in enumerate(self.set_task_names):
            values[i] = out.sigma[name], out.sigma_dot[name], out.sigma_ddot_prior.get(name, math.nan)
            active[i] = float(name in out.active)
        joints = iter(out.excluded_joints)
        for slot in range(len(out.active)):  # a slot the yielding task took reads n_joints + 1
            excluded[slot] = len(self.controller.levels[self.controller._joint_level].task.joints) + 1 \
                if slot in out.yielded else next(joints) + 1
        return ControlStep(out.tau, values, active, excluded, float(out.blend), bool(out.switched),
                           dict(zip(out.control.level_names, out.control.sigma_min)), out.tau_ext_estimate, frozen)

    def compiled(self, references: Mapping[str, TaskReference]) -> tuple | None:
        """(program, sets) for :func:`~uvms.sim.compiled.run_chunk`: the inactive mode's program with
        ``references`` as the constant references, and the constant part of the set-based decision
        (:func:`~uvms.control.setbased_kernel.set_based_step`: table, policy, floats, gains, options, modes, θ_C
        and joints of the joint level; :meth:`sets` completes it each chunk); None when a task or a set task has
        no compiled form."""
        ctl = self.base
        if not ctl.compiled:
            return None
        tasks = self.controller.set_tasks if self._set_based else ()
        if any(not isinstance(st.task, SphereDistanceTask | HullDistanceTask) for st in tasks):
            return None
        x_des, pose_des, has_position, xd, xdd = ctl.reference_arrays(references)
        kinds, args, joint_list, floats, offsets, K, D, fd_step, exact = ctl.kernel_program
        program = (kinds, args, joint_list, floats, offsets, x_des, pose_des, has_position, xd, xdd, K, D,
                   float(fd_step), bool(exact), float(ctl.singular_value_bound), *controller_parameters(ctl))
        table, set_floats = [], []
        for st in tasks:
            if isinstance(st.task, HullDistanceTask):  # [HULL, its body's centre or NaN, lower, upper, offset]
                centre = st.task.center_m if st.task.center_m is not None else (math.nan,) * 3
                table.append([HULL, *centre, st.lower, st.upper, len(set_floats)])
                set_floats += st.task.compiled(self.controller.model)[2]
            else:
                table.append([SPHERE, *st.task.center_m, st.lower, st.upper, 0.0])
        policy = self.controller.policy.parameters if self._set_based else (0, 0.0, 0.0, 0.0, 0.0)
        n = len(tasks)
        modes = self.controller.modes if self._set_based else [()]
        mode_tasks = np.full((len(modes), n), -1, dtype=np.int64)
        for m, mode in enumerate(modes):
            mode_tasks[m, :len(mode)] = mode
        gains = np.array([[st.stiffness, st.damping] for st in tasks], dtype=float).reshape(-1, 2)
        options = self.controller.kernel_options() if self._set_based else np.zeros(4)
        theta_C, joints = np.zeros(0), np.zeros(0, dtype=np.int64)
        if self._set_based:
            ct = self.controller
            jt = ct.levels[ct._joint_level].task
            joints = np.array(jt.joints, dtype=np.int64)
            ref = (references or {}).get(ct.joint_task)
            if ref is not None and ref.position is not None:  # (else θ_C is the state's: active modes in Python)
                theta_C = np.asarray(ref.position, dtype=float).copy()
        static = (np.array(table, dtype=float).reshape(-1, 7), np.array(policy, dtype=float),
                  np.array(set_floats + [0.0]), gains, options, mode_tasks,
                  np.array([len(m) for m in modes], dtype=np.int64), theta_C, joints)
        return program, static

    def sets(self, static: tuple) -> tuple:
        """The ``sets`` of :func:`~uvms.control.setbased_kernel.set_based_step` for the next chunk: the constant
        part of :meth:`compiled` with the switch times and the mode applied now."""
        table, policy, floats, gains, options, mode_tasks, mode_sizes, theta_C, joints = static
        n = table.shape[0]
        if self._set_based:
            current, plan, kept = self.controller.mode_state()
        else:
            current = plan = kept = np.zeros(n, dtype=np.int64)
        return (table, policy, self.switch_times(), floats, gains, options, mode_tasks, mode_sizes, current, plan,
                kept, theta_C, joints)

    def observer_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(parameters, state, flags) of the observer for :func:`~uvms.sim.compiled.run_chunk`: the state and
        flags live (the chunk commits into them); "disabled" arrays without an observer."""
        obs = self.observer
        if obs is None:
            return disabled_observer_arrays(self.base.model.nv)
        return obs.parameters, obs.state, obs.flags

    def switch_times(self) -> np.ndarray:
        if not self._set_based:
            return np.zeros(0)
        return np.array([self.controller.switch_time(i) for i in range(len(self.set_task_names))], dtype=float)

    def level_index(self, name: str) -> int:
        """Index of level ``name`` in the inactive hierarchy (−1 if it has none)."""
        names = self.base.level_names
        return names.index(name) if name in names else -1


# --- actuation -----------------------------------------------------------------------------------------------
@dataclass(eq=False)
class Actuation:
    """τ → thruster forces and joint torques (weighted pseudo-inverse, saturation), then an optional first-order
    lag of each actuator: the generalized force B(q)u that reaches the plant."""

    allocator: ThrusterAllocator
    lag: FirstOrderLag | None = None
    period_s: float = 0.01

    def reset(self) -> None:
        if self.lag is not None:
            self.lag.reset()

    def apply(self, q, tau):
        """(u, applied generalized force, any actuator saturated, allocated generalized force B(q)u_sat before
        the lag: what the controller knows it asked for, its observer's τ)."""
        alloc = self.allocator.allocate(q, tau)
        if self.lag is None:
            return alloc.u, alloc.tau_applied, alloc.any_saturated, alloc.tau_applied
        u = self.lag.step(alloc.u, self.period_s)
        return u, actuator_matrix(self.allocator.model, q) @ u, alloc.any_saturated, alloc.tau_applied

    @property
    def ready(self) -> bool:
        return self.lag is None or self.lag.state is not None

    def compiled(self) -> tuple:
        alpha = np.zeros(0) if self.lag is None else self.lag.alpha(self.period_s)
        return (*self.allocator.kernel_parameters, alpha)

    def lag_state(self) -> np.ndarray:
        return np.zeros(0) if self.lag is None else self.lag.state


# --- mission -------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PoseRamp:
    """A pose reference that moves: the pose ``T0`` (4×4, world) translated by s·``direction`` (world, unit) with
    s = clip(``speed_m_s``·(t − ``t0_s``), 0, ``length_m``), and the velocity of that motion as the velocity
    reference (in the frame of ``T0``'s rotation, the task's frame at x̃ = 0) while it moves. Both loops evaluate
    it through :func:`uvms.sim.compiled.ramp_state`."""

    task: str
    T0: np.ndarray
    direction: np.ndarray
    speed_m_s: float
    t0_s: float
    length_m: float

    def program(self, level: int, row: int) -> np.ndarray:
        d = np.asarray(self.direction, dtype=float)
        R = np.asarray(self.T0, dtype=float)[:3, :3]
        return np.array([level, row, *np.asarray(self.T0)[:3, 3], *d, self.speed_m_s, self.t0_s, self.length_m,
                         *(R.T @ d)], dtype=float)

    def reference(self, t: float) -> TaskReference:
        p, v = ramp_state(self.program(0, 0), float(t))
        T = np.array(self.T0, dtype=float)
        T[:3, 3] = p
        return TaskReference(T, np.concatenate([v, np.zeros(3)]), np.zeros(6))


@dataclass(eq=False)
class Mission:
    """A scenario's references, phases and events.

    ``references`` are the task references of the current phase that do not come from a sensor (a pose to hold,
    θ_C of the joint task, a velocity offset); the task that the sensor routes its twist to
    (:attr:`CameraIBVS.route`) receives ν_c and ν̇_c on top of its references. An *event* is ``criteria`` — logged
    columns below their thresholds — held for more than ``settle_periods``, watched when ``watch_events``;
    :meth:`on_event` says what it means (True, the default: the run ends). Subclasses add phases by changing
    ``references`` (and the criteria, the ramp, the simulation's parts) in :meth:`on_event` and returning False.
    ``ramp`` is a moving pose reference (:class:`PoseRamp`) that replaces its task's references.

    ``freeze_compensation``: when the phase starts (and whenever :meth:`~uvms.sim.engine.Simulation.
    mission_changed` is called), True freezes the controller's compensation of τ̂_ext where it is, False lets it
    follow the estimate again, None leaves it as it is. An insertion phase sets True as contact begins, so that
    the task's compliance meets the contact force instead of the compensation cancelling it.
    """

    references: dict = field(default_factory=dict)
    criteria: Mapping[str, float] = field(default_factory=dict)
    settle_periods: int = 0
    watch_events: bool = False
    event_reason: str = "the mission's criteria held"
    ramp: PoseRamp | None = None
    freeze_compensation: bool | None = None  # this phase freezes (True) or releases (False) the compensation

    def references_for(self, measurement: Measurement, route: str | None, t: float = 0.0) -> dict:
        """The references of this period (time t): the phase's, the ramp's, plus the routed sensor twist."""
        refs = dict(self.references)
        if self.ramp is not None:
            refs[self.ramp.task] = self.ramp.reference(t)
        if route is not None and measurement.twist is not None:
            base = refs.get(route)
            velocity = measurement.twist if base is None or base.velocity is None else measurement.twist + base.velocity
            acceleration = (measurement.twist_rate if base is None or base.acceleration is None
                            else measurement.twist_rate + base.acceleration)
            refs[route] = TaskReference(None if base is None else base.position, velocity, acceleration)
        return refs

    def on_event(self, t: float, sim=None) -> bool:
        """The criteria held at time t: True ends the run; False goes on (a new phase, which may change the
        simulation's parts: its controller, its sensor)."""
        return True

"""The docking case study (the paper's Sections V-VI): build the scenario and run it.

The AIAUV starts a few metres from a docking station, holds a C-shape (joint task), and is guided by IBVS of four
markers seen by its end-effector camera (camera task, velocity reference, K_c = 0). A spherical obstacle near
the base's path is avoided by the set-based obstacle task, which enters the top of the hierarchy through the
acceleration-prior activation; the joint task then gives up one joint (eqs. 26-28).

One control period (ZOH, ARCHITECTURE.md "data flow"): camera projects the markers → IBVS velocity ν_c and its
filtered derivative → task references → set-based hierarchy → τ → allocation to 7 thrusters + 8 servos →
saturation → RK4 substeps of the plant (quadratic drag, current, parameter errors by option).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvms import dynamics
from uvms.actuators import FirstOrderLag, ThrusterAllocator, actuator_matrix
from uvms.control import CameraTask, JointTask, Level, SphereDistanceTask, TaskReference
from uvms.control.activation import make_policy
from uvms.control.setbased import SetBasedController, SetBasedOutput, SetBasedTask
from uvms.errors import ConfigError, DivergenceError
from uvms.model.vehicle import VehicleModel, load_vehicle, with_parameter_errors
from uvms.scenarios import fastpath
from uvms.scenarios.config import ScenarioConfig
from uvms.sim.integrator import simulate_path
from uvms.sim.trajectory import Trajectory
from uvms.spatial import rpy_to_quat
from uvms.vision import IBVS, DockingStation, FilteredDerivative, PinholeCamera
from uvms.vision.camera import MIN_DEPTH_M


def trajectory_columns(n_joints: int, n_thrusters: int, n_markers: int) -> list[str]:
    """The columns of ``trajectory.csv`` (units in the names)."""
    E = Trajectory.expand
    cols = ["t_s", "base_x_m", "base_y_m", "base_z_m", "base_roll_rad", "base_pitch_rad", "base_yaw_rad",
            "base_qw", "base_qx", "base_qy", "base_qz"]
    cols += E("theta", n_joints, "rad")
    cols += ["base_u_m_s", "base_v_m_s", "base_w_m_s", "base_p_rad_s", "base_q_rad_s", "base_r_rad_s"]
    cols += E("theta_dot", n_joints, "rad_s")
    cols += ["camera_x_m", "camera_y_m", "camera_z_m", "camera_position_error_m", "camera_attitude_error_deg"]
    cols += ["feature_error_norm"]
    for i in range(n_markers):
        cols += [f"feature_u_{i + 1}", f"feature_v_{i + 1}"]
    cols += ["ibvs_vx_m_s", "ibvs_vy_m_s", "ibvs_vz_m_s", "ibvs_wx_rad_s", "ibvs_wy_rad_s", "ibvs_wz_rad_s"]
    cols += ["obstacle_distance_m", "obstacle_distance_rate_m_s", "obstacle_prior_acceleration_m_s2",
             "obstacle_task_active", "excluded_joint", "blend_alpha"]
    cols += E("thrust", n_thrusters, "N") + E("joint_torque", n_joints, "Nm")
    cols += ["saturated", "sigma_min_camera", "sigma_min_joints"]
    return cols


@dataclass(eq=False)
class DockingSetup:
    """Everything one docking run needs, built from a validated :class:`ScenarioConfig`."""

    config: ScenarioConfig
    plant: VehicleModel
    control_model: VehicleModel
    camera: PinholeCamera
    station: DockingStation
    controller: SetBasedController
    allocator: ThrusterAllocator
    ibvs: IBVS
    obstacle: SphereDistanceTask | None
    d_min_m: float | None
    p_star: np.ndarray
    Z_star: np.ndarray
    theta_C: np.ndarray
    q0: np.ndarray
    zeta0: np.ndarray
    T_world_camera_docked: np.ndarray
    d_min_report: object = None
    lag: FirstOrderLag | None = None
    rng: np.random.Generator = field(default_factory=np.random.default_rng)


def build_docking(config: ScenarioConfig) -> DockingSetup:
    """Build the plant, the controller model, camera, station, obstacle and controller of a scenario."""
    vc = config.vehicle
    plant = load_vehicle(vc.name, quadratic_drag=vc.quadratic_drag, current_m_s=vc.current_m_s)
    control_model = with_parameter_errors(
        load_vehicle(vc.name), added_mass=vc.added_mass_error, damping=vc.damping_error, mass=vc.mass_error)
    n = plant.n_joints
    _check_length("initial.joint_angles_deg", config.initial.joint_angles_deg, n)
    _check_length("controller.joint_reference_deg", config.controller.joint_reference_deg, n)
    _check_length("controller.camera_damping", config.controller.camera_damping, 6)
    mount = plant.description.camera
    if mount is None:
        raise ConfigError("vehicle.name", f"vehicle {vc.name!r} has no camera", "a vehicle with a [camera] section")
    camera = PinholeCamera(mount.width_px, mount.height_px, mount.fx_px, mount.fy_px, mount.cx_px, mount.cy_px)
    station = DockingStation.facing(np.array(config.dock.position_m), math.radians(config.dock.yaw_deg),
                                    config.dock.marker_side_m)
    standoff = config.dock.standoff_m
    p_star = station.desired_features(camera, standoff)
    Z_star = station.desired_depths_m(standoff)

    q0 = plant.neutral_configuration()
    q0[0:3] = config.initial.position_m
    q0[3:7] = rpy_to_quat(*np.radians(config.initial.rpy_deg))
    q0[7:] = np.radians(config.initial.joint_angles_deg)
    zeta0 = np.zeros(plant.nv)
    if config.initial.velocity is not None:
        _check_length("initial.velocity", config.initial.velocity, plant.nv)
        zeta0[:] = config.initial.velocity

    cc = config.controller
    theta_C = np.radians(cc.joint_reference_deg)
    levels = [Level(CameraTask(), 0.0, np.array(cc.camera_damping)),
              Level(JointTask(n_joints=n), cc.joint_stiffness, cc.joint_damping)]
    obstacle, d_min, report, set_tasks = None, None, None, []
    if config.obstacle.enabled:
        obstacle = SphereDistanceTask(center_m=tuple(config.obstacle.center_m), radius_m=config.obstacle.radius_m)
        d_min = config.obstacle.d_min_m
        if d_min is None:
            from uvms.analysis.safezone import estimate_d_min

            report = estimate_d_min(config, control_model=control_model)
            d_min = report.d_min_m
            if not math.isfinite(d_min):
                raise ConfigError(
                    "obstacle.d_min_m", "the worst-case estimate of eq. 25 is unbounded (the obstacle task's total "
                    f"damping can be negative at the approach speed {report.approach_speed_m_s:.2f} m/s)",
                    "a finite d_min: set obstacle.d_min_m, raise controller.obstacle_damping, or lower "
                    "ibvs.max_linear_m_s / ibvs.max_angular_rad_s")
        set_tasks = [SetBasedTask(obstacle, lower=d_min, stiffness=cc.obstacle_stiffness, damping=cc.obstacle_damping)]
    policy_params = {}
    if cc.activation != "paper":
        policy_params = dict(look_ahead_s=cc.look_ahead_s, hysteresis=cc.hysteresis_m, min_dwell_s=cc.min_dwell_s)
        if cc.activation == "smooth":
            policy_params["blend_time_s"] = cc.blend_time_s
    controller = SetBasedController(
        control_model, levels, set_tasks, policy=make_policy(cc.activation, **policy_params),
        theta_delta_rad=math.radians(cc.theta_delta_deg), singular_value_bound=cc.singular_value_bound)
    ib = config.ibvs
    ibvs = IBVS(gain=ib.gain, max_linear_m_s=ib.max_linear_m_s, max_angular_rad_s=ib.max_angular_rad_s, depth=ib.depth)
    # thruster lag: the scenario's time constant if set, else each thruster's own from the vehicle file
    T = np.zeros(plant.n_thrusters + n)
    T[: plant.n_thrusters] = (config.actuators.thruster_time_constant_s or
                              [t.time_constant_s for t in plant.description.thrusters])
    lag = FirstOrderLag(T) if T.any() else None
    return DockingSetup(
        config=config, plant=plant, control_model=control_model, camera=camera, station=station,
        controller=controller, allocator=ThrusterAllocator(plant, config.actuators.saturation), ibvs=ibvs,
        obstacle=obstacle, d_min_m=d_min, p_star=p_star, Z_star=Z_star, theta_C=theta_C, q0=q0, zeta0=zeta0,
        T_world_camera_docked=station.docked_camera_pose(standoff), d_min_report=report, lag=lag,
        rng=np.random.default_rng(config.simulation.seed),
    )


def _criteria(docking) -> np.ndarray:
    """The docking criteria in the order of ``DockingSimulation._criteria_columns``."""
    return np.array([docking.feature_error, docking.position_error_m, docking.attitude_error_deg])


def _check_length(field_name: str, values, n: int) -> None:
    if len(values) != n:
        raise ConfigError(field_name, f"has {len(values)} entries", f"exactly {n}")


@dataclass
class DockingRun:
    """The outcome of a run: the log, the final state, why it ended."""

    setup: DockingSetup
    trajectory: Trajectory
    status: str = "ok"
    reason: str = ""
    t_end_s: float = 0.0
    q: np.ndarray | None = None
    zeta: np.ndarray | None = None
    min_obstacle_distance_m: float = math.inf
    obstacle_activations: int = 0
    excluded_joint_switches: int = 0
    saturated_steps: int = 0
    control_steps: int = 0
    wall_time_s: float = 0.0  # the whole simulate() call
    setup_time_s: float = 0.0  # building the scenario and the first control step (JIT compile or cache load)


NOISE_BLOCK = 256  # control periods of pixel noise drawn at a time (the stream does not depend on it)


class DockingSimulation:
    """Steps the docking scenario one control period at a time (usable from code, the CLI and sweeps).

    :meth:`step` is the reference loop body in Python. :meth:`advance` runs chunks of periods in compiled code
    (:mod:`uvms.scenarios.fastpath`) while the set-based layer has nothing to decide, and falls back to
    :meth:`step` for every other period; both take the same decisions with the same kernels.
    """

    def __init__(self, setup: DockingSetup):
        self.setup = setup
        plant = setup.plant
        n_markers = setup.station.n_markers
        self.trajectory = Trajectory(trajectory_columns(plant.n_joints, plant.n_thrusters, n_markers))
        self.derivative = FilteredDerivative(setup.config.ibvs.derivative_tau_s)
        self.markers_world = setup.station.markers_world()
        self.run = DockingRun(setup, self.trajectory, q=setup.q0.copy(), zeta=setup.zeta0.copy())
        columns = self.trajectory.columns
        self._criteria_columns = np.array([columns.index("feature_error_norm"), columns.index("camera_position_error_m"),
                                           columns.index("camera_attitude_error_deg")])
        self._previous_active = False
        self._previous_excluded = 0
        n_joints = len(setup.theta_C)
        self._joint_reference = TaskReference(position=setup.theta_C, velocity=np.zeros(n_joints),
                                              acceleration=np.zeros(n_joints))
        self._obstacle_center = (np.array(setup.obstacle.center_m, dtype=float) if setup.obstacle is not None
                                 else None)
        self._noise_scale = setup.camera.noise_scale(setup.config.camera.pixel_noise_px)
        self._noise = np.zeros((0, n_markers, 2))
        self._noise_start = 0
        self.docked_for = 0  # consecutive logged periods that met the docking criteria
        self._fast = self._fast_arguments()
        self.setup.controller.reset()
        if setup.lag is not None:
            setup.lag.reset()

    def step(self, t: float) -> None:
        """One control period starting at time t: sense, control, allocate, integrate, log."""
        s, run = self.setup, self.run
        cfg = s.config
        q, zeta = run.q, run.zeta
        T_wc = dynamics.frame_pose(s.plant, q, "camera")
        obs = s.camera.observe(T_wc, self.markers_world, t=t, margin_px=cfg.camera.margin_px)
        p = obs.features
        if cfg.camera.pixel_noise_px > 0.0:  # from the run's noise stream, period by period
            noise = self._noise_rows(int(round(t / cfg.control_period_s)), 1)[0]
            p = s.camera.apply_pixel_noise(np.array(obs.normalized), self._noise_scale, noise).reshape(-1)
        nu_c = s.ibvs.velocity(p, s.p_star, obs.depth_m, s.Z_star)
        nu_c_dot = self.derivative.update(t, nu_c)
        refs = {"camera": TaskReference(velocity=nu_c, acceleration=nu_c_dot), "joints": self._joint_reference}
        out: SetBasedOutput = s.controller.compute(t, q, zeta, refs)
        if out.switched:
            self.derivative.reset()
        alloc = s.allocator.allocate(q, out.tau)
        u = alloc.u if s.lag is None else s.lag.step(alloc.u, cfg.control_period_s)
        tau_applied = alloc.tau_applied if s.lag is None else actuator_matrix(s.plant, q) @ u
        active = bool(out.active)
        excluded = out.excluded_joints[0] + 1 if out.excluded_joints else 0
        run.obstacle_activations += int(active and not self._previous_active)
        # a switch: the excluded joint differs from the last one excluded (also across deactivations)
        if excluded:
            run.excluded_joint_switches += int(self._previous_excluded != 0 and excluded != self._previous_excluded)
            self._previous_excluded = excluded
        self._previous_active = active
        run.saturated_steps += int(alloc.any_saturated)
        run.control_steps += 1
        self._log(t, q, zeta, T_wc, p, nu_c, out, u, alloc.any_saturated, active, excluded)
        q_next, zeta_next, path = simulate_path(s.plant, q, zeta, tau_applied, cfg.simulation.dt_s, cfg.substeps)
        if self._obstacle_center is not None:
            run.min_obstacle_distance_m = min(run.min_obstacle_distance_m,
                                              fastpath.closest_distance(self._obstacle_center, q, path))
        self._check_divergence(t + cfg.control_period_s, q_next, zeta_next)
        run.q, run.zeta = q_next, zeta_next
        run.t_end_s = (round(t / cfg.control_period_s) + 1) * cfg.control_period_s  # as the compiled chunks

    def _noise_rows(self, k: int, n: int) -> np.ndarray:
        """Standard-normal pixel noise (n, markers, 2) of periods k … k + n − 1, drawn from the run's generator in
        period order whichever loop asks (periods are asked for in order)."""
        if not self.setup.config.camera.pixel_noise_px > 0.0:
            return np.zeros((n,) + self._noise.shape[1:])
        while k + n > self._noise_start + len(self._noise):
            keep = self._noise[k - self._noise_start:]
            self._noise_start = k
            self._noise = np.concatenate([keep, self.setup.rng.standard_normal((NOISE_BLOCK,) + keep.shape[1:])])
        return self._noise[k - self._noise_start:k - self._noise_start + n]

    def _fast_arguments(self) -> dict | None:
        """The static arguments of the compiled chunk, or None where it does not apply (a Python task, more than
        one set task)."""
        s = self.setup
        cfg = s.config
        sb = s.controller
        ctl = sb.controller_for((), ())
        if not ctl.compiled or len(sb.set_tasks) > 1:
            return None
        if any(not isinstance(st.task, SphereDistanceTask) for st in sb.set_tasks):
            return None
        # the references the chunk does not write itself: θ_C of the joint task (its ẋ^d = ẍ^d = 0)
        x_des, pose_des, has_position, _, _ = ctl.reference_arrays({sb.joint_task: self._joint_reference})
        camera_rows = np.array([ctl.reference_rows("camera")[0]])
        names = ctl.level_names
        set_task = np.zeros(6)
        if sb.set_tasks:
            st = sb.set_tasks[0]
            set_task[:] = [1.0, *st.task.center_m, st.lower, st.upper]
        sim = cfg.simulation
        kinds, args, joint_list, floats, offsets, K, D, fd_step, exact = ctl.kernel_program
        return dict(
            plant=(*s.plant.arrays, s.plant.frame_index("camera")),
            control=s.control_model.arrays,
            vision=(np.array(s.camera.projection_parameters(cfg.camera.margin_px, MIN_DEPTH_M)),
                    np.ascontiguousarray(self.markers_world, dtype=float)),
            ibvs=(*s.ibvs.kernel_parameters, np.ascontiguousarray(s.p_star, dtype=float),
                  np.ascontiguousarray(s.Z_star, dtype=float)),
            controller=(kinds, args, joint_list, floats, offsets, x_des, pose_des, has_position,
                        K, D, fd_step, exact, ctl.singular_value_bound, camera_rows,
                        np.array([names.index(x) if x in names else -1 for x in ("camera", "joints")])),
            set_task=(set_task, np.array(sb.policy.parameters, dtype=float)),
            allocation=s.allocator.kernel_parameters,
            lag_alpha=np.zeros(0) if s.lag is None else s.lag.alpha(cfg.control_period_s),
            checks=(np.array([sim.max_speed_m_s, sim.max_rate_rad_s]), bool(sim.stop_when_docked),
                    _criteria(cfg.docking), float(round(sim.settle_time_s / cfg.control_period_s)),
                    self._criteria_columns),
        )

    def fast_path_ready(self) -> bool:
        """Whether the next periods may run compiled: nothing for the set-based layer to decide right now."""
        lag = self.setup.lag
        return (self._fast is not None and self.setup.controller.idle and self.derivative.state is not None
                and (lag is None or lag.state is not None))

    def advance(self, k0: int, n_max: int) -> tuple[int, int]:
        """Run up to ``n_max`` periods from period ``k0`` compiled; returns (periods done, why it stopped:
        ``fastpath.COMPLETED``, ``NEEDS_PYTHON`` (call :meth:`step` next) or ``DOCKED``)."""
        s, run, f = self.setup, self.run, self._fast
        cfg = s.config
        period = cfg.control_period_s
        q, zeta = run.q.copy(), run.zeta.copy()
        rows = np.empty((n_max, len(self.trajectory.columns)))
        d = self.derivative
        t_last, last, estimate = d.state
        filter_state = np.array([d.tau_s, t_last])
        counters = np.array([float(run.saturated_steps), float(run.control_steps), float(self.docked_for),
                             run.min_obstacle_distance_m])
        done, status = fastpath.inactive_chunk_kernel(
            k0, n_max, period, cfg.simulation.dt_s, cfg.substeps, *f["plant"], *f["control"], *f["vision"],
            self._noise_rows(k0, n_max), self._noise_scale, *f["ibvs"], filter_state, last, estimate,
            *f["controller"], *f["set_task"], s.controller.switch_time(0) if s.controller.set_tasks else -math.inf,
            *f["allocation"], f["lag_alpha"], np.zeros(0) if s.lag is None else s.lag.state,
            *f["checks"], counters, s.T_world_camera_docked, q, zeta, rows)
        if done:
            d.time_s = filter_state[1]
            run.saturated_steps, run.control_steps = int(counters[0]), int(counters[1])
            self.docked_for = int(counters[2])
            run.min_obstacle_distance_m = float(counters[3])
            run.q, run.zeta = q, zeta
            run.t_end_s = (k0 + done) * period
            self.trajectory.extend(rows[:done])
        return done, status

    def docked_now(self, criteria) -> bool:
        """Whether the last logged sample meets the docking criteria."""
        row = self.trajectory.last()
        return row is not None and bool(fastpath.docking_criteria_met(row, self._criteria_columns, _criteria(criteria)))

    def _check_divergence(self, t, q, zeta):
        sim = self.setup.config.simulation
        finite, speed, rate = fastpath.state_speeds(q, zeta)
        if not finite:
            raise DivergenceError(f"t = {t:.3f} s: the state is not finite; lower simulation.dt_s")
        if speed > sim.max_speed_m_s or rate > sim.max_rate_rad_s:
            raise DivergenceError(
                f"t = {t:.3f} s: the simulation diverged (base speed {speed:.3g} m/s, largest rate {rate:.3g} rad/s; "
                f"limits simulation.max_speed_m_s = {sim.max_speed_m_s}, simulation.max_rate_rad_s = {sim.max_rate_rad_s})")

    def _log(self, t, q, zeta, T_wc, p, nu_c, out: SetBasedOutput, u, saturated, active, excluded):
        """One row of trajectory.csv, in the column order of :func:`trajectory_columns`."""
        s = self.setup
        name = s.obstacle.name if s.obstacle is not None else None
        obstacle = (np.array([out.sigma[name], out.sigma_dot[name], out.sigma_ddot_prior.get(name, math.nan)])
                    if name else np.full(3, math.nan))
        sig = dict(zip(out.control.level_names, out.control.sigma_min))
        row = np.empty(len(self.trajectory.columns))
        fastpath.fill_log_row(row, t, q, zeta, np.ascontiguousarray(T_wc[:3, :3]), T_wc[:3, 3].copy(),
                              s.T_world_camera_docked, np.array(p, dtype=float), s.p_star,
                              np.ascontiguousarray(nu_c, dtype=float), obstacle, float(active), float(excluded),
                              float(out.blend), np.ascontiguousarray(u, dtype=float), float(saturated),
                              float(sig.get("camera", math.nan)), float(sig.get("joints", math.nan)))
        self.trajectory.append_array(row)

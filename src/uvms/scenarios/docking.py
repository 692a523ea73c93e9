"""The docking case study (the paper's Sections V-VI) as a scenario of the engine.

The AIAUV starts a few metres from a docking station, holds a C-shape (joint task), and is guided by IBVS of four
markers seen by its end-effector camera (camera task, velocity reference, K_c = 0). A spherical obstacle near
the base's path is avoided by the set-based obstacle task, which enters the top of the hierarchy through the
acceleration-prior activation; the joint task then gives up one joint (eqs. 26-28).

The parts (:mod:`uvms.sim`): the plant (quadratic drag, current, parameter errors of the controller model by
option), the camera + IBVS sensor routed to the camera task, the set-based controller, allocation to 7 thrusters +
8 servos with saturation and an optional thruster lag, and a mission of one phase whose event is "docked".
"""

from __future__ import annotations

import math

import numpy as np

from uvms.analysis.safezone import ApproachBounds, DMinEstimate, envelope_check, estimate_d_min, estimate_hull_d_min
from uvms.control import CameraTask, JointTask, Level, SphereDistanceTask, TaskReference
from uvms.control.activation import make_policy
from uvms.control.setbased import SetBasedTask
from uvms.control.tasks.hull import HullDistanceTask
from uvms.errors import ConfigError
from uvms.model.shapes import Box, PlacedShape, Sphere
from uvms.model.vehicle import VehicleModel, load_vehicle
from uvms.scenarios.base import Scenario, register
from uvms.scenarios.camera import frame_sampler, rendered_camera, visibility_anchor_m
from uvms.scenarios.common import (
    actuation_of,
    base_origin_distance,
    camera_of,
    contact_summary,
    controller_part,
    disturbance_observer,
    initial_state,
    last_values,
    loop_summary,
    plant_and_control_models,
    sensor_parts,
    set_task_activity,
    vehicle_scene,
)
from uvms.scenarios.config import ScenarioConfig, check_against_vehicle
from uvms.scenarios.controllers import make_controller, nominal_configuration
from uvms.scenarios.environment import body_scene, contact_model
from uvms.scenarios.insertion import (
    InsertionMission,
    funnel_pose,
    latch_summary,
    probe_shape,
    receptacle_body,
)
from uvms.sim.camera import CameraIBVS
from uvms.sim.engine import DivergenceLimits, Run, Simulation
from uvms.sim.mission import FrameTarget, Mission, Probe
from uvms.sim.plant import Plant
from uvms.spatial import quat_to_rotation, rpy_to_quat
from uvms.vision import IBVS, DockingStation

INSERTION_FIGURES = ("fig_contact_forces", "fig_probe_path", "fig_compliance")


def approach_bounds(config: ScenarioConfig) -> ApproachBounds:
    """The envelope of eq. 25 the docking scenario can reach: its C-shape and ``obstacle.d_min_joint_spread_deg``
    about it, ``obstacle.d_min_attitude_deg``, its IBVS speed bounds (and ``obstacle.d_min_joint_rate_rad_s``),
    its rate."""
    ob = config.obstacle
    return ApproachBounds(tuple(np.radians(config.controller.joint_reference_deg)), config.ibvs.max_linear_m_s,
                          config.ibvs.max_angular_rad_s, config.simulation.control_rate_hz,
                          joint_spread_deg=ob.d_min_joint_spread_deg, attitude_deg=ob.d_min_attitude_deg,
                          max_joint_rate_rad_s=ob.d_min_joint_rate_rad_s)


_HULL_ESTIMATES: dict = {}  # a process's hull estimates (a sweep's workers build the same fixed bodies often)


def d_min_estimate(config: ScenarioConfig, control_model: VehicleModel | None = None, task=None,
                   **options) -> DMinEstimate:
    """The safe-zone bound d_min of a set task of the docking scenario (eq. 25) over :func:`approach_bounds`:
    :func:`~uvms.analysis.safezone.estimate_d_min` for a base-point task (default: the ``[obstacle]`` sphere's),
    :func:`~uvms.analysis.safezone.estimate_hull_d_min` for a hull task; its task dynamics bounded at
    σ = d_min (``obstacle.d_min_fixed_point``) or at ``obstacle.d_min_evaluated_at_m``, its penetration by
    ``obstacle.d_min_method``."""
    model = control_model if control_model is not None else load_vehicle(config.vehicle.name)
    cc = config.controller
    bounds = approach_bounds(config)
    ob = config.obstacle
    options.setdefault("evaluated_at_m", None if ob.d_min_fixed_point else float(ob.d_min_evaluated_at_m))
    options.setdefault("method", config.obstacle.d_min_method)
    if isinstance(task, HullDistanceTask):
        key = (config.vehicle.model_dump_json(), task.softness_m, task._environment.tobytes(), cc.obstacle_stiffness,
               cc.obstacle_damping, bounds, tuple(sorted(options.items())))
        if key not in _HULL_ESTIMATES:
            _HULL_ESTIMATES[key] = estimate_hull_d_min(model, task, cc.obstacle_stiffness, cc.obstacle_damping,
                                                       bounds, **options)
        return _HULL_ESTIMATES[key]
    obstacle = task if task is not None else SphereDistanceTask(center_m=tuple(config.obstacle.center_m),
                                                                radius_m=config.obstacle.radius_m)
    return estimate_d_min(model, obstacle, cc.obstacle_stiffness, cc.obstacle_damping, bounds, **options)


def set_task_of(config: ScenarioConfig, control_model: VehicleModel, body: PlacedShape):
    """The set task of one avoided body: the base origin to its centre (``obstacle.distance = "base"``, a sphere),
    or the hull's smooth-minimum distance to it (``"hull"``)."""
    if config.obstacle.distance == "hull":
        return HullDistanceTask.of(control_model, body, softness_m=config.obstacle.hull_softness_m)
    return SphereDistanceTask(name=body.name, center_m=tuple(float(x) for x in body.position_m),
                              radius_m=float(body.shape.radius_m))


def feature_filter_s(config: ScenarioConfig) -> float:
    """T_f of the features the docking criterion reads: ``docking.feature_filter_s``, or when omitted 0 without
    pixel noise (the paper's criterion on the raw features) and 1 s with it."""
    value = config.docking.feature_filter_s
    if value is None:
        return 1.0 if config.camera.pixel_noise_px > 0.0 else 0.0
    return float(value)


def trajectory_columns(config: ScenarioConfig | None = None) -> list[str]:
    """The columns of a docking run's ``trajectory.csv`` (units in the names), of the packaged scenario by
    default."""
    from uvms.scenarios.config import load_scenario

    return list(DockingScenario(config or load_scenario()).simulation().columns)


def station_body(config: ScenarioConfig) -> PlacedShape:
    """The docking station as a box behind its face: the face through ``dock.position_m``, its outward normal at
    ``dock.yaw_deg``, ``dock.station_size_m`` = (depth along the normal, width, height)."""
    dock = config.dock
    R = quat_to_rotation(rpy_to_quat(0.0, 0.0, math.radians(dock.yaw_deg)))
    half = tuple(0.5 * x for x in dock.station_size_m)
    return PlacedShape("station", Box(half), None, R, np.asarray(dock.position_m) - half[0] * R[:, 0])


def station_of(config: ScenarioConfig) -> DockingStation:
    """The docking station of ``[dock]``: its face, yaw and markers."""
    dock = config.dock
    return DockingStation.facing(np.array(dock.position_m), math.radians(dock.yaw_deg), dock.marker_side_m)


def own_bodies(config: ScenarioConfig) -> list[tuple[PlacedShape, object]]:
    """The docking scenario's own bodies with their materials: the obstacle (when enabled), the station, and the
    receptacle of an insertion."""
    own = [(station_body(config), config.dock.station_material)]
    if config.obstacle.enabled:
        sphere = PlacedShape("obstacle", Sphere(config.obstacle.radius_m), None, np.eye(3), config.obstacle.center_m)
        own.insert(0, (sphere, config.obstacle.material))
    if config.insertion.enabled:
        own.append((receptacle_body(station_of(config), config.receptacle), config.dock.station_material))
    return own


@register
class DockingScenario(Scenario):
    """The paper's docking case study: IBVS to a station's four markers past a spherical obstacle."""

    kind = "docking"
    config_class = ScenarioConfig
    summary_line = "the paper's case study: IBVS docking past a spherical obstacle (set-based avoidance)"
    packaged_file = "docking.toml"
    figures = ("fig3_feature_error", "fig4_image_features", "fig5_obstacle", "fig6_actuators", "fig7_joint_angles")
    summary_fields = (
        "status", "reason", "docked", "docking_time_s", "final_feature_error", "final_feature_error_filtered",
        "final_position_error_m", "final_attitude_error_deg", "min_obstacle_distance_m", "obstacle_radius_m",
        "d_min_m", "collision_base_origin", "collision", "min_hull_clearance_m", "max_contact_force_N",
        "contact_time_s",
        "obstacle_activations", "excluded_joint_switches", "max_thrust_N", "max_joint_torque_Nm",
        "saturated_fraction", "sim_time_s", "wall_time_s", "setup_time_s", "real_time_factor", "distance",
        "d_min_envelope_ok", "latched", "latch_time_s", "peak_contact_force_N", "preload_force_N",
        "insertion_failure", "periods_compiled", "periods_python", "camera_model", "final_measured_feature_error",
        "camera_frames", "detection_rate", "detected_feature_error_rms_px")

    def __init__(self, config: ScenarioConfig):
        super().__init__(config)
        vc = config.vehicle
        self.plant, self.control_model = plant, control_model = plant_and_control_models(vc)
        check_against_vehicle(config, plant)
        n = plant.n_joints
        self.camera = camera_of(plant)
        self.station = station_of(config)
        standoff = config.dock.standoff_m
        self.p_star = self.station.desired_features(self.camera, standoff)
        self.Z_star = self.station.desired_depths_m(standoff)
        self.T_world_camera_docked = self.station.docked_camera_pose(standoff)
        self.q0, self.zeta0 = initial_state(plant, config.initial)

        cc = config.controller
        self.theta_C = np.radians(cc.joint_reference_deg)
        levels = [Level(CameraTask(), 0.0, np.array(cc.camera_damping)),
                  Level(JointTask(n_joints=n), cc.joint_stiffness, cc.joint_damping)]
        probe = (probe_shape(plant, config.probe),) if config.insertion.enabled else ()
        self.contact = contact_model(plant, config.contact, config.bodies, own_bodies(config), probe)
        # one set task per avoided body (obstacle.avoid, in priority order), each with its own d_min
        bodies = {b.name: b for b in self.contact.bodies}
        self.avoided = tuple(bodies[name] for name in config.obstacle.avoid if name in bodies)
        self.set_task_list = [set_task_of(config, control_model, body) for body in self.avoided]
        self.obstacle = next((t for t in self.set_task_list if t.name == "obstacle"), None)
        self.d_min_by_task, self.d_min_reports, set_tasks = {}, {}, []
        for task in self.set_task_list:
            d_min = config.obstacle.d_min_m
            if d_min is None:
                report = self.d_min_reports[task.name] = d_min_estimate(config, control_model, task)
                d_min = report.d_min_m
                if not math.isfinite(d_min):
                    raise ConfigError(
                        "obstacle.d_min_m", f"the worst-case estimate of eq. 25 for {task.name!r} is unbounded (the "
                        "task's total damping can be negative at the approach speed "
                        f"{report.approach_speed_m_s:.2f} m/s)",
                        "a finite d_min: set obstacle.d_min_m, raise controller.obstacle_damping, or lower "
                        "ibvs.max_linear_m_s, ibvs.max_angular_rad_s or the envelope (obstacle.d_min_joint_spread_deg, "
                        "obstacle.d_min_attitude_deg, obstacle.d_min_joint_rate_rad_s; obstacle.d_min_method, "
                        "obstacle.d_min_evaluated_at_m, obstacle.hull_softness_m)")
            self.d_min_by_task[task.name] = d_min
            set_tasks.append(SetBasedTask(task, lower=d_min, stiffness=cc.obstacle_stiffness,
                                          damping=cc.obstacle_damping))
        first = self.set_task_list[0].name if self.set_task_list else None
        self.d_min_m = self.d_min_by_task.get("obstacle", self.d_min_by_task.get(first))
        self.d_min_report = self.d_min_reports.get("obstacle", self.d_min_reports.get(first))
        policy_params = {}
        if cc.activation != "paper":
            policy_params = dict(look_ahead_s=cc.look_ahead_s, hysteresis=cc.hysteresis_m, min_dwell_s=cc.min_dwell_s)
            if cc.activation == "smooth":
                policy_params["blend_time_s"] = cc.blend_time_s
        self.observer = disturbance_observer(cc, control_model.nv, config.control_period_s)
        self.set_tasks, self.policy = set_tasks, make_policy(cc.activation, **policy_params)
        self.controller = self.build_controller(levels)
        self.feature_filter_s = feature_filter_s(config)
        self.rendered = config.camera.model == "rendered"
        # (built here, so that a bad [water] or lamp is a ConfigError of the scenario; frames share it)
        self.rendered_camera = rendered_camera(config, self.camera, self.station) if self.rendered else None
        # the criterion reads what the vehicle measures: the rendered camera's measurement, not the exact projection
        self.feature_column = ("feature_error_filtered" if self.feature_filter_s > 0.0
                               else "measured_error_norm" if self.rendered else "feature_error_norm")
        ib = config.ibvs
        self.ibvs = IBVS(gain=ib.gain, max_linear_m_s=ib.max_linear_m_s, max_angular_rad_s=ib.max_angular_rad_s,
                         depth=ib.depth)
        self.actuation = actuation_of(plant, config.actuators, config.control_period_s)
        self.mission_used: Mission | None = None
        if config.insertion.enabled:
            self.figures = type(self).figures + INSERTION_FIGURES

    def build_controller(self, levels):
        """The set-based controller of ``controller.kind`` for ``levels`` (the compliance levels of a phase) over
        the scenario's set tasks, the baselines' gains mapped at the start with the joints at θ_C; with hull set
        tasks the camera task yields a direction when no joint can realize one."""
        cc = self.config.controller
        return make_controller(cc, self.control_model, levels, self.set_tasks,
                               nominal_configuration(self.q0, self.theta_C), policy=self.policy,
                               theta_delta_rad=math.radians(cc.theta_delta_deg),
                               singular_value_bound=cc.singular_value_bound, observer=self.observer,
                               yielding_task="camera" if self.config.obstacle.distance == "hull" else None,
                               swap_relative=cc.swap_relative)

    @staticmethod
    def environment_bodies(config: ScenarioConfig, plant: VehicleModel) -> tuple[PlacedShape, ...]:
        """The bodies of the environment (the obstacle when enabled, the station, the receptacle of an insertion,
        then ``[[bodies]]``)."""
        return contact_model(plant, config.contact, config.bodies, own_bodies(config)).bodies

    def sensor(self) -> CameraIBVS:
        """The camera and IBVS, routed to the camera task; the rendered camera's frames beside it when
        ``camera.model = "rendered"`` (:mod:`uvms.scenarios.camera`)."""
        cfg = self.config
        self.camera_part = CameraIBVS(
            self.plant, self.camera, self.station.markers_world(), self.ibvs, self.p_star, self.Z_star,
            cfg.ibvs.derivative_tau_s, cfg.camera.pixel_noise_px, cfg.camera.margin_px, seed=cfg.simulation.seed,
            feature_filter_s=self.feature_filter_s, integral_gain_per_s2=cfg.ibvs.integral_gain,
            frames=frame_sampler(cfg, self.plant, self.rendered_camera))
        return self.camera_part

    def mission(self) -> Mission:
        """One phase: the camera task follows the IBVS twist (routed by the sensor), the joint task holds θ_C; the
        event is "docked" (feature, camera position and attitude errors below their criteria; the feature error
        of the filtered features when ``docking.feature_filter_s`` > 0)."""
        cfg = self.config
        n = len(self.theta_C)
        criteria = {self.feature_column: cfg.docking.feature_error,
                    "camera_position_error_m": cfg.docking.position_error_m,
                    "camera_attitude_error_deg": cfg.docking.attitude_error_deg}
        camera = self.plant.frame_index("camera")
        ins = cfg.insertion
        probe = None
        if ins.enabled:  # the insertion's metrics from the start: the probe in its funnel
            probe = Probe(camera, cfg.probe.length_m, funnel_pose(self.station),
                          self.contact.body_names.index("station"), ins.axial_stiffness_N_m * ins.preload_m)
        mission = Mission(
            references={"joints": TaskReference(self.theta_C, np.zeros(n), np.zeros(n))}, criteria=criteria,
            settle_periods=int(round(cfg.simulation.settle_time_s / cfg.control_period_s)),
            watch_events=cfg.simulation.stop_when_docked,
            event_reason=f"docked; stopped after {cfg.simulation.settle_time_s} s of settling",
            targets=(FrameTarget("camera", camera, self.T_world_camera_docked),), probe=probe)
        self.mission_used = InsertionMission(self, mission) if ins.enabled else mission
        return self.mission_used

    def simulation(self, controller=None, sensors=()) -> Simulation:
        """The closed loop (``controller``, ``sensors``: objects of the plug-in protocols of
        :mod:`uvms.sim.plugins`, in place of the scenario's controller and beside its camera)."""
        cfg = self.config
        sim = cfg.simulation
        part = controller_part(cfg.controller, self.control_model, lambda: self.controller, controller)
        return Simulation(
            plant=Plant(self.plant, sim.dt_s, cfg.substeps, contact=self.contact), controller=part,
            actuation=self.actuation, mission=self.mission(), q0=self.q0, zeta0=self.zeta0,
            period_s=cfg.control_period_s,
            sensors=(self.sensor(),) + sensor_parts(cfg, self.plant, sensors),
            limits=DivergenceLimits(sim.max_speed_m_s, sim.max_rate_rad_s))

    # --- what a run means ------------------------------------------------------------------------------------
    def docking_time_s(self, traj) -> float:
        """When the run docked for good: the time of the first row of the last streak of rows that meet the
        docking criteria and lasts to the end of the log; NaN if its last row does not. Read block by block.
        The feature criterion reads the filtered features when ``docking.feature_filter_s`` > 0."""
        criteria = self.config.docking
        docked_since = math.nan
        columns = ("t_s", self.feature_column, "camera_position_error_m", "camera_attitude_error_deg")
        for block in traj.chunks(columns):
            not_docked = np.flatnonzero(~((block[:, 1] < criteria.feature_error)
                                          & (block[:, 2] < criteria.position_error_m)
                                          & (block[:, 3] < criteria.attitude_error_deg)))
            if len(not_docked) == 0:
                if math.isnan(docked_since):  # the streak starts with this block (else it goes on)
                    docked_since = float(block[0, 0])
            elif not_docked[-1] + 1 < len(block):
                docked_since = float(block[not_docked[-1] + 1, 0])
            else:
                docked_since = math.nan
        return docked_since

    def summarize(self, run: Run) -> dict:
        cfg, traj = self.config, run.trajectory
        docking_time = self.docking_time_s(traj)
        docked = not math.isnan(docking_time)
        last = last_values(traj)
        has_obstacle = self.config.obstacle.enabled
        closest = base_origin_distance(traj, cfg.obstacle.center_m) if has_obstacle else math.nan
        activations, switches = set_task_activity(traj, [t.name for t in self.set_task_list])
        summary = {
            "kind": self.kind,
            "status": run.status,
            "reason": run.reason,
            "docked": docked,
            "docking_time_s": docking_time,
            "final_feature_error": last("feature_error_norm"),
            "final_position_error_m": last("camera_position_error_m"),
            "final_attitude_error_deg": last("camera_attitude_error_deg"),
            "final_feature_error_filtered": (last("feature_error_filtered") if self.feature_filter_s > 0.0
                                             else math.nan),
            "feature_filter_s": self.feature_filter_s,
            "min_obstacle_distance_m": closest,
            "obstacle_radius_m": cfg.obstacle.radius_m if has_obstacle else math.nan,
            "d_min_m": self.d_min_m if self.d_min_m is not None else math.nan,
            "collision_base_origin": bool(has_obstacle and closest < cfg.obstacle.radius_m),
            **contact_summary(run, ("station", "receptacle") if cfg.insertion.enabled else ()),
            "obstacle_activations": sum(activations),
            "excluded_joint_switches": switches,
            "distance": cfg.obstacle.distance,
            "set_tasks": self.set_task_summary(run, activations),
            **loop_summary(run, cfg.control_period_s),
            "activation_policy": cfg.controller.activation,
            "controller": cfg.controller.plugin or cfg.controller.kind,
            "disturbance_observer": cfg.controller.disturbance_observer,
            "current_m_s": list(cfg.vehicle.current_m_s),
            "seed": cfg.simulation.seed,
            "control_rate_hz": cfg.simulation.control_rate_hz,
            "dt_s": cfg.simulation.dt_s,
            "desired_features": [float(x) for x in self.p_star],
        }
        if cfg.insertion.enabled and isinstance(self.mission_used, InsertionMission):
            summary.update(latch_summary(self, run, self.mission_used))
            summary["docked"] = not math.isnan(self.mission_used.insertion_start_s)
            summary["docking_time_s"] = self.mission_used.insertion_start_s - cfg.simulation.settle_time_s
        summary["camera_model"] = cfg.camera.model
        frames = getattr(getattr(self, "camera_part", None), "frames", None)
        if frames is not None:
            summary.update(frames.summary())
            summary["final_measured_feature_error"] = last("measured_error_norm")
            summary["water"] = cfg.water.preset
            summary["visibility_4_6_over_c_m"] = visibility_anchor_m(cfg.water.water())
        if self.d_min_report is not None:
            r = self.d_min_report
            summary["d_min_estimate"] = {k: getattr(r, k) for k in r.__dataclass_fields__}
        summary.update(self.envelope_summary(run))
        return summary

    def set_task_summary(self, run: Run, activations) -> dict:
        """Per set task: its d_min, its activations, the smallest σ logged (at the periods' starts)."""
        out = {}
        traj = run.trajectory
        for i, task in enumerate(self.set_task_list):
            low = min((float(np.nanmin(b, initial=math.inf)) for b in traj.chunks([f"{task.name}_distance_m"])),
                      default=math.nan)
            out[task.name] = {"d_min_m": float(self.d_min_by_task[task.name]),
                              "activations": int(activations[i]), "min_distance_m": float(low),
                              "estimated": task.name in self.d_min_reports}
        return out

    def envelope_summary(self, run: Run) -> dict:
        """``d_min_envelope_ok``: did the run stay inside the envelope of every estimated d_min (the joint angles,
        attitude, speeds it assumed, and each task's approach speed)? None when no d_min was estimated;
        ``d_min_envelope`` holds the run's largest values against the bounds."""
        if not self.d_min_reports:
            return {"d_min_envelope_ok": None}
        first = next(iter(self.d_min_reports.values()))
        envelope = envelope_check(first, run.trajectory, self.theta_C)
        ok = envelope["ok"]
        for name, report in self.d_min_reports.items():
            rate = envelope_check(report, run.trajectory, self.theta_C, {name: f"{name}_distance_rate_m_s"})
            envelope[f"{name}_approach_speed_m_s"] = rate[f"{name}_approach_speed_m_s"]
            envelope["checked"] = list(dict.fromkeys(envelope["checked"] + rate["checked"]))
            ok = ok and rate["ok"]
        return {"d_min_envelope_ok": bool(ok), "d_min_envelope": {k: v for k, v in envelope.items() if k != "ok"}}

    def scene(self) -> dict:
        return docking_scene(self)


def docking_scene(s: DockingScenario) -> dict:
    """``scene.json`` of a docking run: the camera, the station and its markers, the obstacle, the limits."""
    cam, station, cfg = s.camera, s.station, s.config
    scene = vehicle_scene(s.plant, cfg.vehicle.name, cfg.name, s.theta_C)
    scene.update({
        "p_star": [float(x) for x in s.p_star],
        "camera": {"fx_px": cam.fx_px, "fy_px": cam.fy_px, "cx_px": cam.cx_px, "cy_px": cam.cy_px,
                   "width_px": int(cam.width_px), "height_px": int(cam.height_px)},
        "obstacle": None if not cfg.obstacle.enabled else {
            "center_m": [float(x) for x in cfg.obstacle.center_m], "radius_m": float(cfg.obstacle.radius_m),
            "d_min_m": s.d_min_by_task.get("obstacle"), "distance": cfg.obstacle.distance},
        "markers_world_m": station.markers_world().tolist(),
        "station_position_m": [float(x) for x in station.position_m],
        "station_rotation": np.asarray(station.rotation).tolist(),
        "marker_side_m": float(cfg.dock.marker_side_m),
        "docked_camera_position_m": [float(x) for x in s.T_world_camera_docked[:3, 3]],
        "docking_feature_error": float(cfg.docking.feature_error),
        "bodies": body_scene(s.contact),
        "set_tasks": [{"name": t.name, "d_min_m": float(s.d_min_by_task[t.name]), "distance": cfg.obstacle.distance}
                      for t in s.set_task_list],
    })
    if cfg.insertion.enabled:
        ins, rec, mission = cfg.insertion, cfg.receptacle, s.mission_used
        scene["insertion"] = {
            "target_force_N": ins.axial_stiffness_N_m * ins.preload_m, "axial_stiffness_N_m": ins.axial_stiffness_N_m,
            "preload_m": ins.preload_m, "seat_radius_m": rec.seat_radius_m, "mouth_radius_m": rec.mouth_radius_m,
            "depth_m": rec.depth_m, "wall_thickness_m": rec.wall_thickness_m, "probe_radius_m": cfg.probe.radius_m,
            "probe_length_m": cfg.probe.length_m,
            "insertion_start_s": getattr(mission, "insertion_start_s", None),
            "latch_time_s": getattr(mission, "latched_at_s", None)}
    return scene


def build_docking(config: ScenarioConfig) -> DockingScenario:
    """The docking scenario of a validated config (its parts built)."""
    return DockingScenario(config)

"""Intervention: hold station in a current, bring the tool to a handle on a panel, and push on it with compliance
(docs/intervention.md).

**The task.** The vehicle (by default the packaged BlueROV2 Heavy with its Alpha 5 arm) starts with its tool some
way off a handle on a vertical panel, in a current the controller's model does not contain; the momentum observer
estimates and compensates the current's drag. The tool's pose task is in pose mode throughout, with the reference
of each phase:

* *approach*: the reference moves in a straight line (:class:`~uvms.sim.mission.PoseRamp`) from the tool's start
  to the standoff pose, ``approach.standoff_m`` before the handle's face with the tool's z axis along the push,
  and holds there. When the tool is within the approach tolerances for ``approach.settle_time_s``, the push starts.
* *push*: the reference moves on along the push direction until it is ``push.depth_m`` (δ) past the face. Seated,
  the tool pushes with the compliance of its task, F = K_c δ (eq. 17 at rest). The observer's compensation
  freezes at the push's start, so that it keeps cancelling the current and not the contact. The tool has
  *pushed* when the handle's contact force stays within ``push.force_tolerance`` of K_c δ for
  ``push.hold_time_s``: the run ends there.

**The hierarchy**, top down: one set-based limit task per arm joint (active when Algorithm 1's acceleration prior
says the joint would leave [θ_min + margin, θ_max − margin]); the tool's 6-D pose (a frame task in the tool's
frame); the vehicle's roll and pitch; the arm's posture over ``controller.posture_joints``. With 6 + 4 DOF the
stacked dimensions must add up to 10 (Assumption 1), so the posture holds two joints and gives one up to each
active limit task (eqs. 26-28): at most two limit tasks are active at once.

**Gains.** Each level's K and D are shaped by its natural inertia at the nominal configuration
(:func:`uvms.control.gains.shaped_gains`): one bandwidth and damping ratio per level, and the push direction's
stiffness K_c of its own. A pose task rather than image-based servoing: the handle's pose on a surveyed panel is
known, the wrist camera sees the handle only in the last centimetres, where its view is the jaw's own, and the
push's force law is a property of the pose task's compliance, K_c δ along its z axis.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from uvms.configfile import Finite, Integer, NonNegative, Positive, numbers
from uvms.control import CameraTask, JointTask, Level, RollPitchTask, TaskReference
from uvms.control.gains import level_inertias, set_task_dynamics, shaped_gains
from uvms.control.setbased import SetBasedTask
from uvms.dynamics import frame_pose
from uvms.errors import ConfigError
from uvms.model.shapes import Box, PlacedShape
from uvms.scenarios.base import Scenario, register
from uvms.scenarios.common import (
    actuation_of,
    controller_part,
    disturbance_observer,
    initial_state,
    last_values,
    plant_and_control_models,
    sensor_parts,
    set_task_activity,
    settings_summary,
    vehicle_scene,
)
from uvms.scenarios.config import (
    DisturbanceObserverKeys,
    InitialSection,
    PerVehicle,
    Position,
    ScenarioBase,
    VehicleSection,
    _Section,
    check_initial_velocity,
    check_joint_angles,
)
from uvms.scenarios.controllers import ControllerChoice, make_controller
from uvms.scenarios.environment import ContactSection, MaterialSection, body_scene, contact_model
from uvms.sim.engine import DivergenceLimits, Run, Simulation
from uvms.sim.mission import FrameTarget, Mission, PoseRamp, Probe
from uvms.sim.plant import Plant
from uvms.spatial import quat_to_rotation, rpy_to_quat

VEHICLE = "bluerov2-heavy-alpha5"
POSTURE_DEG = [180.0, 60.0, 140.0, 90.0]  # the Alpha 5 reaching forward, its jaw ahead of every other shape


class ToolSection(_Section):
    frame: str = "jaw"  # the tool's frame
    # the frame's axis that points out of the tool: a URDF frame's z is −z in uvms' FRD frames (docs/conventions.md)
    axis: Literal["z", "-z"] = "-z"
    tip_m: Positive = 0.06  # from the frame along that axis to the tool's tip (the jaw's collision box ends there)

    @property
    def sign(self) -> float:
        return -1.0 if self.axis == "-z" else 1.0


class HandleSection(_Section):
    position_m: Position = (0.85, 0.05, 0.25)  # the centre of the handle's face that the tool pushes, NED
    yaw_deg: Finite = 0.0  # heading of the push, into the panel
    pitch_deg: Finite = 0.0  # elevation of the push (FRD pitch: positive up, negative down into a sloped panel)
    half_extents_m: numbers(3, Positive) = (0.02, 0.10, 0.015)  # along the push, across it, vertical
    panel_half_extents_m: numbers(3, Positive) = (0.02, 0.60, 0.40)  # the panel behind the handle
    # the handle's contact: Coulomb friction regularized over 0.05 m/s, so that its slope μF/v_s on the wrist's
    # small roll inertia stays within what the contact substep integrates (0.01 m/s there makes the jaw chatter)
    material: MaterialSection = MaterialSection(friction=0.3, stiction_speed_m_s=0.05)


class ApproachSection(_Section):
    standoff_m: Positive = 0.05  # the tool's tip this far before the handle's face
    speed_m_s: Positive = 0.05  # of the reference, from the tool's start to the standoff pose
    position_tolerance_m: Positive = 0.005
    attitude_tolerance_deg: Positive = 2.0
    settle_time_s: NonNegative = 1.0


class PushSection(_Section):
    stiffness_N_m: Positive = 200.0  # K_c along the push (the tool's z axis)
    depth_m: Positive = 0.05  # δ: how far the reference ends past the handle's face
    speed_m_s: Positive = 0.02  # of the reference
    force_tolerance: Positive = 0.05  # the handle's force within this fraction of K_c δ
    hold_time_s: Positive = 2.0


class InterventionController(DisturbanceObserverKeys, ControllerChoice):
    disturbance_observer: bool = True
    tool_bandwidth_rad_s: Positive = 10.0  # ω of the tool's pose task (all directions but the push's)
    attitude_bandwidth_rad_s: Positive = 5.0  # ω of the vehicle's roll and pitch
    posture_bandwidth_rad_s: Positive = 2.0  # ω of the arm's posture
    # ω of a joint-limit task while active: stiff, as a held joint must resist the contact's torque on it alone
    # (the lower levels cannot help it), K = ω²Λ; ωh ≈ 0.5 at 100 Hz
    limit_bandwidth_rad_s: Positive = 50.0
    damping_ratio: Positive = 1.0  # ζ of every level
    posture_joints: tuple[Integer, Integer] = (0, 1)  # 0-based: the two joints the posture holds
    posture_deg: PerVehicle = POSTURE_DEG  # θ_C [deg], every joint (eq. 26 reads all of them)
    limit_margin_deg: NonNegative = 10.0  # the safe set of joint j: [θ_min + margin, θ_max − margin]
    singular_value_bound: Positive = 1e-6


class InterventionConfig(ScenarioBase):
    """The intervention scenario (``kind = "intervention"``)."""

    kind: Literal["intervention"] = "intervention"
    name: str = "intervention"
    vehicle: VehicleSection = VehicleSection(name=VEHICLE, current_m_s=(0.2, 0.0, 0.0))
    initial: InitialSection = InitialSection(position_m=(0.0, 0.0, 0.0), rpy_deg=(0.0, 0.0, 0.0),
                                             joint_angles_deg=POSTURE_DEG)
    tool: ToolSection = ToolSection()
    handle: HandleSection = HandleSection()
    approach: ApproachSection = ApproachSection()
    push: PushSection = PushSection()
    controller: InterventionController = InterventionController()
    contact: ContactSection = ContactSection(dt_s=0.0025)  # the contact substep (the jaw's contact needs no finer)


def handle_frame(handle: HandleSection) -> np.ndarray:
    """T_world_handle: at the centre of the handle's face, x along the push (into the panel), R = R_z(yaw) R_y(pitch)
    (ZYX Euler angles, no roll)."""
    T = np.eye(4)
    T[:3, :3] = quat_to_rotation(rpy_to_quat(0.0, math.radians(handle.pitch_deg), math.radians(handle.yaw_deg)))
    T[:3, 3] = handle.position_m
    return T


def handle_bodies(handle: HandleSection) -> tuple[PlacedShape, PlacedShape]:
    """The handle (a bar standing out of the panel) and the panel behind it, as boxes."""
    T = handle_frame(handle)
    R, n = T[:3, :3], T[:3, 0]
    bar, plate = handle.half_extents_m, handle.panel_half_extents_m
    centre = T[:3, 3] + bar[0] * n
    return (PlacedShape("handle", Box(tuple(bar)), None, R, centre),
            PlacedShape("panel", Box(tuple(plate)), None, R, centre + (bar[0] + plate[0]) * n))


def tool_pose_facing(T_handle: np.ndarray, R_start: np.ndarray, tool: ToolSection, gap_m: float) -> np.ndarray:
    """The tool frame's pose with the tool's axis along the push, its tip ``gap_m`` before the handle's face, and
    its x axis the start's x turned about the least (the wrist's roll kept)."""
    n = T_handle[:3, 0]
    x = R_start[:, 0] - (R_start[:, 0] @ n) * n
    if np.linalg.norm(x) < 1e-6:
        x = R_start[:, 1] - (R_start[:, 1] @ n) * n
    x /= np.linalg.norm(x)
    z = tool.sign * n
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = T_handle[:3, 3] - (gap_m + tool.tip_m) * n
    return T


class InterventionMission(Mission):
    """The approach, then the push (module docstring)."""

    state_fields = ("phase", "push_start_s", "pushed_at_s")

    def __init__(self, scenario, **fields):
        self.scenario = scenario
        self.phase = "approach"
        self.push_start_s = math.nan
        self.pushed_at_s = math.nan
        super().__init__(**fields)

    def on_event(self, t: float, sim=None) -> bool:
        if self.phase == "push":
            self.pushed_at_s = t
            return True
        s = self.scenario
        push = s.config.push
        self.ramp = PoseRamp("tool", s.T_standoff, s.T_handle[:3, 0], push.speed_m_s, t,
                             s.config.approach.standoff_m + push.depth_m)
        self.phase, self.push_start_s = "push", t
        self.criteria = {"latch_force_error_N": push.force_tolerance * s.push_force_reference_N}
        self.settle_periods = round(push.hold_time_s / s.config.control_period_s)
        self.event_reason = (f"pushed: {s.push_force_reference_N:g} N ± {100 * push.force_tolerance:g} % for "
                             f"{push.hold_time_s:g} s")
        self.freeze_compensation = True  # the observer's compensation keeps the current's drag, not the contact
        return False


@register
class InterventionScenario(Scenario):
    """Station keeping, the tool to a handle, and a compliant push (module docstring)."""

    kind = "intervention"
    config_class = InterventionConfig
    summary_line = "BlueROV2 Heavy + Alpha 5 in a current: the tool to a handle, then a compliant push (K_c δ)"
    packaged_file = "intervention.toml"
    figures = ("fig6_actuators", "fig7_joint_angles")
    summary_fields = (
        "status", "reason", "pushed", "push_force_N", "push_force_reference_N", "push_force_error",
        "push_start_s", "push_time_s", "min_joint_limit_margin_rad", "limit_activations", "collision",
        "min_hull_clearance_m", "max_contact_force_N", "max_thrust_N", "max_joint_torque_Nm", "saturated_fraction",
        "sim_time_s", "wall_time_s", "setup_time_s", "real_time_factor", "periods_compiled", "periods_python")

    def __init__(self, config: InterventionConfig):
        super().__init__(config)
        self.plant, self.control_model = plant_and_control_models(config.vehicle)
        plant, n, cc, name = self.plant, self.plant.n_joints, config.controller, config.vehicle.name
        if n != 4:  # Assumption 1: the tool 6 + roll and pitch 2 + the posture 2 = 6 + 4 DOF
            raise ConfigError("vehicle.name", f"vehicle {name!r} has {n} joints",
                              "a vehicle with an arm of 4 joints (the tool's 6 + roll and pitch 2 + the posture's 2 "
                              "= its 10 DOF)")
        check_joint_angles("initial.joint_angles_deg", config.initial.joint_angles_deg, plant, name)
        check_joint_angles("controller.posture_deg", cc.posture_deg, plant, name)
        check_initial_velocity(config.initial.velocity, plant, name)
        if config.tool.frame not in plant.frame_names:
            raise ConfigError("tool.frame", f"vehicle {name!r} has no frame {config.tool.frame!r}",
                              f"one of {list(plant.frame_names)}")
        posture = tuple(cc.posture_joints)
        if len(set(posture)) != 2 or not all(0 <= j < n for j in posture):
            raise ConfigError("controller.posture_joints", f"got {list(posture)}",
                              f"two distinct joint indices in [0, {n})")
        self.q0, self.zeta0 = initial_state(plant, config.initial)
        self.theta_C = np.radians(cc.posture_deg)
        self.posture = posture
        self.T_handle = handle_frame(config.handle)
        self.T_tool0 = frame_pose(plant, self.q0, config.tool.frame)
        self.T_standoff = tool_pose_facing(self.T_handle, self.T_tool0[:3, :3], config.tool, config.approach.standoff_m)
        self.push_force_reference_N = config.push.stiffness_N_m * config.push.depth_m
        self.limits = [joint.angle_limits_rad for joint in plant.description.joints]
        margin = math.radians(cc.limit_margin_deg)
        for j, (lo, hi) in enumerate(self.limits):
            if not lo + margin < hi - margin:
                raise ConfigError("controller.limit_margin_deg", f"{cc.limit_margin_deg:g} deg leaves joint {j} "
                                  f"no safe set in [{math.degrees(lo):g}, {math.degrees(hi):g}] deg",
                                  "a margin below half of every joint's range")
        self.levels = self.hierarchy()
        self.set_tasks = self.limit_tasks(margin)
        self.controller = make_controller(
            cc, self.control_model, self.levels, self.set_tasks, self.q_nominal,
            joint_task="posture", singular_value_bound=cc.singular_value_bound,
            observer=disturbance_observer(cc, self.control_model.nv, config.control_period_s))
        self.actuation = actuation_of(plant, config.actuators, config.control_period_s)
        own = [(shape, config.handle.material) for shape in handle_bodies(config.handle)]
        self.contact = contact_model(plant, config.contact, config.bodies, own)
        self.mission_used: InterventionMission | None = None

    @property
    def q_nominal(self) -> np.ndarray:
        """Where the gains are shaped: the start with the joints at θ_C."""
        q = np.array(self.q0)
        q[7:] = self.theta_C
        return q

    def hierarchy(self) -> list[Level]:
        """The regular levels with their inertia-shaped gains: the tool, roll and pitch, the posture."""
        cc, n = self.config.controller, self.plant.n_joints
        tasks = [CameraTask(name="tool", frame=self.config.tool.frame), RollPitchTask(),
                 JointTask(name="posture", joints=self.posture, n_joints=n)]
        inertias = level_inertias(self.control_model, self.q_nominal, [Level(t, 0.0, 0.0) for t in tasks])
        z = cc.damping_ratio
        gains = [shaped_gains(inertias[0], cc.tool_bandwidth_rad_s, z, axis=[0, 0, 1, 0, 0, 0],
                              axis_stiffness=self.config.push.stiffness_N_m),
                 shaped_gains(inertias[1], cc.attitude_bandwidth_rad_s, z),
                 shaped_gains(inertias[2], cc.posture_bandwidth_rad_s, z)]
        return [Level(task, K, D) for task, (K, D) in zip(tasks, gains)]

    def limit_tasks(self, margin: float) -> list[SetBasedTask]:
        """One set task per joint: θ_j in [θ_min + margin, θ_max − margin], stiffness and damping shaped by its
        inertia at the top of the hierarchy."""
        cc, n = self.config.controller, self.plant.n_joints
        out = []
        for j, (lo, hi) in enumerate(self.limits):
            task = JointTask(name=f"limit_{j + 1}", joints=(j,), n_joints=n)
            provisional = SetBasedTask(task, lower=lo + margin, upper=hi - margin)
            lam = set_task_dynamics(self.control_model, self.q_nominal, provisional).inertia[0]
            w = cc.limit_bandwidth_rad_s
            out.append(SetBasedTask(task, lower=lo + margin, upper=hi - margin, stiffness=w * w * lam,
                                    damping=2.0 * cc.damping_ratio * w * lam))
        return out

    def mission(self) -> InterventionMission:
        cfg = self.config
        ap = cfg.approach
        p0, p1 = self.T_tool0[:3, 3], self.T_standoff[:3, 3]
        distance = float(np.linalg.norm(p1 - p0))
        direction = (p1 - p0) / distance if distance > 0.0 else np.array([1.0, 0.0, 0.0])
        n = len(self.posture)
        frame = self.plant.frame_index(cfg.tool.frame)
        funnel = self.T_handle.copy()
        funnel[:3, :2] *= -1.0  # the probe's frame: x out of the handle's face (towards the tool)
        mission = InterventionMission(
            self,
            references={"tool": TaskReference(self.T_standoff, np.zeros(6), np.zeros(6)),
                        "attitude": TaskReference(np.zeros(2), np.zeros(2), np.zeros(2)),
                        "posture": TaskReference(self.theta_C[list(self.posture)], np.zeros(n), np.zeros(n))},
            criteria={"tool_position_error_m": ap.position_tolerance_m,
                      "tool_attitude_error_deg": ap.attitude_tolerance_deg},
            settle_periods=round(ap.settle_time_s / cfg.control_period_s), watch_events=True,
            event_reason="the tool at its standoff",
            ramp=PoseRamp("tool", self.T_tool0, direction, ap.speed_m_s, 0.0, distance, R1=self.T_standoff[:3, :3]),
            targets=(FrameTarget("tool", frame, self.T_standoff),),
            probe=Probe(frame, cfg.tool.sign * cfg.tool.tip_m, funnel, self.contact.body_names.index("handle"),
                        self.push_force_reference_N))
        self.mission_used = mission
        return mission

    def simulation(self, controller=None, sensors=()) -> Simulation:
        """The closed loop (``controller``, ``sensors``: objects of the plug-in protocols of
        :mod:`uvms.sim.plugins`, in place of the scenario's controller and as sensors of its own)."""
        cfg = self.config
        sim = cfg.simulation
        part = controller_part(cfg.controller, self.control_model, lambda: self.controller, controller)
        return Simulation(
            plant=Plant(self.plant, sim.dt_s, cfg.substeps, contact=self.contact), controller=part,
            actuation=self.actuation, mission=self.mission(), q0=self.q0, zeta0=self.zeta0,
            period_s=cfg.control_period_s, sensors=sensor_parts(cfg, self.plant, sensors),
            limits=DivergenceLimits(sim.max_speed_m_s, sim.max_rate_rad_s))

    def joint_limit_margin_rad(self, traj) -> float:
        """The smallest distance of any joint to its limit over the log (negative: a limit crossed) [rad]."""
        n = self.plant.n_joints
        lo = np.array([a for a, _ in self.limits])
        hi = np.array([b for _, b in self.limits])
        best = math.inf
        for block in traj.chunks([f"theta_{j + 1}_rad" for j in range(n)]):
            if len(block):
                best = min(best, float(np.minimum(block - lo, hi - block).min()))
        return best

    def summarize(self, run: Run) -> dict:
        cfg, traj = self.config, run.trajectory
        mission = self.mission_used
        push = cfg.push
        pushed = bool(run.event and mission is not None and not math.isnan(mission.pushed_at_s))
        force = math.nan
        if pushed:
            t = traj["t_s"]
            hold = t >= mission.pushed_at_s - push.hold_time_s
            force = float(np.mean(traj["handle_contact_force_N"][hold]))
        target = self.push_force_reference_N
        activations, _ = set_task_activity(traj, [st.name for st in self.set_tasks])
        last = last_values(traj)
        return {
            "kind": self.kind,
            "status": run.status,
            "reason": run.reason,
            "pushed": pushed,
            "push_force_N": force,
            "push_force_reference_N": target,
            "push_force_error": abs(force - target) / target if pushed else math.nan,
            "push_stiffness_N_m": push.stiffness_N_m,
            "push_depth_m": push.depth_m,
            "push_start_s": mission.push_start_s if mission is not None else math.nan,
            "push_time_s": mission.pushed_at_s if pushed else math.nan,
            "min_joint_limit_margin_rad": self.joint_limit_margin_rad(traj),
            "limit_margin_rad": math.radians(cfg.controller.limit_margin_deg),
            "limit_activations": int(sum(activations)),
            "limit_activations_per_joint": activations,
            "final_tool_axial_m": last("probe_axial_m"),
            "final_tool_radial_m": last("probe_radial_m"),
            "vehicle": cfg.vehicle.name,
            **settings_summary(run, cfg, ("handle",)),
        }

    def scene(self) -> dict:
        scene = vehicle_scene(self.plant, self.config.vehicle.name, self.config.name, self.theta_C)
        scene["bodies"] = body_scene(self.contact)
        scene["docked_camera_position_m"] = [float(x) for x in self.T_standoff[:3, 3]]
        scene.update(title="Intervention: a compliant push on a handle", camera_target_label="tool standoff")
        return scene

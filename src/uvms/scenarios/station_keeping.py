"""Station keeping: the camera holds a pose against a current the controller does not know.

The camera task regulates the camera pose (pose mode: K_c > 0, x̃_c = [R_cᵀ(p_c − p_d); log(R_dᵀR_c)]) at the top
of the hierarchy, the joint task holds the C-shape below it; no sensor, no set task. The plant has the current and
quadratic drag, the controller's model neither, so the current is a disturbance that the camera stiffness
rejects (to x̃ ≈ F/K: no integral action). Built from the engine's parts, it runs compiled like docking.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from uvms.configfile import Finite, NonNegative, Positive, numbers
from uvms.control import CameraTask, JointTask, Level, TaskReference
from uvms.dynamics import frame_pose
from uvms.scenarios.base import Scenario, register
from uvms.scenarios.common import (
    actuation_of,
    controller_part,
    disturbance_observer,
    initial_state,
    last_values,
    plant_and_control_models,
    sensor_parts,
    settings_summary,
    vehicle_scene,
)
from uvms.scenarios.config import (
    DisturbanceObserverKeys,
    PerVehicle,
    Position,
    ScenarioBase,
    VehicleSection,
    _Section,
    check_initial_velocity,
    check_joint_angles,
)
from uvms.scenarios.controllers import (
    ControllerChoice,
    make_controller,
    nominal_configuration,
)
from uvms.scenarios.environment import body_scene, contact_model
from uvms.sim.engine import DivergenceLimits, Run, Simulation
from uvms.sim.mission import FrameTarget, Mission
from uvms.sim.plant import Plant
from uvms.spatial import quat_to_rotation, rpy_to_quat

CameraGains = numbers(6, NonNegative, as_list=True)  # [linear ×3, angular ×3]


class HoldSection(_Section):
    position_m: Position | None = None  # camera position to hold, inertial NED; omitted: where it starts
    rpy_deg: numbers(3, Finite) | None = None  # camera attitude to hold (roll, pitch, yaw of R_world_camera)


class StationKeepingController(DisturbanceObserverKeys, ControllerChoice):
    camera_stiffness: CameraGains = [2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0]  # K_c [N/m ×3, N m/rad ×3]
    camera_damping: CameraGains = [400.0, 400.0, 400.0, 40.0, 40.0, 40.0]  # D_c [N s/m ×3, N m s/rad ×3]
    joint_stiffness: NonNegative = 20.0  # K_θ [N m/rad]
    joint_damping: NonNegative = 15.0  # D_θ [N m s/rad]
    joint_reference_deg: PerVehicle = [45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0]  # θ_C (the C-shape)
    singular_value_bound: Positive = 1e-6


class HoldCriteria(_Section):
    position_error_m: Positive = 0.01  # camera position error bound once settled
    attitude_error_deg: Positive = 1.0  # camera attitude error bound once settled
    after_s: NonNegative = 20.0  # the bounds hold from this time on


class StationKeepingConfig(ScenarioBase):
    """The station-keeping scenario (``kind = "station_keeping"``)."""

    kind: Literal["station_keeping"] = "station_keeping"
    name: str = "station-keeping"
    vehicle: VehicleSection = VehicleSection(current_m_s=(0.2, 0.0, 0.0))
    hold: HoldSection = HoldSection()
    controller: StationKeepingController = StationKeepingController()
    holding: HoldCriteria = HoldCriteria()


@register
class StationKeepingScenario(Scenario):
    """Hold the camera pose in a current: pose-mode camera task over the joint task."""

    kind = "station_keeping"
    config_class = StationKeepingConfig
    summary_line = "hold the camera pose against a 0.2 m/s current the controller does not know"
    packaged_file = "station-keeping.toml"
    figures = ("fig6_actuators", "fig7_joint_angles")
    summary_fields = (
        "status", "reason", "held", "max_position_error_after_m", "max_attitude_error_after_deg",
        "final_position_error_m", "final_attitude_error_deg", "collision", "min_hull_clearance_m",
        "max_contact_force_N", "max_thrust_N", "max_joint_torque_Nm",
        "saturated_fraction", "sim_time_s", "wall_time_s", "setup_time_s", "real_time_factor", "periods_compiled",
        "periods_python")

    def __init__(self, config: StationKeepingConfig):
        super().__init__(config)
        self.plant, self.control_model = plant_and_control_models(config.vehicle)
        n = self.plant.n_joints
        cc, name = config.controller, config.vehicle.name
        check_joint_angles("initial.joint_angles_deg", config.initial.joint_angles_deg, self.plant, name)
        check_joint_angles("controller.joint_reference_deg", cc.joint_reference_deg, self.plant, name)
        check_initial_velocity(config.initial.velocity, self.plant, name)
        self.q0, self.zeta0 = initial_state(self.plant, config.initial)
        start = frame_pose(self.plant, self.q0, "camera")
        hold = config.hold
        self.T_hold = start.copy()
        if hold.position_m is not None:
            self.T_hold[:3, 3] = hold.position_m
        if hold.rpy_deg is not None:
            self.T_hold[:3, :3] = quat_to_rotation(rpy_to_quat(*np.radians(hold.rpy_deg)))
        self.theta_C = np.radians(cc.joint_reference_deg)
        self.controller = make_controller(
            cc, self.control_model,
            [Level(CameraTask(), np.array(cc.camera_stiffness), np.array(cc.camera_damping)),
             Level(JointTask(n_joints=n), cc.joint_stiffness, cc.joint_damping)], (),
            nominal_configuration(self.q0, self.theta_C), set_based=False,
            singular_value_bound=cc.singular_value_bound,
            observer=disturbance_observer(cc, self.control_model.nv, config.control_period_s))
        self.actuation = actuation_of(self.plant, config.actuators, config.control_period_s)
        self.contact = contact_model(self.plant, config.contact, config.bodies)

    def simulation(self, controller=None, sensors=()) -> Simulation:
        """The closed loop (``controller``, ``sensors``: objects of the plug-in protocols of
        :mod:`uvms.sim.plugins`, in place of the scenario's controller and as sensors of its own)."""
        cfg = self.config
        n = len(self.theta_C)
        mission = Mission(references={"camera": TaskReference(self.T_hold, np.zeros(6), np.zeros(6)),
                                      "joints": TaskReference(self.theta_C, np.zeros(n), np.zeros(n))},
                          targets=(FrameTarget("camera", self.plant.frame_index("camera"), self.T_hold),))
        sim = cfg.simulation
        part = controller_part(cfg.controller, self.control_model, lambda: self.controller, controller)
        return Simulation(
            plant=Plant(self.plant, sim.dt_s, cfg.substeps, contact=self.contact), controller=part,
            actuation=self.actuation, mission=mission, q0=self.q0, zeta0=self.zeta0, period_s=cfg.control_period_s,
            sensors=sensor_parts(cfg, self.plant, sensors),
            limits=DivergenceLimits(sim.max_speed_m_s, sim.max_rate_rad_s))

    def summarize(self, run: Run) -> dict:
        cfg, traj = self.config, run.trajectory
        crit = cfg.holding
        position, attitude = (float(x) for x in traj.maxima(("camera_position_error_m", "camera_attitude_error_deg"),
                                                             since_t_s=crit.after_s))
        last = last_values(traj)
        return {
            "kind": self.kind,
            "status": run.status,
            "reason": run.reason,
            "held": bool(run.status == "ok" and position < crit.position_error_m
                         and attitude < crit.attitude_error_deg),
            "max_position_error_after_m": position,
            "max_attitude_error_after_deg": attitude,
            "settle_time_s": crit.after_s,
            "final_position_error_m": last("camera_position_error_m"),
            "final_attitude_error_deg": last("camera_attitude_error_deg"),
            **settings_summary(run, cfg),
        }

    def scene(self) -> dict:
        scene = vehicle_scene(self.plant, self.config.vehicle.name, self.config.name, self.theta_C)
        scene["bodies"] = body_scene(self.contact)
        scene["docked_camera_position_m"] = [float(x) for x in self.T_hold[:3, 3]]
        scene.update(title="Station keeping in a current", camera_target_label="held camera position")
        return scene

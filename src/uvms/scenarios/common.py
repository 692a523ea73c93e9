"""What every scenario kind builds the same way: the plant and controller models, the initial state, the
actuation, the controller part (built-in or the user's), the user's sensors, and the summary fields that every
run reports (actuators, contact, the set tasks' activity read from the log, how many periods ran compiled).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from uvms.actuators import FirstOrderLag, ThrusterAllocator
from uvms.control.observer import DisturbanceObserver
from uvms.model.vehicle import VehicleModel, load_vehicle, with_parameter_errors
from uvms.sim.actuation import Actuation
from uvms.sim.control import BuiltinController
from uvms.sim.engine import Run
from uvms.sim.plugins import PluginController, PluginSensor, build_part
from uvms.spatial import rpy_to_quat
from uvms.vision import PinholeCamera


def plant_and_control_models(vc) -> tuple[VehicleModel, VehicleModel]:
    """The plant (drag and current as configured) and the controller's model (linear damping, no current, the
    relative parameter errors of ``[vehicle]``)."""
    plant = load_vehicle(vc.name, quadratic_drag=vc.quadratic_drag, current_m_s=vc.current_m_s)
    control_model = with_parameter_errors(
        load_vehicle(vc.name), added_mass=vc.added_mass_error, damping=vc.damping_error, mass=vc.mass_error)
    return plant, control_model


def initial_state(plant: VehicleModel, initial) -> tuple[np.ndarray, np.ndarray]:
    """(q0, ζ0) of an ``[initial]`` section (checked against the vehicle by the scenario's config checks)."""
    q0 = plant.neutral_configuration()
    q0[0:3] = initial.position_m
    q0[3:7] = rpy_to_quat(*np.radians(initial.rpy_deg))
    q0[7:] = np.radians(initial.joint_angles_deg)
    zeta0 = np.zeros(plant.nv)
    if initial.velocity is not None:
        zeta0[:] = initial.velocity
    return q0, zeta0


def actuation_of(plant: VehicleModel, actuators, period_s: float) -> Actuation:
    """Allocation with the configured saturation, and the thruster lag: the scenario's time constant if set,
    else each thruster's own from the vehicle file."""
    T = np.zeros(plant.n_thrusters + plant.n_joints)
    T[: plant.n_thrusters] = (actuators.thruster_time_constant_s or
                              [t.time_constant_s for t in plant.description.thrusters])
    return Actuation(ThrusterAllocator(plant, actuators.saturation), FirstOrderLag(T) if T.any() else None, period_s)


def camera_of(plant: VehicleModel) -> PinholeCamera:
    """The pinhole camera of the vehicle's camera mount (checked to exist by the scenario's config checks)."""
    mount = plant.description.camera
    return PinholeCamera(mount.width_px, mount.height_px, mount.fx_px, mount.fy_px, mount.cx_px, mount.cy_px)


def disturbance_observer(cc, nv: int, period_s: float) -> DisturbanceObserver | None:
    """The controller's momentum observer of a ``[controller]`` section (None when ``disturbance_observer`` is
    off, or when the controller is the user's)."""
    if not cc.disturbance_observer or getattr(cc, "plugin", None):
        return None
    return DisturbanceObserver(nv, cc.observer_gain_per_s, period_s, compensate=cc.compensate_disturbance,
                               compensation_time_constant_s=cc.compensation_time_constant_s,
                               freeze_threshold=cc.compensation_freeze_threshold, in_prior=cc.observer_in_prior,
                               applied_force=cc.observer_force)


def controller_part(cc, control_model: VehicleModel, builtin: Callable[[], object], controller=None):
    """The controller of a scenario: ``controller`` (an object of the plug-in protocol) when given, else the
    user's class of ``controller.plugin`` when set, else the built-in one ``builtin()`` builds."""
    if controller is not None:
        return PluginController(controller, control_model.nv, spec=type(controller).__qualname__)
    spec = getattr(cc, "plugin", None)
    if spec:
        return PluginController(build_part(spec, control_model, cc.options, "controller.plugin"),
                                control_model.nv, spec=spec)
    return BuiltinController(builtin())


def sensor_parts(config, plant: VehicleModel, extra=()) -> tuple[PluginSensor, ...]:
    """The user's sensors of ``[[sensors]]`` (and ``extra`` objects of the sensor protocol), on the plant's
    model."""
    out = []
    for i, s in enumerate(config.sensors):
        field = f"sensors[{i}].plugin"
        route = None if s.route is None else s.route.model_dump(exclude_none=True)
        out.append(PluginSensor(build_part(s.plugin, plant, s.options, field), s.name, spec=s.plugin, route=route))
    for obj in extra:
        name = getattr(obj, "name", None) or type(obj).__name__.lower()
        out.append(PluginSensor(obj, name, spec=type(obj).__qualname__))
    names = [p.name for p in out]
    if len(set(names)) != len(names):
        from uvms.errors import ConfigError

        raise ConfigError("sensors.name", f"duplicate sensor names {names}", "a name of its own for every sensor")
    return tuple(out)


# --- what a run means (every scenario) ----------------------------------------------------------------------------
def last_values(traj) -> Callable[[str], float]:
    """A function of a column name giving its value in the last row of ``traj`` (NaN for an empty log)."""
    row = traj.last()
    return lambda column: float(row[traj.index(column)]) if row is not None else math.nan


def loop_summary(run: Run, period_s: float) -> dict:
    """The summary fields every scenario shares: actuator peaks, saturation, times, and how many control
    periods ran in the compiled loop and in Python (read block by block)."""
    traj = run.trajectory
    thrust, torque = traj.group_columns("thrust"), traj.group_columns("joint_torque")
    peaks = traj.maxima(thrust + torque, absolute=True)  # one pass over the log

    def peak(values: np.ndarray) -> float:
        return float(values.max()) if len(values) and len(traj) else 0.0

    return {
        "max_thrust_N": peak(peaks[:len(thrust)]),
        "max_joint_torque_Nm": peak(peaks[len(thrust):]),
        "saturated_fraction": run.saturated_steps / run.control_steps if run.control_steps else 0.0,
        "sim_time_s": run.t_end_s,
        "wall_time_s": run.wall_time_s,
        "setup_time_s": run.setup_time_s,
        "real_time_factor": run.real_time_factor(period_s),
        "periods_compiled": run.periods_compiled,
        "periods_python": run.periods_python,
    }


def settings_summary(run: Run, cfg, intended: tuple[str, ...] = ()) -> dict:
    """The fields of a pose-holding scenario's summary after its own: the current and the controller, the hull's
    contact (:func:`contact_summary`), the observer, the loop (:func:`loop_summary`) and the simulation's
    settings."""
    return {
        "current_m_s": list(cfg.vehicle.current_m_s),
        "controller": cfg.controller.plugin or cfg.controller.kind,
        **contact_summary(run, intended),
        "disturbance_observer": cfg.controller.disturbance_observer,
        **loop_summary(run, cfg.control_period_s),
        "seed": cfg.simulation.seed,
        "control_rate_hz": cfg.simulation.control_rate_hz,
        "dt_s": cfg.simulation.dt_s,
    }


def contact_summary(run: Run, intended: tuple[str, ...] = ()) -> dict:
    """The summary fields of the hull's contact (every scenario): ``collision`` (the vehicle's shapes penetrated a
    body other than the ``intended`` ones, which the mission means to touch: the station in an insertion), the
    smallest clearance, the largest contact force and the time in contact with any body, and the same per body
    under ``bodies``."""
    overall, per_body = run.contact_summary()
    hit = any(b["min_hull_clearance_m"] < 0.0 for name, b in per_body.items() if name not in intended)
    return {"collision": bool(hit), **overall, "bodies": per_body}


def set_task_activity(traj, names) -> tuple[list[int], int]:
    """(activations per set task, excluded-joint switches), read from the log: an activation is a period whose
    ``<task>_task_active`` is 1 after a period where it was 0 (or the first); a switch is a change of the first
    slot's excluded joint from one joint to another, the last joint remembered across deactivations."""
    columns = [f"{name}_task_active" for name in names]
    activations = [0] * len(names)
    switches, previous_joint = 0, 0
    previous = np.zeros(len(names))
    has_excluded = "excluded_joint" in traj.columns
    for block in traj.chunks(columns + (["excluded_joint"] if has_excluded else [])):
        active = block[:, :len(names)]
        for i in range(len(names)):
            column = np.concatenate([[previous[i]], active[:, i]])
            activations[i] += int(np.sum((column[1:] > 0.0) & (column[:-1] == 0.0)))
        if len(block):
            previous = active[-1].copy()
        if has_excluded:
            for joint in block[:, -1].astype(int):
                if joint:
                    switches += int(previous_joint != 0 and joint != previous_joint)
                    previous_joint = joint
    return activations, switches


def base_origin_distance(traj, center_m) -> float:
    """The smallest distance of the base origin to a point over the log (the paper's collision measure, at the
    control rate)."""
    c = np.asarray(center_m, dtype=float)
    best = math.inf
    for block in traj.chunks(["base_x_m", "base_y_m", "base_z_m"]):
        if len(block):
            best = min(best, float(np.sqrt(((block - c) ** 2).sum(axis=1)).min()))
    return best


def vehicle_scene(plant: VehicleModel, vehicle_name: str, name: str, theta_C) -> dict:
    """The scene entries of the vehicle (what the 3-D view and the actuator figures need)."""
    return {
        "name": name,
        "vehicle": vehicle_name,
        "thrust_limits_N": [float(x) for x in plant.thrust_limits_N],
        "joint_torque_limits_Nm": [float(x) for x in plant.joint_torque_limits_Nm],
        "theta_C_rad": [float(x) for x in theta_C],
        "link_lengths_m": [float(link.length_m) for link in plant.description.links],
    }

"""Scenario configuration: TOML files validated by pydantic models (the docking scenario's, and the sections
that other scenario kinds share).

Unknown keys are rejected and every bad value names its field (``obstacle.radius_m``, ``obstacle.center_m[1]``)
and what is allowed. Every number is finite unless its comment says ``inf`` is allowed (the divergence limits,
the freeze threshold of the compensation).
Any key can be overridden with ``KEY=VALUE`` (VALUE in TOML syntax: ``obstacle.center_m=[-1.2, 0.1, 0.2]``).

What depends on the vehicle (the number of joint angles, the joint limits, the image size) is checked when the
scenario is built, by :func:`check_against_vehicle`.
"""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, Field, field_validator, model_validator

from uvms.configfile import (
    Finite,
    Integer,
    InvalidValue,
    NonNegative,
    Position,
    Positive,
    PositiveOrInf,
    Vec3,
    numbers,
)
from uvms.configfile import Section as _Section
from uvms.scenarios.camera import CameraSection, WaterSection, check_camera
from uvms.scenarios.controllers import ControllerChoice
from uvms.scenarios.environment import BodySection, ContactSection, MaterialSection, check_body_names
from uvms.scenarios.insertion import InsertionSection, ProbeSection, ReceptacleSection
from uvms.errors import ConfigError, VisibilityError

if TYPE_CHECKING:
    from uvms.model.vehicle import VehicleModel

MAX_RELATIVE_ERROR = 10.0  # +1000 %: a controller model further off is a model of another vehicle
MAX_SUBSTEPS = 100_000  # plant steps in one control period, at most

RelativeError = Annotated[Finite, Field(gt=-1.0, le=MAX_RELATIVE_ERROR)]  # a parameter is scaled by (1 + error)
PerVehicle = numbers()  # a list whose length (and limits) the builder checks against the vehicle
CameraDamping = numbers(6, NonNegative, as_list=True)  # D_c [N s/m ×3, N m s/rad ×3]


class VehicleSection(_Section):
    name: str = "aiauv"  # built-in vehicle or path to a vehicle TOML
    quadratic_drag: bool = True  # plant only; the controller model has linear damping
    current_m_s: Vec3 = (0.0, 0.0, 0.0)  # uniform ocean current, inertial frame (plant only)
    added_mass_error: RelativeError = 0.0  # controller model: M_A × (1 + error)
    damping_error: RelativeError = 0.0  # controller model: linear damping × (1 + error)
    mass_error: RelativeError = 0.0  # controller model: rigid-body inertia × (1 + error)

    @field_validator("name")
    @classmethod
    def _known_vehicle(cls, name: str) -> str:
        from uvms.model.loader import resolve_vehicle_path

        try:
            path = resolve_vehicle_path(name)
        except ConfigError as exc:
            raise InvalidValue(exc.problem, exc.allowed) from None
        if not path.is_file():
            from uvms.model.loader import builtin_vehicles

            problem = f"{name!r} is not a file" if path.exists() else f"no such file {name!r}"
            raise InvalidValue(problem, f"a vehicle TOML file or one of {builtin_vehicles()}")
        return name


class InitialSection(_Section):
    position_m: Position = (0.5, -0.3, 0.4)  # base origin, inertial NED
    rpy_deg: Vec3 = (0.0, 0.0, 10.0)  # base roll, pitch, yaw
    joint_angles_deg: PerVehicle = [45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0]
    velocity: PerVehicle | None = None  # ζ(0) (nv); default at rest


class DockSection(_Section):
    position_m: Position = (-3.0, 1.876, 0.0)  # centre of the connector on the station face, inertial NED
    yaw_deg: Finite = 0.0  # heading of the face's outward normal
    marker_side_m: Positive = 0.30  # the four markers sit on a square of this side around the connector
    standoff_m: Positive = 0.5  # camera distance from the face when docked
    station_size_m: numbers(3, Positive) = (0.5, 1.2, 1.2)  # the station: a box behind its face (depth, width, height)
    station_material: MaterialSection | None = None  # default: contact.material
    marker_dictionary: str = "apriltag_36h11"  # the rendered camera's markers (an OpenCV ArUco/AprilTag dictionary)
    marker_size_m: Positive = 0.15  # their printed side (the black square)


class ObstacleSection(_Section):
    """The spherical obstacle, and the set-based avoidance of it and of any other body of the environment."""

    enabled: bool = True
    center_m: Position = (-1.2, -0.55, 0.25)
    radius_m: Positive = 0.3  # d_r
    d_min_m: Positive | None = None  # safe-set bound (base: > the radius; hull: a clearance); omitted: eq. 25
    material: MaterialSection | None = None  # of its contact with the hull; default: contact.material
    distance: Literal["base", "hull"] = "base"  # the set task: base origin to a sphere's centre (the paper), or hull
    avoid: list[str] = ["obstacle"]  # the bodies with a set task, in priority order: "obstacle", [[bodies]]
    hull_softness_m: NonNegative = 0.02  # 1/κ of the smooth minimum over the hull's links (0: the exact minimum)
    d_min_joint_spread_deg: Annotated[Finite, Field(gt=0.0, le=180.0)] = 30.0  # eq. 25's envelope: |θ − θ_C| ≤ this
    d_min_attitude_deg: Annotated[Finite, Field(gt=0.0, le=90.0)] = 10.0  # |roll|, |pitch| ≤ this
    d_min_joint_rate_rad_s: Positive | None = None  # |θ̇| ≤ this in eq. 25's envelope; omitted: ibvs.max_angular_rad_s
    d_min_fixed_point: bool = True  # eq. 25's task dynamics bounded at σ = d_min (false: at d_min_evaluated_at_m)
    d_min_evaluated_at_m: Positive = 1.0  # the body's distance for them when d_min_fixed_point is false
    d_min_method: Literal["corners", "energy"] = "energy"  # eq. 25's penetration bound (uvms.analysis.safezone)


class IBVSSection(_Section):
    gain: Positive = 0.3  # λ [1/s] of eq. 22
    depth: Literal["true", "desired", "mean"] = "true"  # depth used in the interaction matrix
    max_linear_m_s: Positive = 0.15
    max_angular_rad_s: Positive = 0.15
    derivative_tau_s: Positive = 0.3  # time constant of the filtered derivative giving ẍ_c^d
    integral_gain: NonNegative = 0.0  # k_I [1/s²]: ν_c += k_I E⁺∫(p* − p)dt, integrated while not capped (0: off)


class PluginKeys(_Section):
    """A controller of the user's in place of the built-in one (:mod:`uvms.sim.plugins`), keys of a
    ``[controller]`` section."""

    plugin: str | None = None  # "package.module:Class" or "path/to/file.py:Class"; None: the built-in controller
    options: dict[str, Any] = {}  # [controller.options]: given to Class(model, options) as a dict


class RouteSection(_Section):
    """Where a sensor's outputs go: added to the velocity (and acceleration) reference of a task."""

    task: str
    velocity: str | None = None  # the output added to the task's velocity reference
    acceleration: str | None = None  # the output added to its acceleration reference


class SensorSection(_Section):
    """A sensor of the user's (``[[sensors]]``): its name prefixes its log columns."""

    name: str
    plugin: str  # "package.module:Class" or "path/to/file.py:Class"
    options: dict[str, Any] = {}
    route: RouteSection | None = None

    @field_validator("name")
    @classmethod
    def _identifier(cls, value: str) -> str:
        if not value.isidentifier():
            raise InvalidValue(f"{value!r}", "an identifier (it prefixes the sensor's columns)")
        return value


class DisturbanceObserverKeys(PluginKeys):
    """The momentum observer of τ_ext on the controller's model and its uses (docs/controller.md §9), keys of a
    ``[controller]`` section."""

    disturbance_observer: bool = False  # estimate τ_ext (current, model errors, contact) without force sensors
    observer_gain_per_s: Positive = 5.0  # K_O [1/s]: the estimate's time constant is 1/K_O
    compensate_disturbance: bool = True  # with the observer: the torque law subtracts τ_c
    compensation_time_constant_s: NonNegative = 0.0  # T_c of the low-pass from τ̂_ext to τ_c [s] (0: τ_c = τ̂_ext)
    compensation_freeze_threshold: PositiveOrInf = math.inf  # ‖τ̂_ext − τ_c‖ [N, N m] freezing τ_c (inf: never)
    observer_in_prior: bool = True  # with the observer: Algorithm 1's prior takes τ̂_ext (else free movement)
    # the τ of the observer's momentum balance: the force allocated after saturation, or that force delivered
    # through the actuators' lag model (the same without a lag)
    observer_force: Literal["allocated", "delivered"] = "allocated"


class ControllerSection(DisturbanceObserverKeys, ControllerChoice):
    activation: Literal["paper", "robust", "smooth"] = "paper"
    camera_damping: CameraDamping = [300.0, 300.0, 300.0, 60.0, 60.0, 60.0]
    joint_stiffness: NonNegative = 20.0  # K_θ [N m/rad]
    joint_damping: NonNegative = 15.0  # D_θ [N m s/rad]
    joint_reference_deg: PerVehicle = [45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0]  # θ_C (the C-shape)
    obstacle_stiffness: Positive = 60.0  # K_obs [N/m]
    obstacle_damping: Positive = 150.0  # D_obs [N s/m]
    theta_delta_deg: NonNegative = 3.0  # θ_δ of eq. 28
    swap_relative: Annotated[Finite, Field(ge=0.0, lt=1.0)] = 0.0  # drop only joints with |s_k| ≥ this × the best
    look_ahead_s: NonNegative = 0.5  # robust/smooth: σ̇ + t_h σ̈_pri
    hysteresis_m: NonNegative = 0.05  # robust/smooth: Δ_h
    min_dwell_s: NonNegative = 0.5  # robust/smooth
    blend_time_s: NonNegative = 0.5  # smooth
    singular_value_bound: Positive = 1e-6


class ActuatorSection(_Section):
    saturation: Literal["clip", "scale"] = "clip"
    thruster_time_constant_s: NonNegative = 0.0  # first-order thruster lag [s]; 0: the vehicle file's (aiauv: none)


class SimulationSection(_Section):
    duration_s: Positive = 60.0  # at least one control period
    dt_s: Positive = 0.01  # plant integration step (RK4; one step per control period by default)
    control_rate_hz: Positive = 100.0  # 1/control_rate_hz must be a whole multiple (≤ MAX_SUBSTEPS) of dt_s
    seed: Annotated[Integer, Field(ge=0)] = 0
    stop_when_docked: bool = False  # end the run once the docking criteria have held for settle_time_s
    settle_time_s: NonNegative = 2.0
    max_speed_m_s: PositiveOrInf = 5.0  # divergence check on the base speed (inf: off)
    max_rate_rad_s: PositiveOrInf = 10.0  # divergence check on angular and joint rates (inf: off)


class DockingCriteria(_Section):
    feature_error: Positive = 1e-3  # ‖p − p*‖ (normalized coordinates)
    # the feature criterion reads the features low-passed with this time constant [s] (0: the raw features);
    # omitted: 0 without pixel noise (the paper's criterion), 1 s with it
    feature_filter_s: NonNegative | None = None
    position_error_m: Positive = 0.01  # camera position error
    attitude_error_deg: Positive = 1.0  # camera attitude error


def _check_obstacle(obstacle: ObstacleSection, bodies) -> None:
    """A given safe-set bound of a base task lies outside every sphere it avoids; every avoided body exists (the
    obstacle, or a [[bodies]] entry; not the station, the docking target) once; base tasks avoid spheres only."""
    named = {b.name: b for b in bodies}
    seen = set()
    for i, name in enumerate(obstacle.avoid):
        where = f"obstacle.avoid[{i}]"
        if name in seen:
            raise InvalidValue(f"{name!r} is listed twice", "each body once", field=where)
        seen.add(name)
        if name == "station":
            raise InvalidValue("the station is the docking target", "the obstacle or [[bodies]] names", field=where)
        if name != "obstacle" and name not in named:
            raise InvalidValue(f"no body named {name!r}", f"\"obstacle\" or one of {sorted(named)} ([[bodies]])",
                               field=where)
        if obstacle.distance == "base" and name != "obstacle" and named[name].shape != "sphere":
            raise InvalidValue(f"a base-point task needs a sphere; {name!r} is a {named[name].shape}",
                               'a sphere, or obstacle.distance = "hull"', field=where)
    if obstacle.d_min_m is not None and obstacle.distance == "base":
        radii = {"obstacle": obstacle.radius_m} | {n: named[n].radius_m for n in obstacle.avoid if n in named}
        for name in obstacle.avoid:
            if name in radii and obstacle.d_min_m <= radii[name]:
                raise InvalidValue(
                    f"{obstacle.d_min_m:g} m does not exceed the radius {radii[name]:g} m of {name!r}"
                    + (" (obstacle.radius_m)" if name == "obstacle" else ""),
                    "a bound > every avoided sphere's radius, or omit it to estimate it", field="obstacle.d_min_m")


def check_timing(sim: SimulationSection) -> None:
    """The plant step divides the control period into at most MAX_SUBSTEPS steps; the run takes at least one
    period."""
    period = 1.0 / sim.control_rate_hz
    ratio = period / sim.dt_s
    where = f"the control period 1/simulation.control_rate_hz = {period:g} s"
    if ratio < 1.0 - 1e-9:
        raise InvalidValue(f"{sim.dt_s:g} s is longer than {where}",
                           f"{period:g} s / k for a whole k >= 1", field="simulation.dt_s")
    if ratio > MAX_SUBSTEPS + 0.5:
        raise InvalidValue(f"{where} would take {ratio:.3g} plant steps of {sim.dt_s:g} s",
                           f"at most {MAX_SUBSTEPS} steps per period: dt_s >= {period / MAX_SUBSTEPS:g} s",
                           field="simulation.dt_s")
    if abs(ratio - round(ratio)) > 1e-6:
        raise InvalidValue(f"{where} is not a whole multiple of {sim.dt_s:g} s",
                           f"{period:g} s / k for a whole k, e.g. {period / max(1, round(ratio)):g} s",
                           field="simulation.dt_s")
    if sim.duration_s < period * (1.0 - 1e-9):
        raise InvalidValue(f"{sim.duration_s:g} s is shorter than {where}: the run would take no step",
                           f"at least {period:g} s", field="simulation.duration_s")


def check_contact_step(config) -> None:
    """The contact substep divides the control period into at most MAX_SUBSTEPS steps."""
    period = 1.0 / config.simulation.control_rate_hz
    if period / config.contact.dt_s > MAX_SUBSTEPS + 0.5:
        raise InvalidValue(f"the control period {period:g} s would take {period / config.contact.dt_s:.3g} contact "
                           f"steps of {config.contact.dt_s:g} s",
                           f"at most {MAX_SUBSTEPS} per period: contact.dt_s >= {period / MAX_SUBSTEPS:g} s",
                           field="contact.dt_s")


class ScenarioBase(_Section):
    """What the config of every scenario kind has: its name, the vehicle, the initial state, the actuators and the
    simulation settings, and the rules between fields (:meth:`check_fields`; the timing rule for all)."""

    name: str = ""
    description: str = ""
    vehicle: VehicleSection = VehicleSection()
    initial: InitialSection = InitialSection()
    actuators: ActuatorSection = ActuatorSection()
    simulation: SimulationSection = SimulationSection()
    contact: ContactSection = ContactSection()
    bodies: tuple[BodySection, ...] = ()  # static bodies of the environment ([[bodies]], uvms.scenarios.environment)
    sensors: tuple[SensorSection, ...] = ()  # the user's sensors ([[sensors]], uvms.sim.plugins)

    own_bodies: ClassVar[tuple[str, ...]] = ()  # names of the bodies a kind adds itself

    @model_validator(mode="after")
    def _consistent(self):
        """The checks that involve more than one field (each names every field it involves)."""
        check_timing(self.simulation)
        check_body_names(self.bodies, self.own_bodies)
        check_contact_step(self)
        self.check_fields()
        return self

    def check_fields(self) -> None:
        """A kind's own rules between fields (raise InvalidValue naming the fields)."""

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.simulation.control_rate_hz

    @property
    def substeps(self) -> int:
        return round(self.control_period_s / self.simulation.dt_s)


class ScenarioConfig(ScenarioBase):
    """The docking scenario (``kind = "docking"``, the default of a file without ``kind``)."""

    kind: Literal["docking"] = "docking"
    name: str = "docking"
    own_bodies: ClassVar[tuple[str, ...]] = ("obstacle", "station", "receptacle")
    dock: DockSection = DockSection()
    obstacle: ObstacleSection = ObstacleSection()
    camera: CameraSection = CameraSection()
    water: WaterSection = WaterSection()  # what the rendered camera looks through
    ibvs: IBVSSection = IBVSSection()
    controller: ControllerSection = ControllerSection()
    docking: DockingCriteria = DockingCriteria()
    insertion: InsertionSection = InsertionSection()  # the insertion phase after docking (off: the paper's run)
    probe: ProbeSection = ProbeSection()  # with insertion: a capsule on the camera's axis
    receptacle: ReceptacleSection = ReceptacleSection()  # with insertion: the funnel on the station's face

    def check_fields(self) -> None:
        _check_obstacle(self.obstacle, self.bodies)
        check_camera(self, self.simulation.control_rate_hz)


def check_against_vehicle(config: ScenarioConfig, plant: VehicleModel) -> None:
    """The checks of a scenario that need its vehicle, for the builder to call right after loading the plant.

    The vehicle has a camera; ``initial.joint_angles_deg`` and ``controller.joint_reference_deg`` have one entry
    per joint, each within that joint's ``angle_limits_deg``; ``initial.velocity`` has nv entries;
    ``camera.margin_px`` and ``camera.pixel_noise_px`` leave some of the image, and the markers seen from the
    docked pose fit in it. Raises ConfigError naming the field (with the index of a bad entry) and what this
    vehicle allows.
    """
    d = plant.description
    vehicle = f"vehicle {config.vehicle.name!r}"
    if d.camera is None:
        raise ConfigError("vehicle.name", f"{vehicle} has no camera", "a vehicle with a [camera] section")
    check_joint_angles("initial.joint_angles_deg", config.initial.joint_angles_deg, plant, config.vehicle.name)
    check_joint_angles("controller.joint_reference_deg", config.controller.joint_reference_deg, plant,
                       config.vehicle.name)
    check_initial_velocity(config.initial.velocity, plant, config.vehicle.name)
    _check_docked_view(config, d.camera, vehicle)


def check_joint_angles(field: str, angles, plant: VehicleModel, vehicle_name: str) -> None:
    """One angle [deg] per joint of the vehicle, each within that joint's ``angle_limits_deg``."""
    vehicle = f"vehicle {vehicle_name!r}"
    if len(angles) != plant.n_joints:
        raise ConfigError(field, f"has {len(angles)} entries", f"exactly {plant.n_joints} (the joints of {vehicle})")
    for j, (angle, joint) in enumerate(zip(angles, plant.description.joints)):
        lo, hi = (math.degrees(a) for a in joint.angle_limits_rad)
        if not lo - 1e-9 <= angle <= hi + 1e-9:
            raise ConfigError(f"{field}[{j}]", f"{angle:g} deg is outside the limits of joint {joint.name!r}",
                              f"[{lo:g}, {hi:g}] deg (angle_limits_deg in the vehicle file)")


def check_initial_velocity(velocity, plant: VehicleModel, vehicle_name: str) -> None:
    """ζ(0), when given, has nv entries."""
    if velocity is not None and len(velocity) != plant.nv:
        raise ConfigError("initial.velocity", f"has {len(velocity)} entries",
                          f"exactly nv = {plant.nv} (6 base + {plant.n_joints} joint rates of vehicle "
                          f"{vehicle_name!r})")


def _check_docked_view(config: ScenarioConfig, mount, vehicle: str) -> None:
    """The image margin and the pixel noise leave some of the image; the markers seen from the docked pose lie in
    it (else the run could only fail, or the desired features p* would not exist)."""
    from uvms.vision import DockingStation, PinholeCamera

    cam = config.camera
    image = f"{mount.width_px}x{mount.height_px} px image of {vehicle}"
    half_side_px = min(mount.width_px, mount.height_px) / 2.0
    for key, value, what in (("margin_px", cam.margin_px, "leaves nothing of"),
                             ("pixel_noise_px", cam.pixel_noise_px, "is as large as")):
        if value >= half_side_px:
            raise ConfigError(f"camera.{key}", f"{value:g} px {what} the {image}",
                              f"less than {half_side_px:g} px (half the image's smaller side)")
    dock = config.dock
    camera = PinholeCamera(mount.width_px, mount.height_px, mount.fx_px, mount.fy_px, mount.cx_px, mount.cy_px)
    station = DockingStation.facing(np.array(dock.position_m), math.radians(dock.yaw_deg), dock.marker_side_m)
    try:
        camera.observe(station.docked_camera_pose(dock.standoff_m), station.markers_world(), margin_px=cam.margin_px)
    except VisibilityError as exc:
        raise ConfigError(
            "dock.marker_side_m", f"seen from dock.standoff_m = {dock.standoff_m:g} m, marker {exc.marker} of the "
            f"{dock.marker_side_m:g} m square falls outside the {image} (margin camera.margin_px = "
            f"{cam.margin_px:g} px)",
            "a smaller dock.marker_side_m, a larger dock.standoff_m, or a camera (vehicle.name) that sees them all")
    if cam.model == "rendered":
        from uvms.scenarios.camera import check_docked_corners, marker_board

        check_docked_corners(marker_board(config, station), camera, station, dock.standoff_m, dock.marker_side_m,
                             image)


def default_scenario_path() -> Path:
    return Path(str(resources.files("uvms.scenarios") / "data" / "docking.toml"))


def parse_override(item: str) -> tuple[list[str], Any]:
    """``a.b=VALUE`` → (["a", "b"], value); VALUE is read as TOML (``0.3``, ``true``, ``[1, 2, 3]``, ``"robust"``),
    or as a bare string if it is not valid TOML."""
    if "=" not in item:
        raise ConfigError("--set", f"{item!r} is not KEY=VALUE", "KEY=VALUE, e.g. obstacle.radius_m=0.4")
    key, text = item.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError("--set", f"bad key {key!r}", "a dotted key such as simulation.duration_s")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = text.strip()
    return key.split("."), value


def apply_overrides(data: dict, overrides: list[str] | None) -> dict:
    """A copy of ``data`` with every KEY=VALUE applied (the schema then rejects unknown keys)."""
    data = copy.deepcopy(data)
    for item in overrides or []:
        path, value = parse_override(item)
        node = data
        for part in path[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(".".join(path), f"{part!r} is a value, not a section", "a key inside a section")
            node = child
        node[path[-1]] = value
    return data


def load_scenario(path: str | Path | None = None, overrides: list[str] | None = None):
    """The scenario of a TOML file (default: the packaged docking scenario) with overrides applied, validated by
    the config class of the ``kind`` it names (docking when it names none)."""
    from uvms.scenarios.base import load_config

    return load_config(path, overrides)


def scenario_from_dict(data: dict, overrides: list[str] | None = None):
    """The validated scenario config of a scenario file's data (of the ``kind`` it names), overrides applied."""
    from uvms.scenarios.base import config_from_dict

    return config_from_dict(data, overrides)


def to_toml(config: ScenarioConfig) -> str:
    """Every value of a scenario as TOML (for ``config.resolved.toml``)."""
    lines = ["# resolved scenario: every value used by this run"]
    lines += [f"{key} = {_toml_value(value)}" for key, value in config if not isinstance(value, BaseModel)]
    lines.append("")
    for section, model in config:
        if not isinstance(model, BaseModel):
            continue
        lines.append(f"[{section}]")
        for key, value in model:
            if value is None:
                lines.append(f"# {key} = (not set)")
            else:
                lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
    return "\n".join(lines)


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r"}


def _toml_string(text: str) -> str:
    """A TOML basic string: backslash, quote and every control character escaped."""
    out = []
    for ch in text:
        if ch in _TOML_ESCAPES:
            out.append(_TOML_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() and key.isascii() else _toml_string(key)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int,)) and not isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, BaseModel):  # an inline table (a material, a body)
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value if v is not None) + " }"
    if isinstance(value, dict):  # an inline table of the user's (a plug-in's options)
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items() if v is not None) + " }"
    raise TypeError(f"cannot write {value!r} as TOML")

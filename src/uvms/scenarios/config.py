"""Scenario configuration: TOML files validated by pydantic models (the docking scenario's, and the sections
that other scenario kinds share).

Unknown keys are rejected and every bad value names its field (``obstacle.radius_m``) and what is allowed.
Any key can be overridden with ``KEY=VALUE`` (VALUE in TOML syntax: ``obstacle.center_m=[-1.2, 0.1, 0.2]``).
"""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from uvms.errors import ConfigError

Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Vec3 = tuple[float, float, float]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class VehicleSection(_Section):
    name: str = "aiauv"  # built-in vehicle or path to a vehicle TOML
    quadratic_drag: bool = True  # plant only; the controller model has linear damping
    current_m_s: Vec3 = (0.0, 0.0, 0.0)  # uniform ocean current, inertial frame (plant only)
    added_mass_error: Annotated[float, Field(gt=-1.0)] = 0.0  # controller model: M_A × (1 + error)
    damping_error: Annotated[float, Field(gt=-1.0)] = 0.0  # controller model: linear damping × (1 + error)
    mass_error: Annotated[float, Field(gt=-1.0)] = 0.0  # controller model: rigid-body inertia × (1 + error)


class InitialSection(_Section):
    position_m: Vec3 = (0.5, -0.3, 0.4)  # base origin, inertial NED
    rpy_deg: Vec3 = (0.0, 0.0, 10.0)  # base roll, pitch, yaw
    joint_angles_deg: list[float] = [45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0]
    velocity: list[float] | None = None  # ζ(0) (nv); default at rest


class DockSection(_Section):
    position_m: Vec3 = (-3.0, 1.876, 0.0)  # centre of the connector on the station face, inertial NED
    yaw_deg: float = 0.0  # heading of the face's outward normal
    marker_side_m: Positive = 0.30  # the four markers sit on a square of this side around the connector
    standoff_m: Positive = 0.5  # camera distance from the face when docked


class ObstacleSection(_Section):
    enabled: bool = True
    center_m: Vec3 = (-1.2, -0.55, 0.25)
    radius_m: Positive = 0.3  # d_r
    d_min_m: Positive | None = None  # safe-set bound; omitted: computed by uvms.analysis.estimate_d_min

    @model_validator(mode="after")
    def _margin(self):
        if self.d_min_m is not None and self.d_min_m <= self.radius_m:
            raise ValueError(f"d_min_m = {self.d_min_m} must exceed radius_m = {self.radius_m}")
        return self


class CameraSection(_Section):
    pixel_noise_px: NonNegative = 0.0  # σ of Gaussian pixel noise on every marker
    margin_px: NonNegative = 0.0  # a marker closer than this to the image border counts as lost


class IBVSSection(_Section):
    gain: Positive = 0.3  # λ [1/s] of eq. 22
    depth: Literal["true", "desired", "mean"] = "true"  # depth used in the interaction matrix
    max_linear_m_s: Positive = 0.15
    max_angular_rad_s: Positive = 0.15
    derivative_tau_s: Positive = 0.3  # time constant of the filtered derivative giving ẍ_c^d


class ControllerSection(_Section):
    activation: Literal["paper", "robust", "smooth"] = "paper"
    camera_damping: list[float] = [300.0, 300.0, 300.0, 60.0, 60.0, 60.0]  # D_c [N s/m ×3, N m s/rad ×3]
    joint_stiffness: Annotated[float, Field(ge=0.0)] = 20.0  # K_θ [N m/rad]
    joint_damping: Annotated[float, Field(ge=0.0)] = 15.0  # D_θ [N m s/rad]
    joint_reference_deg: list[float] = [45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0]  # θ_C (the C-shape)
    obstacle_stiffness: Positive = 60.0  # K_obs [N/m]
    obstacle_damping: Positive = 150.0  # D_obs [N s/m]
    theta_delta_deg: NonNegative = 3.0  # θ_δ of eq. 28
    look_ahead_s: NonNegative = 0.5  # robust/smooth: σ̇ + t_h σ̈_pri
    hysteresis_m: NonNegative = 0.05  # robust/smooth: Δ_h
    min_dwell_s: NonNegative = 0.5  # robust/smooth
    blend_time_s: NonNegative = 0.5  # smooth
    singular_value_bound: Positive = 1e-6


class ActuatorSection(_Section):
    saturation: Literal["clip", "scale"] = "clip"
    thruster_time_constant_s: NonNegative = 0.0  # first-order thruster lag [s]; 0: the vehicle file's (aiauv: none)


class SimulationSection(_Section):
    duration_s: Positive = 60.0
    dt_s: Positive = 0.01  # plant integration step (RK4; one step per control period by default)
    control_rate_hz: Positive = 100.0
    seed: Annotated[int, Field(ge=0)] = 0
    stop_when_docked: bool = False  # end the run once the docking criteria have held for settle_time_s
    settle_time_s: NonNegative = 2.0
    max_speed_m_s: Annotated[float, Field(gt=0.0)] = 5.0  # divergence check on the base speed (inf: off)
    max_rate_rad_s: Annotated[float, Field(gt=0.0)] = 10.0  # divergence check on angular and joint rates (inf: off)

    @model_validator(mode="after")
    def _periods(self):
        ratio = 1.0 / (self.control_rate_hz * self.dt_s)
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"the control period 1/control_rate_hz = {1.0 / self.control_rate_hz:g} s must be a whole multiple "
                f"of dt_s = {self.dt_s:g} s")
        return self


class DockingCriteria(_Section):
    feature_error: Positive = 1e-3  # ‖p − p*‖ (normalized coordinates)
    position_error_m: Positive = 0.01  # camera position error
    attitude_error_deg: Positive = 1.0  # camera attitude error


class ScenarioConfig(_Section):
    """The docking scenario (``kind = "docking"``, the default of a file without ``kind``)."""

    kind: Literal["docking"] = "docking"
    name: str = "docking"
    description: str = ""
    vehicle: VehicleSection = VehicleSection()
    initial: InitialSection = InitialSection()
    dock: DockSection = DockSection()
    obstacle: ObstacleSection = ObstacleSection()
    camera: CameraSection = CameraSection()
    ibvs: IBVSSection = IBVSSection()
    controller: ControllerSection = ControllerSection()
    actuators: ActuatorSection = ActuatorSection()
    simulation: SimulationSection = SimulationSection()
    docking: DockingCriteria = DockingCriteria()

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.simulation.control_rate_hz

    @property
    def substeps(self) -> int:
        return int(round(self.control_period_s / self.simulation.dt_s))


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
    except tomllib.TOMLDecodeError:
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
    raise TypeError(f"cannot write {value!r} as TOML")

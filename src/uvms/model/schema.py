"""The vehicle file format: a floating-base tree of rigid links, as pydantic models.

A link is a cylinder (``kind = "cylinder"``, the default: its hydrodynamics follow from its geometry by strip
theory, :mod:`uvms.model.hydro`) or a general rigid body (``kind = "body"``: mass, inertia, displaced volume and
the hydrodynamic matrices given, as UUV Simulator and gz-sim describe a body). Unknown keys are rejected; every
number is finite (the number types of :mod:`uvms.configfile`), every length and mass positive. Which keys a kind
takes, and the physical checks that need more than one field (tree structure, unit thruster directions,
positive-definite inertias, points that lie on their link) live in :mod:`uvms.model.loader`.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from uvms.configfile import Finite, Integer, Mat3, Mat6, NonNegative, Positive, Vec3, numbers

Range = numbers(2)  # [lower, upper]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class HydroCoefficients(_Strict):
    """Strip-theory coefficients (docs/vehicle-model.md rows 7–12). Per link they override the vehicle defaults."""

    lateral_added_mass_coefficient: NonNegative | None = None  # C_A [-]
    axial_added_mass_ratio: NonNegative | None = None  # alpha: A11 = alpha * C_A rho pi r^2 L [-]
    cross_flow_drag_coefficient: NonNegative | None = None  # C_D [-]
    surge_drag_coefficient: NonNegative | None = None  # C_x [-]
    roll_drag_coefficient: NonNegative | None = None  # C_K [-]
    linear_damping_coefficient: NonNegative | None = None  # c_l [-]


class LinkSpec(_Strict):
    name: str
    kind: Literal["cylinder", "body"] = "cylinder"
    length_m: Positive | None = None  # cylinder: required
    radius_m: Positive | None = None  # cylinder: required
    mass_kg: Positive | None = None  # cylinder default: neutrally buoyant, rho * pi r^2 L; body: required
    cog_m: Vec3 | None = None  # centre of gravity in the link frame; default (L/2, 0, 0), a body's (0, 0, 0)
    cob_m: Vec3 | None = None  # centre of buoyancy in the link frame; default (L/2, 0, 0), a body's cog_m
    inertia_cog_kg_m2: Mat3 | None = None  # rotational inertia about the CoG; default: solid cylinder; body: required
    displaced_volume_m3: NonNegative | None = None  # default: pi r^2 L; body: required
    added_mass: Mat6 | None = None  # 6x6 about the link origin, (linear, angular); default: strip theory (body: 0)
    linear_damping: Mat6 | None = None  # 6x6 about the link origin; default: strip theory (body: 0)
    quadratic_damping: numbers(6, NonNegative) | None = None  # body: d_k of -d_k |nu_k| nu_k; default 0
    hydrodynamics: HydroCoefficients | None = None  # cylinder: per-link strip-theory coefficients


class JointSpec(_Strict):
    name: str
    parent: str
    child: str
    axis: Vec3  # revolute axis in the child frame (unit)
    offset_m: Vec3 | None = None  # joint position in the parent frame; default (L_parent, 0, 0)
    rotation: Mat3 | None = None  # R_parent_child at zero angle; default identity (the frames parallel)
    torque_limit_Nm: Positive = 20.0
    angle_limits_deg: Range = (-90.0, 90.0)


class ThrusterSpec(_Strict):
    name: str
    link: str
    position_m: Vec3  # in the link frame
    direction: Vec3  # unit vector of positive thrust, in the link frame
    max_thrust_N: Positive = 60.0  # the largest forward thrust (along direction)
    max_reverse_thrust_N: Positive | None = None  # the largest reverse thrust, a magnitude; default max_thrust_N
    time_constant_s: NonNegative = 0.0  # first-order lag; 0 = none


class FrameSpec(_Strict):
    """A named frame fixed on a link (a tool frame, a sensor mount)."""

    name: str
    link: str
    position_m: Vec3 = (0.0, 0.0, 0.0)  # frame origin in the link frame
    rotation: Mat3 | None = None  # R_link_frame; default identity


class CameraSpec(_Strict):
    link: str
    position_m: Vec3  # camera centre in the link frame
    rotation: Mat3 = ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))  # R_link_camera (z_c along x_link)
    width_px: Annotated[Integer, Field(gt=0)] = 640
    height_px: Annotated[Integer, Field(gt=0)] = 480
    fx_px: Positive = 500.0
    fy_px: Positive = 500.0
    cx_px: Finite = 320.0  # principal point, inside the image
    cy_px: Finite = 240.0


IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


class ShapeSpec(_Strict):
    """A collision shape on a link (a docking probe, a gripper). One named like a link replaces that link's hull
    capsule (and must sit on that link)."""

    name: str
    link: str
    kind: Literal["sphere", "capsule", "box"]
    radius_m: Positive | None = None  # sphere, capsule
    half_length_m: NonNegative | None = None  # capsule: half its axis segment, along the shape's x axis
    half_extents_m: numbers(3, Positive) | None = None  # box
    position_m: Vec3 = (0.0, 0.0, 0.0)  # shape centre in the link frame
    rotation: Mat3 = IDENTITY  # R_link_shape


class VehicleSpec(_Strict):
    name: str
    description: str = ""
    fluid_density_kg_m3: Positive = 1026.0
    gravity_m_s2: Positive = 9.81
    drag_strips: Annotated[Integer, Field(ge=2, le=64)] = 9
    hydrodynamics: HydroCoefficients = HydroCoefficients(
        lateral_added_mass_coefficient=1.0,
        axial_added_mass_ratio=0.2,
        cross_flow_drag_coefficient=0.5,
        surge_drag_coefficient=0.2,
        roll_drag_coefficient=0.1,
        linear_damping_coefficient=0.1,
    )
    links: list[LinkSpec] = Field(min_length=1)
    joints: list[JointSpec] = []
    thrusters: list[ThrusterSpec] = []
    camera: CameraSpec | None = None
    frames: list[FrameSpec] = []
    hull: Literal["capsules", "none"] = "capsules"  # the default hull: one capsule per cylinder link (model.shapes)
    shapes: list[ShapeSpec] = []

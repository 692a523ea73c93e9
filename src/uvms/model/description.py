"""The resolved vehicle description: every number the dynamics uses, in SI units, as frozen dataclasses.

Bodies are in topological order (the base first, every parent before its children); joint ``j`` moves body
``j + 1`` and is generalized coordinate ``6 + j``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LINK_KINDS = ("cylinder", "body")


@dataclass(frozen=True, eq=False)
class Link:
    """One rigid body of the tree, of one of two kinds:

    * ``"cylinder"``: a slender cylinder of ``length_m`` and ``radius_m`` along its x axis, with strip-theory
      added mass and drag (the cross-flow gain, and the surge and roll drag as per-DOF quadratic damping);
    * ``"body"``: a general rigid body whose hydrodynamics are given as matrices (a 6×6 added mass, a 6×6 linear
      damping and per-DOF quadratic damping, Fossen's model of a rigid body). Its ``radius_m`` is 0, its
      ``length_m`` the distance from its origin to its farthest child joint (its reach along the chain).

    Vectors and matrices are in the link frame, about its origin unless named ``_cog``.
    """

    name: str
    length_m: float
    radius_m: float
    mass_kg: float
    displaced_volume_m3: float
    cog_m: np.ndarray  # (3,)
    cob_m: np.ndarray  # (3,)
    inertia_cog_kg_m2: np.ndarray  # (3, 3)
    rigid_inertia: np.ndarray  # (6, 6) M_RB about the origin
    added_mass: np.ndarray  # (6, 6) M_A about the origin
    linear_damping: np.ndarray  # (6, 6)
    cross_flow_drag_gain: float  # k_cross [kg/m^2]: force per length -k |v_perp| v_perp (cylinders; 0 for a body)
    quadratic_damping: np.ndarray  # (6,) d_k ≥ 0 of the per-DOF drag −d_k |ν_k| ν_k [kg/m (linear), kg m^2 (angular)]
    kind: str = "cylinder"

    @property
    def surge_drag_gain(self) -> float:
        """k_surge [kg/m] of a cylinder: X = −k_surge |u| u."""
        return float(self.quadratic_damping[0])

    @property
    def roll_drag_gain(self) -> float:
        """k_roll [kg m²] of a cylinder: K = −k_roll |p| p."""
        return float(self.quadratic_damping[3])


@dataclass(frozen=True, eq=False)
class Joint:
    """A revolute joint: the child frame sits at ``offset_m`` in the parent frame, turned by ``rotation`` =
    R_parent_child at zero angle, and turns about ``axis``: R_parent_child(θ) = rotation · Rot(axis, θ)."""

    name: str
    parent: int  # body index
    child: int  # body index
    axis: np.ndarray  # (3,) unit, in the child frame
    offset_m: np.ndarray  # (3,) in the parent frame
    torque_limit_Nm: float
    angle_limits_rad: tuple[float, float]
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))  # (3, 3) R_parent_child at zero angle


@dataclass(frozen=True, eq=False)
class Thruster:
    name: str
    link: int  # body index
    position_m: np.ndarray  # (3,) in the link frame
    direction: np.ndarray  # (3,) unit, in the link frame
    max_thrust_N: float  # the largest forward (positive) thrust
    time_constant_s: float
    max_reverse_thrust_N: float | None = None  # the largest reverse thrust, as a magnitude (None: max_thrust_N)

    @property
    def reverse_limit_N(self) -> float:
        """The magnitude of the most negative thrust (``max_reverse_thrust_N``, or ``max_thrust_N`` if symmetric)."""
        return self.max_thrust_N if self.max_reverse_thrust_N is None else self.max_reverse_thrust_N


@dataclass(frozen=True, eq=False)
class CameraMount:
    link: int
    position_m: np.ndarray  # (3,) in the link frame
    rotation: np.ndarray  # (3, 3) R_link_camera
    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float


@dataclass(frozen=True, eq=False)
class NamedFrame:
    """A frame fixed on a link (a tool or jaw frame, a sensor mount): ``rotation`` = R_link_frame and
    ``position_m`` = p_link_frame."""

    name: str
    link: int
    position_m: np.ndarray  # (3,)
    rotation: np.ndarray  # (3, 3)


@dataclass(frozen=True, eq=False)
class VehicleDescription:
    name: str
    description: str
    fluid_density_kg_m3: float
    gravity_m_s2: float
    drag_strips: int
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    thrusters: tuple[Thruster, ...] = ()
    camera: CameraMount | None = None
    source: str = field(default="")
    shapes: tuple = ()  # the collision shapes (uvms.model.shapes.PlacedShape): the hull and the extra shapes
    frames: tuple[NamedFrame, ...] = ()  # named frames beside the links and the camera
    hull: str = "capsules"  # "capsules": the cylinders' default hull is part of ``shapes``; "none"

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(link.name for link in self.links)

"""The resolved vehicle description: every number the dynamics uses, in SI units, as frozen dataclasses.

Bodies are in topological order (the base first, every parent before its children); joint ``j`` moves body
``j + 1`` and is generalized coordinate ``6 + j``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class Link:
    """One rigid cylindrical body. Vectors and matrices are in the link frame, about its origin unless named ``_cog``."""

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
    cross_flow_drag_gain: float  # k_cross [kg/m^2]: force per length -k |v_perp| v_perp
    surge_drag_gain: float  # k_surge [kg/m]
    roll_drag_gain: float  # k_roll [kg m^2]


@dataclass(frozen=True, eq=False)
class Joint:
    """A revolute joint: the child frame sits at ``offset_m`` in the parent frame and turns about ``axis``."""

    name: str
    parent: int  # body index
    child: int  # body index
    axis: np.ndarray  # (3,) unit, in the child frame
    offset_m: np.ndarray  # (3,) in the parent frame
    torque_limit_Nm: float
    angle_limits_rad: tuple[float, float]


@dataclass(frozen=True, eq=False)
class Thruster:
    name: str
    link: int  # body index
    position_m: np.ndarray  # (3,) in the link frame
    direction: np.ndarray  # (3,) unit, in the link frame
    max_thrust_N: float
    time_constant_s: float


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

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(link.name for link in self.links)

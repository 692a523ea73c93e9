"""The TOML file beside a URDF: ``urdf = "file.urdf"`` and what the URDF does not carry.

A vehicle file with a top-level ``urdf`` key is read as the URDF (or xacro) it names, relative to the TOML file,
then changed by the other keys of that file (every key optional, unknown keys refused):

* ``name``, ``description``, ``fluid_density_kg_m3``, ``gravity_m_s2``, ``drag_strips``, ``hull``: as in a vehicle
  file, replacing what the URDF says;
* ``[thruster_defaults]`` (every thruster) and ``[thrusters.NAME]`` (one thruster, by its joint's name; wins over
  the defaults): ``max_thrust_N``, ``max_reverse_thrust_N``, ``time_constant_s``;
* ``[joints.NAME]``: ``torque_limit_Nm``, ``angle_limits_deg``;
* ``[links.NAME]`` (any URDF link, by its name): ``mass_kg``, ``cog_m``, ``inertia_cog_kg_m2`` (replacing its
  ``<inertial>``), ``displaced_volume_m3``, ``cob_m``, ``added_mass``, ``linear_damping``, ``quadratic_damping``
  (replacing what its hydrodynamic block gives), in uvms's frame of that link (FRD, about its origin, positive
  convention); they apply to the link itself, before the links fixed to it are merged in (so a preset can
  replace a vehicle's own parameters and keep the arm mounted on it);
* ``[camera]``, ``[[frames]]``, ``[[shapes]]``: as in a vehicle file; their ``link`` may be any URDF link,
  including one that a fixed joint merges into its parent (the pose is then composed). Poses are in uvms's frame
  of the named link (the URDF link frame turned to FRD, :mod:`uvms.model.urdf_frames`).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from uvms.configfile import Integer, Mat3, Mat6, NonNegative, Positive, Vec3, numbers
from uvms.model.schema import CameraSpec, FrameSpec, ShapeSpec, _Strict


class ThrusterOverride(_Strict):
    max_thrust_N: Positive | None = None
    max_reverse_thrust_N: Positive | None = None
    time_constant_s: NonNegative | None = None


class JointOverride(_Strict):
    torque_limit_Nm: Positive | None = None
    angle_limits_deg: numbers(2) | None = None


class LinkOverride(_Strict):
    mass_kg: Positive | None = None
    cog_m: Vec3 | None = None
    inertia_cog_kg_m2: Mat3 | None = None
    displaced_volume_m3: NonNegative | None = None
    cob_m: Vec3 | None = None
    added_mass: Mat6 | None = None
    linear_damping: Mat6 | None = None
    quadratic_damping: numbers(6, NonNegative) | None = None


class UrdfOverrides(_Strict):
    urdf: str
    name: str | None = None
    description: str | None = None
    fluid_density_kg_m3: Positive | None = None
    gravity_m_s2: Positive | None = None
    drag_strips: Integer | None = Field(default=None, ge=2, le=64)
    hull: Literal["capsules", "none"] | None = None
    thruster_defaults: ThrusterOverride = ThrusterOverride()
    thrusters: dict[str, ThrusterOverride] = {}
    joints: dict[str, JointOverride] = {}
    links: dict[str, LinkOverride] = {}
    camera: CameraSpec | None = None
    frames: list[FrameSpec] = []
    shapes: list[ShapeSpec] = []

"""``VehicleModel``: the frozen, compiled form of a vehicle description.

The model is built once and never changes (Pinocchio's model/data split): the dynamics are free functions of
``(model, q, zeta)``. Switching an effect off (added mass, damping, restoring) or on (quadratic drag, a uniform
current) gives a new model of the same vehicle, so the plant and the controller can each hold their own.

For the numba kernels the model is packed into a few flat arrays (:attr:`VehicleModel.arrays`, a
:data:`ModelArrays` record); the layout is defined in :mod:`uvms.model.layout`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from uvms.errors import ConfigError
from uvms.model import layout as K
from uvms.model.description import VehicleDescription
from uvms.model.loader import load_description
from uvms.records import record

ModelArrays = record("ModelArrays", "body frames ints current", """A vehicle model packed for the kernels
(:mod:`uvms.model.layout`): ``body`` one row per link, ``frames`` one row per named frame, ``ints`` [number of
bodies, drag strips, parent of each body, body of each frame], ``current`` the uniform current (world) [m/s].
The arrays are read-only.""")


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """A floating-base tree of rigid links (cylinders and general bodies) in a fluid, ready for the dynamics kernels.

    Attributes: ``description`` (the resolved vehicle file), the effect switches, the uniform ocean current
    ``current_m_s`` (inertial frame), and the sizes ``nq = 7 + n``, ``nv = 6 + n``.
    """

    description: VehicleDescription
    added_mass: bool = True
    damping: bool = True
    quadratic_drag: bool = False
    restoring: bool = True
    current_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    arrays: ModelArrays = field(init=False, repr=False)
    nq: int = field(init=False)  # 7 + n
    nv: int = field(init=False)  # 6 + n

    def __post_init__(self):
        object.__setattr__(self, "current_m_s", tuple(float(c) for c in self.current_m_s))
        object.__setattr__(self, "arrays", _pack(self))
        n = len(self.description.joints)
        object.__setattr__(self, "nq", 7 + n)  # plain attributes: read on every dynamics call
        object.__setattr__(self, "nv", 6 + n)

    # --- sizes and names -------------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.description.name

    @property
    def n_bodies(self) -> int:
        return len(self.description.links)

    @property
    def n_joints(self) -> int:
        return len(self.description.joints)

    @property
    def n_thrusters(self) -> int:
        return len(self.description.thrusters)

    @property
    def link_names(self) -> tuple[str, ...]:
        return self.description.link_names

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Frames that :func:`uvms.dynamics.frame_pose` accepts: ``"base"``, the links, ``"camera"``, then the
        description's named frames (a tool frame, ...)."""
        names = ("base",) + self.link_names
        names += ("camera",) if self.description.camera is not None else ()
        return names + tuple(f.name for f in self.description.frames)

    @property
    def has_current(self) -> bool:
        return any(c != 0.0 for c in self.current_m_s)

    def frame_index(self, frame: str) -> int:
        """Kernel index of a named frame: bodies first (the base is body 0), then the camera."""
        if frame == "base":
            return 0
        has_camera = self.description.camera is not None
        if frame == "camera" and has_camera:
            return self.n_bodies
        if frame in self.link_names:
            return self.link_names.index(frame)
        for k, named in enumerate(self.description.frames):
            if named.name == frame:
                return self.n_bodies + int(has_camera) + k
        raise ConfigError("frame", f"unknown frame {frame!r}", f"one of {list(self.frame_names)}")

    # --- limits ----------------------------------------------------------------------------------------------
    @property
    def joint_torque_limits_Nm(self) -> np.ndarray:
        return np.array([j.torque_limit_Nm for j in self.description.joints])

    @property
    def joint_angle_limits_rad(self) -> np.ndarray:
        """(n_joints, 2): lower and upper limit of each joint."""
        return np.array([j.angle_limits_rad for j in self.description.joints]).reshape(-1, 2)

    @property
    def thrust_limits_N(self) -> np.ndarray:
        """The largest forward thrust of each thruster [N]."""
        return np.array([t.max_thrust_N for t in self.description.thrusters])

    @property
    def reverse_thrust_limits_N(self) -> np.ndarray:
        """The magnitude of the largest reverse thrust of each thruster [N] (the forward limit if symmetric)."""
        return np.array([t.reverse_limit_N for t in self.description.thrusters])

    # --- construction ----------------------------------------------------------------------------------------
    def with_options(self, **changes) -> VehicleModel:
        """The same vehicle with some effect switches or the current changed."""
        return replace(self, **changes)

    def neutral_configuration(self) -> np.ndarray:
        """Straight body at the origin, level: q = [0, 0, 0, 1, 0, 0, 0, 0, ...]."""
        q = np.zeros(self.nq)
        q[3] = 1.0
        return q

    def total_mass_kg(self) -> float:
        return float(sum(link.mass_kg for link in self.description.links))

    def __repr__(self) -> str:
        flags = [k for k in ("added_mass", "damping", "quadratic_drag", "restoring") if getattr(self, k)]
        return (f"VehicleModel({self.name!r}, bodies={self.n_bodies}, nv={self.nv}, thrusters={self.n_thrusters}, "
                f"effects={flags}, current_m_s={self.current_m_s})")


def load_vehicle(
    name_or_path: str | Path,
    *,
    added_mass: bool = True,
    damping: bool = True,
    restoring: bool = True,
    quadratic_drag: bool = False,
    current_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> VehicleModel:
    """Load a built-in vehicle (``"aiauv"``) or a vehicle file.

    ``added_mass``, ``damping`` (linear) and ``restoring`` (gravity and buoyancy) switch effects off for tests and
    studies; ``quadratic_drag`` adds the quadratic drag (a cylinder's cross-flow, surge and roll drag, a general
    body's per-DOF quadratic damping; the plant uses it, the controller model need not); ``current_m_s`` is a
    uniform, constant ocean current in the inertial frame.

    ``name_or_path`` is a packaged vehicle's name (``uvms describe`` lists them), a vehicle TOML file, a URDF or
    xacro file, or a TOML file that names a URDF (``urdf = "file.urdf"``) and overrides what the URDF does not
    carry (:mod:`uvms.model.urdf`).
    """
    return VehicleModel(
        load_description(name_or_path), added_mass=added_mass, damping=damping, restoring=restoring,
        quadratic_drag=quadratic_drag, current_m_s=current_m_s,
    )


def _pack(model: VehicleModel) -> ModelArrays:
    """The model's arrays in the layout of :mod:`uvms.model.layout`."""
    d = model.description
    nb = len(d.links)
    rho, g = d.fluid_density_kg_m3, d.gravity_m_s2
    body = np.zeros((nb, K.BODY_WIDTH))
    parent = np.full(nb, -1, dtype=np.int64)
    body[:, K.R_TREE:K.R_TREE + 9] = np.eye(3).ravel()
    for joint in d.joints:
        i = joint.child
        body[i, K.R_TREE:K.R_TREE + 9] = joint.rotation.ravel()
        body[i, K.P_TREE:K.P_TREE + 3] = joint.offset_m
        body[i, K.AXIS:K.AXIS + 3] = joint.axis
        parent[i] = joint.parent
    for i, link in enumerate(d.links):
        body[i, K.INERTIA:K.INERTIA + 36] = (link.rigid_inertia + (link.added_mass if model.added_mass else 0.0)).ravel()
        if model.damping:
            body[i, K.DAMPING:K.DAMPING + 36] = link.linear_damping.ravel()
        body[i, K.STRIP_DRAG] = link.length_m
        if model.quadratic_drag:
            body[i, K.STRIP_DRAG + 1] = link.cross_flow_drag_gain
            body[i, K.QUADRATIC_DAMPING:K.QUADRATIC_DAMPING + 6] = link.quadratic_damping
        if model.restoring:
            buoyancy_mass = rho * link.displaced_volume_m3
            body[i, K.RESTORING] = (link.mass_kg - buoyancy_mass) * g
            body[i, K.RESTORING + 1:K.RESTORING + 4] = g * (link.mass_kg * link.cog_m - buoyancy_mass * link.cob_m)
    frames = [np.concatenate([np.eye(3).ravel(), np.zeros(3)])] * nb
    frame_body = list(range(nb))
    if d.camera is not None:
        frames.append(np.concatenate([d.camera.rotation.ravel(), d.camera.position_m]))
        frame_body.append(d.camera.link)
    for named in d.frames:
        frames.append(np.concatenate([named.rotation.ravel(), named.position_m]))
        frame_body.append(named.link)
    ints = np.concatenate([[nb, d.drag_strips], parent, frame_body]).astype(np.int64)
    arrays = ModelArrays(body, np.array(frames).reshape(-1, K.FRAME_WIDTH), ints,
                         np.asarray(model.current_m_s, dtype=float))
    for a in arrays:
        a.setflags(write=False)
    return arrays


def with_parameter_errors(model: VehicleModel, *, added_mass: float = 0.0, damping: float = 0.0,
                          mass: float = 0.0) -> VehicleModel:
    """The same vehicle with relative errors on its parameters, e.g. for a controller model that is not exact:
    added mass × (1 + added_mass), linear damping × (1 + damping), mass and rigid-body inertia × (1 + mass)."""
    links = tuple(
        replace(link, added_mass=link.added_mass * (1.0 + added_mass),
                linear_damping=link.linear_damping * (1.0 + damping), mass_kg=link.mass_kg * (1.0 + mass),
                rigid_inertia=link.rigid_inertia * (1.0 + mass), inertia_cog_kg_m2=link.inertia_cog_kg_m2 * (1.0 + mass))
        for link in model.description.links
    )
    return replace(model, description=replace(model.description, links=links))

"""Lumping rigidly joined bodies into one: what a fixed joint of a URDF does to its child.

A :class:`Lump` holds a body's inertial and hydrodynamic parameters in one frame: mass and centre of mass,
rotational inertia about the centre of mass, displaced volume and centre of buoyancy, and the added mass, linear
damping and per-DOF quadratic damping about the frame's origin (the positive convention: the damping force is
−D ν − diag(d) |ν| ν). :func:`moved` expresses a lump in another frame, :func:`combined` adds two lumps in the
same frame:

* mass adds; the centre of mass is the mass-weighted mean; inertias move to the common centre of mass by the
  parallel-axis theorem, I = Σ R I_k Rᵀ + m_k (|d_k|² 1 − d_k d_kᵀ) (Fossen 2021, §3.3);
* volume adds; the centre of buoyancy is the volume-weighted mean;
* a 6×6 matrix A about the child origin becomes Xᵀ A X about the parent origin, X the twist map from the parent
  frame to the child (exact for the added mass and the linear damping: their power νᵀ A ν is frame-free);
* per-DOF quadratic damping moves exactly only along a signed permutation of the axes at the same origin;
  otherwise each block is projected on the new axes (d'_j = Σ_i R_ji² d_i) and the offset's coupling is dropped,
  with a warning (:attr:`Lump.quadratic_exact` says which).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from uvms.model.urdf_frames import twist_map


@dataclass(frozen=True, eq=False)
class Lump:
    mass_kg: float = 0.0
    com_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia_com_kg_m2: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    volume_m3: float = 0.0
    cob_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    added_mass: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))
    linear_damping: np.ndarray = field(default_factory=lambda: np.zeros((6, 6)))
    quadratic_damping: np.ndarray = field(default_factory=lambda: np.zeros(6))
    quadratic_exact: bool = True  # False once quadratic damping was projected (see the module docstring)

    @property
    def has_hydrodynamics(self) -> bool:
        return bool(self.volume_m3 or self.added_mass.any() or self.linear_damping.any()
                    or self.quadratic_damping.any())


def _signed_permutation(R: np.ndarray) -> bool:
    return bool(np.allclose(np.abs(R), np.round(np.abs(R)), atol=1e-12) and np.allclose(np.abs(R).sum(0), 1.0))


def moved(lump: Lump, R, p) -> Lump:
    """The lump expressed in a parent frame in which its frame sits at (R, p) = (R_parent_frame, p_parent_frame)."""
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    X = twist_map(R, p)
    d = lump.quadratic_damping
    projection = R * R  # R_ji²: how much of axis i lies along axis j
    quadratic = np.concatenate([projection @ d[:3], projection @ d[3:]])
    exact = lump.quadratic_exact and (not d.any() or (_signed_permutation(R) and not p.any()))
    added = X.T @ lump.added_mass @ X
    return Lump(
        mass_kg=lump.mass_kg, com_m=R @ lump.com_m + p, inertia_com_kg_m2=R @ lump.inertia_com_kg_m2 @ R.T,
        volume_m3=lump.volume_m3, cob_m=R @ lump.cob_m + p, added_mass=0.5 * (added + added.T),  # round-off
        linear_damping=X.T @ lump.linear_damping @ X, quadratic_damping=quadratic, quadratic_exact=exact,
    )


def _parallel_axis(mass: float, inertia: np.ndarray, offset: np.ndarray) -> np.ndarray:
    return inertia + mass * (float(offset @ offset) * np.eye(3) - np.outer(offset, offset))


def combined(a: Lump, b: Lump) -> Lump:
    """Two lumps in the same frame as one body."""
    mass = a.mass_kg + b.mass_kg
    com = (a.mass_kg * a.com_m + b.mass_kg * b.com_m) / mass if mass > 0.0 else np.zeros(3)
    inertia = (_parallel_axis(a.mass_kg, a.inertia_com_kg_m2, a.com_m - com)
               + _parallel_axis(b.mass_kg, b.inertia_com_kg_m2, b.com_m - com))
    volume = a.volume_m3 + b.volume_m3
    cob = (a.volume_m3 * a.cob_m + b.volume_m3 * b.cob_m) / volume if volume > 0.0 else com
    return Lump(mass, com, inertia, volume, cob, a.added_mass + b.added_mass, a.linear_damping + b.linear_damping,
                a.quadratic_damping + b.quadratic_damping, a.quadratic_exact and b.quadratic_exact)


def with_hydrodynamics(lump: Lump, **changes) -> Lump:
    """The lump with some of its hydrodynamic fields replaced (volume_m3, cob_m, added_mass, ...)."""
    return replace(lump, **{k: (np.asarray(v, dtype=float) if not isinstance(v, float) else v)
                            for k, v in changes.items()})

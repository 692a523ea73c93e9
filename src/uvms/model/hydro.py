"""Hydrodynamic and inertial parameters of a cylindrical link from its geometry (strip theory).

Every formula is about the link frame: origin at the proximal joint, x along the axis from 0 to L
(docs/vehicle-model.md §1, rows 6–12). Links are hydrodynamically independent: no interaction, no end effects.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.spatial import skew


def displaced_volume_m3(length_m: float, radius_m: float) -> float:
    """∇ = π r² L."""
    return math.pi * radius_m**2 * length_m


def solid_cylinder_inertia_cog(mass_kg: float, length_m: float, radius_m: float) -> np.ndarray:
    """Rotational inertia of a solid cylinder about its centroid (axis x): diag(m r²/2, m(3r²+L²)/12, same)."""
    transverse = mass_kg * (3.0 * radius_m**2 + length_m**2) / 12.0
    return np.diag([0.5 * mass_kg * radius_m**2, transverse, transverse])


def rigid_body_inertia(mass_kg: float, cog_m: np.ndarray, inertia_cog: np.ndarray) -> np.ndarray:
    """6×6 rigid-body inertia about the link origin (Fossen 2021, eq. 3.44 with H(r_g)):
    M_RB = [[m I, −m S(r_g)], [m S(r_g), I_g − m S(r_g)²]]."""
    S = skew(np.asarray(cog_m, dtype=float))
    M = np.zeros((6, 6))
    M[:3, :3] = mass_kg * np.eye(3)
    M[:3, 3:] = -mass_kg * S
    M[3:, :3] = mass_kg * S
    M[3:, 3:] = inertia_cog - mass_kg * S @ S
    return M


def strip_added_mass(length_m: float, radius_m: float, rho: float, c_a: float, alpha: float) -> np.ndarray:
    """Slender-body added mass about the proximal end (docs/vehicle-model.md rows 7–8).

    With m_a' = C_A ρ π r² per unit length: A22 = A33 = m_a' L, A26 = m_a' L²/2, A35 = −m_a' L²/2,
    A55 = A66 = m_a' L³/3, A11 = α m_a' L, A44 = 0 (a circular section has no roll added mass).
    """
    ma = c_a * rho * math.pi * radius_m**2
    L = length_m
    A = np.zeros((6, 6))
    A[0, 0] = alpha * ma * L
    A[1, 1] = A[2, 2] = ma * L
    A[1, 5] = A[5, 1] = ma * L**2 / 2.0
    A[2, 4] = A[4, 2] = -ma * L**2 / 2.0
    A[4, 4] = A[5, 5] = ma * L**3 / 3.0
    return A


def strip_linear_damping(length_m: float, radius_m: float, rho: float, c_l: float) -> np.ndarray:
    """Linear damping about the proximal end (docs/vehicle-model.md row 12), c = ρ r L c_l.

    Sway/heave: c(v + L r/2), c(w − L q/2); pitch/yaw: −cL w/2 + cL² q/3, cL v/2 + cL² r/3;
    surge 0.1 c, roll 0.1 c r². The matrix is symmetric positive definite.
    """
    c = rho * radius_m * length_m * c_l
    L = length_m
    D = np.zeros((6, 6))
    D[0, 0] = 0.1 * c
    D[1, 1] = D[2, 2] = c
    D[1, 5] = D[5, 1] = c * L / 2.0
    D[2, 4] = D[4, 2] = -c * L / 2.0
    D[3, 3] = 0.1 * c * radius_m**2
    D[4, 4] = D[5, 5] = c * L**2 / 3.0
    return D


def quadratic_drag_gains(length_m: float, radius_m: float, rho: float, c_d: float, c_x: float, c_k: float):
    """Gains of the quadratic drag (docs/vehicle-model.md rows 9–11).

    Returns (k_cross, k_surge, k_roll): cross-flow force per unit length −k_cross |v⊥| v⊥ with
    k_cross = ½ ρ C_D (2r); surge X = −k_surge |u| u with k_surge = ½ ρ π r² C_x; roll K = −k_roll |p| p with
    k_roll = ½ ρ π L r⁴ C_K.
    """
    k_cross = rho * radius_m * c_d
    k_surge = 0.5 * rho * math.pi * radius_m**2 * c_x
    k_roll = 0.5 * rho * math.pi * length_m * radius_m**4 * c_k
    return k_cross, k_surge, k_roll

"""The physical checks of a vehicle description, one function per rule; each raises a ConfigError naming the field.

The schema (:mod:`uvms.model.schema`) has already made every number finite; these are the rules between numbers:
unit vectors, inertias that a rigid body can have, added mass and damping that do no negative work, points that
lie on (or near) their link.
"""

from __future__ import annotations

import math

import numpy as np

from uvms.errors import ConfigError
from uvms.model.schema import LinkSpec

UNIT_TOLERANCE = 1e-6


def check_unit(vec, field: str) -> np.ndarray:
    v = np.asarray(vec, dtype=float)
    n = float(np.linalg.norm(v))
    if n == 0.0:
        raise ConfigError(field, "zero vector", "a unit vector")
    if not math.isfinite(n) or abs(n - 1.0) > UNIT_TOLERANCE:
        raise ConfigError(field, f"norm {n:.6g} is not 1", "a unit vector (norm 1 within 1e-6)")
    return v / n


def _scale(matrix: np.ndarray) -> float:
    return max(1.0, float(np.abs(matrix).max()))


def check_finite(matrix: np.ndarray, field: str, what: str) -> None:
    """A matrix computed from several inputs is finite (huge inputs can overflow)."""
    if not np.isfinite(matrix).all():
        raise ConfigError(field, f"{what} is not finite (its inputs overflow)", "values of a physical scale")


def check_spd(matrix: np.ndarray, field: str, what: str, *, relative: bool = False) -> None:
    """Symmetric positive definite; ``relative``: only no eigenvalue clearly negative against the largest (for a
    sum of matrices already checked one by one, where round-off is all that can fail)."""
    check_finite(matrix, field, what)
    if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-9 * _scale(matrix)):
        raise ConfigError(field, f"{what} is not symmetric", "a symmetric positive-definite matrix")
    eig = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
    bound = -1e-9 * abs(eig).max() if relative else 0.0
    if eig.min() <= bound:
        raise ConfigError(
            field, f"{what} is not positive definite (smallest eigenvalue {eig.min():.3g})",
            "a symmetric positive-definite matrix",
        )


def check_rigid_inertia(inertia: np.ndarray, field: str) -> None:
    """The rotational inertia of a rigid body: symmetric positive definite, and each principal moment at most the
    sum of the other two (the triangle inequality every mass distribution satisfies)."""
    check_spd(inertia, field, "the inertia about the CoG")
    moments = np.linalg.eigvalsh(inertia)  # ascending
    if moments[0] + moments[1] < moments[2] * (1.0 - 1e-9):
        raise ConfigError(
            field, f"principal moments {np.array2string(moments, precision=4)} violate I1 + I2 >= I3",
            "the inertia of a rigid body: each principal moment at most the sum of the other two")


def _check_psd(matrix: np.ndarray, field: str, what: str, allowed: str) -> None:
    """The symmetric part of ``matrix`` is positive semi-definite (within round-off)."""
    eig = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
    if eig.min() < -1e-9 * _scale(matrix):
        raise ConfigError(field, f"{what} (smallest eigenvalue {eig.min():.3g})", allowed)


def check_added_mass(added: np.ndarray, field: str) -> None:
    """Added mass is symmetric positive semi-definite: the fluid's kinetic energy ½ νᵀ M_A ν is never negative."""
    if not np.allclose(added, added.T, atol=1e-9 * _scale(added)):
        raise ConfigError(field, "not symmetric", "a symmetric 6x6 matrix")
    _check_psd(added, field, "not positive semi-definite",
               "a symmetric positive semi-definite 6x6 matrix (the fluid's kinetic energy is never negative)")


def check_dissipative(damping: np.ndarray, field: str) -> None:
    """Linear damping only dissipates: νᵀ D ν >= 0, i.e. D + Dᵀ positive semi-definite (D need not be
    symmetric)."""
    _check_psd(damping, field, "adds energy: D + D^T is not positive semi-definite",
               "a 6x6 matrix with D + D^T positive semi-definite (damping only dissipates)")


def check_on_link(point: np.ndarray, link: LinkSpec, field: str, what: str, reach_m: float = 0.0) -> None:
    """``point`` (in the frame of ``link``) lies in the link's cylinder (0 <= x <= L, sqrt(y^2 + z^2) <= r)
    enlarged by ``reach_m`` on every side."""
    L, r = link.length_m, link.radius_m
    tol = 1e-9 * max(L, r) + reach_m
    if not (-tol <= point[0] <= L + tol and math.hypot(point[1], point[2]) <= r + tol):
        where = f"link {link.name!r} (length {L:g} m, radius {r:g} m)"
        allowed = ("a point of the link's cylinder: 0 <= x <= length_m and sqrt(y^2 + z^2) <= radius_m" if not reach_m
                   else "a point within one link length of the link's cylinder (a farther mount would need a "
                   "structure that the model does not have)")
        raise ConfigError(field, f"{what} at {np.array2string(point, precision=4)} m lies "
                          f"{'outside' if not reach_m else 'too far from'} {where}", allowed)


def check_mount(point, link: LinkSpec, field: str, what: str) -> np.ndarray:
    """A joint, thruster or camera: on its link or within one link length of it."""
    point = np.array(point, dtype=float)
    check_on_link(point, link, field, what, reach_m=link.length_m)
    return point


def check_on_body(point: np.ndarray, extent_m: float, field: str, what: str) -> None:
    """``point`` (in the frame of a general body) lies within one extent of the sphere of radius ``extent_m``
    about the body's origin that holds its collision shapes (no check for a body without shapes)."""
    if extent_m > 0.0 and float(np.linalg.norm(point)) > 2.0 * extent_m * (1.0 + 1e-9):
        raise ConfigError(field, f"{what} at {np.array2string(np.asarray(point), precision=4)} m lies farther than "
                          f"{2.0 * extent_m:.4g} m from the body's origin", "a point within twice the radius of the "
                          "sphere about the origin that holds the body's collision shapes")

"""Multibody dynamics of a floating-base tree of links in a fluid: M(θ)ζ̇ + C(θ,ζ)ζ + D(θ,ζ)ζ + g(θ,η) = τ + τ_ext.

Free functions of ``(model, q, zeta)`` in the conventions of :mod:`uvms.conventions`. Added mass lives inside
the body inertias, never as a lagged force; C is built so that Ṁ − 2C is skew-symmetric; D and C are
evaluated at the fluid-relative velocity when the model has a current. The hot paths are numba kernels
(:mod:`uvms.dynamics.kernels`).
"""

from uvms.dynamics.api import (
    body_velocities,
    coriolis_matrix,
    damping_matrix,
    dynamics_terms,
    forward_dynamics,
    frame_jacobian,
    frame_jacobian_derivative,
    frame_pose,
    inverse_dynamics,
    kinetic_energy,
    link_poses,
    mass_matrix,
    nonlinear_effects,
    relative_velocity,
    restoring_forces,
)

__all__ = [
    "body_velocities",
    "coriolis_matrix",
    "damping_matrix",
    "dynamics_terms",
    "forward_dynamics",
    "frame_jacobian",
    "frame_jacobian_derivative",
    "frame_pose",
    "inverse_dynamics",
    "kinetic_energy",
    "link_poses",
    "mass_matrix",
    "nonlinear_effects",
    "relative_velocity",
    "restoring_forces",
]

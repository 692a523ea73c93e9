"""Public dynamics functions; thin, checked wrappers around the numba kernels."""

from __future__ import annotations

import numpy as np

from uvms.dynamics import kernels as K
from uvms.model.vehicle import VehicleModel
from uvms.spatial import transform

_F64 = np.dtype(np.float64)


def _vec(x, n: int, name: str) -> np.ndarray:
    """x as a float64 vector of length n (no copy when it already is one: this runs on every call)."""
    if type(x) is not np.ndarray or x.dtype is not _F64 or x.ndim != 1:
        x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape[0] != n or x.ndim != 1:
        raise ValueError(f"{name} must have shape ({n},), got {x.shape}")
    return x


def mass_matrix(model: VehicleModel, q) -> np.ndarray:
    """M(θ) (nv × nv), added mass included (CRBA with general body inertias)."""
    body, _, ints, _ = model.arrays
    return K.crba(body, ints, _vec(q, model.nq, "q"))


def dynamics_terms(model: VehicleModel, q, zeta) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M, C, D, g) at once, C and D at the fluid-relative velocity."""
    body, _, ints, vc = model.arrays
    return K.dynamics_terms_kernel(body, ints, vc, _vec(q, model.nq, "q"), _vec(zeta, model.nv, "zeta"))


def coriolis_matrix(model: VehicleModel, q, zeta) -> np.ndarray:
    """C(θ, ζ), rigid body and added mass together, with Ṁ − 2C skew-symmetric (Kirchhoff: −ad_νᵀ M ν per link)."""
    return dynamics_terms(model, q, zeta)[1]


def damping_matrix(model: VehicleModel, q, zeta) -> np.ndarray:
    """D(θ, ζ): linear damping, plus quadratic drag if the model has it; D(θ, ζ)ζ is the damping force."""
    return dynamics_terms(model, q, zeta)[2]


def restoring_forces(model: VehicleModel, q) -> np.ndarray:
    """g(θ, η): generalized gravity and buoyancy forces of every link (left-hand side of the dynamics)."""
    return dynamics_terms(model, q, np.zeros(model.nv))[3]


def nonlinear_effects(model: VehicleModel, q, zeta) -> np.ndarray:
    """h = C(θ,ζ)ζ + D(θ,ζ)ζ + g(θ,η) (recursive Newton-Euler with ζ̇ = 0)."""
    return inverse_dynamics(model, q, zeta, np.zeros(model.nv))


def inverse_dynamics(model: VehicleModel, q, zeta, zeta_dot) -> np.ndarray:
    """τ = M ζ̇ + C ζ + D ζ + g for absolute ζ (RNEA; with a current, on ζ_r and ζ̇_r)."""
    body, _, ints, vc = model.arrays
    return K.inverse_dynamics_kernel(body, ints, vc, _vec(q, model.nq, "q"), _vec(zeta, model.nv, "zeta"),
                                     _vec(zeta_dot, model.nv, "zeta_dot"))


def forward_dynamics(model: VehicleModel, q, zeta, tau, tau_ext=None) -> np.ndarray:
    """ζ̇ = M⁻¹(τ + τ_ext − Cζ − Dζ − g) by the articulated-body algorithm (added mass inside, O(n))."""
    body, _, ints, vc = model.arrays
    tau = _vec(tau, model.nv, "tau")
    if tau_ext is not None:
        tau = tau + _vec(tau_ext, model.nv, "tau_ext")
    return K.forward_dynamics_kernel(body, ints, vc, _vec(q, model.nq, "q"), _vec(zeta, model.nv, "zeta"), tau)


def relative_velocity(model: VehicleModel, q, zeta) -> np.ndarray:
    """ζ_r = ζ − [R_bᵀ v_c; 0]: the velocity relative to the model's uniform current (ζ itself without one)."""
    _, _, _, vc = model.arrays
    return K.relative_velocity(vc, _vec(q, model.nq, "q"), _vec(zeta, model.nv, "zeta"))


def kinetic_energy(model: VehicleModel, q, zeta) -> float:
    """½ ζ_rᵀ M ζ_r (added mass included; relative to the fluid)."""
    _, _, _, vc = model.arrays
    q = _vec(q, model.nq, "q")
    zr = K.relative_velocity(vc, q, _vec(zeta, model.nv, "zeta"))
    return 0.5 * float(zr @ mass_matrix(model, q) @ zr)


def link_poses(model: VehicleModel, q) -> np.ndarray:
    """(n_bodies, 4, 4) world poses T_world_link of every body."""
    body, _, ints, _ = model.arrays
    R_w, p_w = K.link_poses_kernel(body, ints, _vec(q, model.nq, "q"))
    T = np.zeros((model.n_bodies, 4, 4))
    T[:, :3, :3] = R_w
    T[:, :3, 3] = p_w
    T[:, 3, 3] = 1.0
    return T


def frame_pose(model: VehicleModel, q, frame: str) -> np.ndarray:
    """4×4 T_world_frame of ``"base"``, ``"camera"`` or a link name."""
    body, frames, ints, _ = model.arrays
    R, p = K.frame_pose_kernel(body, frames, ints, _vec(q, model.nq, "q"), model.frame_index(frame))
    return transform(R, p)


def frame_jacobian(model: VehicleModel, q, frame: str) -> np.ndarray:
    """6 × nv body Jacobian of a frame: its twist in its own coordinates (linear first), ν_frame = J ζ."""
    body, frames, ints, _ = model.arrays
    return K.frame_jacobian_and_derivative_kernel(body, frames, ints, _vec(q, model.nq, "q"), np.zeros(model.nv),
                                                  model.frame_index(frame))[0]


def frame_jacobian_derivative(model: VehicleModel, q, zeta, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """(J, J̇ζ) of a frame's body Jacobian: the frame acceleration is ν̇_frame = J ζ̇ + J̇ζ (analytic)."""
    body, frames, ints, _ = model.arrays
    return K.frame_jacobian_and_derivative_kernel(body, frames, ints, _vec(q, model.nq, "q"),
                                                  _vec(zeta, model.nv, "zeta"), model.frame_index(frame))


def body_velocities(model: VehicleModel, q, zeta) -> np.ndarray:
    """(n_bodies, 6) body twists of every link in its own frame."""
    body, _, ints, _ = model.arrays
    return K.body_velocities_kernel(body, ints, _vec(q, model.nq, "q"), _vec(zeta, model.nv, "zeta"))

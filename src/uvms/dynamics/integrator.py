"""Integration on the configuration manifold R³ × S³ × Rⁿ with RK4.

One step is the classical RK4 in the exponential coordinates of the step's starting configuration
(Munthe-Kaas RKMK4): q(δ) = q₀ ⊕ δ with p = p₀ + R₀ δ_p, R = R₀ exp(S(δ_φ)), θ = θ₀ + δ_θ, whose
derivative is δ̇ = [exp(S(δ_φ)) v; J_r(δ_φ)⁻¹ ω; θ̇]. It is fourth-order accurate on the manifold and keeps the
quaternion unit. The generalized force is held constant over the step (zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np

from uvms.dynamics.kernels import aba_workspace, forward_dynamics_into
from uvms.model.vehicle import VehicleModel
from uvms.spatial import jit, quat_exp, quat_multiply, quat_to_rotation, rotation_about_axis


@jit
def retract(q0, delta):
    """q₀ ⊕ δ: δ = [δ_p (base frame of q₀), δ_φ (rotation vector, body), δ_θ]."""
    q = q0.copy()
    R0 = quat_to_rotation(q0[3:7])
    for r in range(3):
        q[r] = q0[r] + R0[r, 0] * delta[0] + R0[r, 1] * delta[1] + R0[r, 2] * delta[2]
    quat = quat_multiply(q0[3:7], quat_exp(delta[3:6]))
    n = math.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    for k in range(4):
        q[3 + k] = quat[k] / n
    for k in range(6, delta.shape[0]):
        q[k + 1] = q0[k + 1] + delta[k]
    return q


@jit
def delta_dot(delta, zeta, out):
    """out = δ̇ of the exponential coordinates for the velocity ζ (body twist of the base + joint rates)."""
    for r in range(zeta.shape[0]):
        out[r] = zeta[r]
    f0, f1, f2 = delta[3], delta[4], delta[5]
    angle = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    if angle > 0.0:
        axis = np.empty(3)
        axis[0], axis[1], axis[2] = f0 / angle, f1 / angle, f2 / angle
        R = rotation_about_axis(axis, angle)
        for r in range(3):
            out[r] = R[r, 0] * zeta[0] + R[r, 1] * zeta[1] + R[r, 2] * zeta[2]
    # J_r⁻¹(φ) ω = ω + ½ φ × ω + c φ × (φ × ω), c = 1/θ² − (1 + cos θ)/(2 θ sin θ)
    w0, w1, w2 = zeta[3], zeta[4], zeta[5]
    if angle < 1e-4:
        c = 1.0 / 12.0 + angle * angle / 720.0
    else:
        c = 1.0 / angle**2 - (1.0 + math.cos(angle)) / (2.0 * angle * math.sin(angle))
    p0, p1, p2 = f1 * w2 - f2 * w1, f2 * w0 - f0 * w2, f0 * w1 - f1 * w0  # φ × ω
    out[3] = w0 + 0.5 * p0 + c * (f1 * p2 - f2 * p1)
    out[4] = w1 + 0.5 * p1 + c * (f2 * p0 - f0 * p2)
    out[5] = w2 + 0.5 * p2 + c * (f0 * p1 - f1 * p0)


@jit
def rk4_workspace(nb, nv):
    """Scratch of one RK4 step: the ABA workspace, five stage velocities and accelerations, and vectors."""
    return aba_workspace(nb), np.empty((4, nv)), np.empty((4, nv)), np.empty(nv), np.empty(nv), np.empty(nv)


@jit
def rk4_stage(q, zeta, delta, z_stage, vel, acc, k, dt):
    """After stage k < 3 of an RK4 step from (q, ζ): the state of stage k + 1 (δ and ζ in place, q returned)."""
    h = (0.5, 0.5, 1.0)[k] * dt
    for r in range(zeta.shape[0]):
        delta[r] = h * vel[k, r]
        z_stage[r] = zeta[r] + h * acc[k, r]
    return retract(q, delta)


@jit
def rk4_combine(q, zeta, delta, vel, acc, dt):
    """(q_next, ζ_next) of an RK4 step from (q, ζ) whose four stage rates are ``vel`` (δ̇) and ``acc`` (ζ̇)."""
    nv = zeta.shape[0]
    zeta_next = np.empty(nv)
    for r in range(nv):
        delta[r] = dt / 6.0 * (vel[0, r] + 2.0 * vel[1, r] + 2.0 * vel[2, r] + vel[3, r])
        zeta_next[r] = zeta[r] + dt / 6.0 * (acc[0, r] + 2.0 * acc[1, r] + 2.0 * acc[2, r] + acc[3, r])
    return retract(q, delta), zeta_next


@jit
def rk4_into(body, ints, vc, ws, q, zeta, tau, dt):
    """One RK4 step of (q, ζ) under a constant generalized force τ; returns (q_next, ζ_next)."""
    aba_ws, acc, vel, delta, z_stage, zr = ws
    for r in range(zeta.shape[0]):
        delta[r] = 0.0
        z_stage[r] = zeta[r]
    q_stage = q
    for k in range(4):
        forward_dynamics_into(body, ints, vc, q_stage, z_stage, tau, aba_ws, zr, acc[k])
        delta_dot(delta, z_stage, vel[k])
        if k < 3:
            q_stage = rk4_stage(q, zeta, delta, z_stage, vel, acc, k, dt)
    return rk4_combine(q, zeta, delta, vel, acc, dt)


@jit
def rk4_rollout_kernel(body, ints, vc, q, zeta, tau, dt, n_steps):
    """``n_steps`` RK4 steps under a constant τ, without leaving compiled code."""
    ws = rk4_workspace(ints[0], zeta.shape[0])
    for _ in range(n_steps):
        q, zeta = rk4_into(body, ints, vc, ws, q, zeta, tau, dt)
    return q, zeta


def rk4_step(model: VehicleModel, q, zeta, tau, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of the plant: returns (q_next, ζ_next)."""
    body, _, ints, vc = model.arrays
    return rk4_rollout_kernel(body, ints, vc, np.asarray(q, float), np.asarray(zeta, float), np.asarray(tau, float),
                              float(dt), 1)


def integrate_configuration(q, delta) -> np.ndarray:
    """q ⊕ δ on the configuration manifold (δ in the base frame and joint space; nv entries)."""
    return retract(np.asarray(q, float), np.asarray(delta, float))


def simulate_free(model: VehicleModel, q, zeta, tau, dt: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Roll the plant out for ``n_steps`` RK4 steps under a constant generalized force."""
    body, _, ints, vc = model.arrays
    return rk4_rollout_kernel(body, ints, vc, np.asarray(q, float), np.asarray(zeta, float), np.asarray(tau, float),
                              float(dt), int(n_steps))


@jit
def rk4_rollout_path_kernel(body, ints, vc, q, zeta, tau, dt, n_steps):
    """Like :func:`rk4_rollout_kernel`, and also returns the base position after every step (n_steps, 3)."""
    ws = rk4_workspace(ints[0], zeta.shape[0])
    path = np.empty((n_steps, 3))
    for k in range(n_steps):
        q, zeta = rk4_into(body, ints, vc, ws, q, zeta, tau, dt)
        for r in range(3):
            path[k, r] = q[r]
    return q, zeta, path


def simulate_path(model: VehicleModel, q, zeta, tau, dt: float, n_steps: int):
    """(q, ζ, base positions after each step) of an ``n_steps`` RK4 rollout under a constant generalized force."""
    body, _, ints, vc = model.arrays
    return rk4_rollout_path_kernel(body, ints, vc, np.asarray(q, float), np.asarray(zeta, float), np.asarray(tau, float),
                                   float(dt), int(n_steps))

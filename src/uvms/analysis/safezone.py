"""A conservative safe-zone bound d_min for the obstacle task (the paper's Section V-C, eq. 25).

When the obstacle task is active it sits at the top of the hierarchy, so its closed loop is exactly (eq. 17
without γ, eq. 25) Λ_obs σ̈ + (μ_obs + δ_obs + D_obs) σ̇ + K_obs(σ − d_min) = 0. Λ_obs, μ_obs and δ_obs are
state dependent (CONTROLLER.md §9.7), so we bound them over sampled configurations of the operating envelope
(joint angles around the C-shape, base attitude, every approach direction, velocities up to the largest speed
the scenario can reach), then take the worst corner of those bounds: the deepest penetration below d_min of the
scalar system started at σ = d_min with the largest approach speed. One control period of travel before the
activation takes effect and a fixed margin are added:

    d_min = d_r + max penetration + v_max T_control + margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvms import dynamics
from uvms.dynamics.integrator import integrate_configuration
from uvms.model.vehicle import VehicleModel
from uvms.spatial import rpy_to_quat


@dataclass(frozen=True)
class DMinEstimate:
    d_min_m: float
    radius_m: float
    lambda_min: float  # bounds of Λ_obs [kg] over the samples
    lambda_max: float
    damping_min: float  # bounds of μ_obs + δ_obs [kg/s] over the samples
    damping_max: float
    stiffness: float  # K_obs [N/m]
    task_damping: float  # D_obs [N s/m]
    approach_speed_m_s: float
    penetration_m: float  # worst-case travel below d_min after activation
    activation_travel_m: float  # v_max × control period
    margin_m: float
    samples: int

    def report(self) -> str:
        return "\n".join([
            "Safe-zone estimate for the obstacle task (eq. 25, worst case over the sampled envelope)",
            f"  samples                      {self.samples}",
            f"  Λ_obs                        [{self.lambda_min:.2f}, {self.lambda_max:.2f}] kg",
            f"  μ_obs + δ_obs                [{self.damping_min:.2f}, {self.damping_max:.2f}] kg/s",
            f"  K_obs, D_obs                 {self.stiffness:.1f} N/m, {self.task_damping:.1f} N s/m",
            f"  largest approach speed       {self.approach_speed_m_s:.3f} m/s",
            f"  penetration below d_min      {self.penetration_m:.3f} m",
            f"  travel before activation     {self.activation_travel_m:.3f} m",
            f"  margin                       {self.margin_m:.3f} m",
            f"  obstacle radius d_r          {self.radius_m:.3f} m",
            f"  d_min                        {self.d_min_m:.3f} m",
        ])


def penetration_depth(lam: float, damping: float, stiffness: float, speed: float, t_max: float = 60.0) -> float:
    """Deepest excursion below the set-point of Λ ẍ + c ẋ + K x = 0, x(0) = 0, ẋ(0) = −speed (closed form)."""
    if speed <= 0.0:
        return 0.0
    if damping < 0.0 or stiffness <= 0.0:
        return math.inf  # the oscillation grows (or never turns back): no finite bound
    if damping == 0.0:
        return speed * math.sqrt(lam / stiffness)
    wn = math.sqrt(stiffness / lam)
    zeta = damping / (2.0 * math.sqrt(stiffness * lam))
    if zeta < 1.0:
        wd = wn * math.sqrt(1.0 - zeta * zeta)
        t_peak = math.atan2(wd, zeta * wn) / wd
        return speed / wd * math.exp(-zeta * wn * t_peak) * math.sin(wd * t_peak)
    if zeta == 1.0:
        return speed / wn * math.exp(-1.0)
    r1 = -wn * (zeta - math.sqrt(zeta * zeta - 1.0))
    r2 = -wn * (zeta + math.sqrt(zeta * zeta - 1.0))
    if r1 == 0.0:  # ζ ≳ 1e8: the difference cancels; r1 r2 = ωn² gives the slow root without it (the direct form
        r1 = wn * wn / r2  # is kept elsewhere: the d_min of the scenarios stays the same to the last bit)
    t_peak = math.log(r2 / r1) / (r1 - r2)
    return speed * (math.exp(r1 * t_peak) - math.exp(r2 * t_peak)) / (r1 - r2)


def obstacle_task_dynamics(model: VehicleModel, q, zeta, direction_world, h: float = 1e-6) -> tuple[float, float]:
    """(Λ_obs, μ_obs + δ_obs) of the obstacle task at the top of the hierarchy, for an obstacle in the unit
    direction ``direction_world`` from the base: Λ_1 = (J_1M⁻¹J_1ᵀ)⁻¹, Z_1 = M⁻¹J_1ᵀΛ_1,
    μ_11 + δ_11 = Z_1ᵀ(C + D)Z_1 − Λ_1 J̇_1 Z_1 (CONTROLLER.md §3), J̇_1 by central difference along ζ."""
    center = np.asarray(q[0:3]) + np.asarray(direction_world)

    def jac(qq):
        d = center - qq[0:3]
        n = d / np.linalg.norm(d)
        R = dynamics.frame_pose(model, qq, "base")[:3, :3]
        J = np.zeros(model.nv)
        J[0:3] = -n @ R
        return J

    M, C, D, _ = dynamics.dynamics_terms(model, q, zeta)
    J = jac(q)
    Minv_J = np.linalg.solve(M, J)
    lam = 1.0 / float(J @ Minv_J)
    Z = Minv_J * lam
    speed = float(np.linalg.norm(zeta))
    Jdot = np.zeros(model.nv)
    if speed > 0.0:
        step = h / speed
        Jdot = (jac(integrate_configuration(q, step * zeta)) - jac(integrate_configuration(q, -step * zeta))) / (2 * step)
    return lam, float(Z @ (C + D) @ Z - lam * (Jdot @ Z))


@dataclass(frozen=True)
class ApproachBounds:
    """The operating envelope over which the terms of eq. 25 are bounded: joint angles within
    ``joint_spread_deg`` of the reference ``theta_C_rad``, base roll and pitch within ``attitude_deg`` (any yaw),
    and the largest camera twist the reference can ask for (``max_linear_m_s``, ``max_angular_rad_s``; the IBVS
    bounds of the docking scenario). One control period (1 / ``control_rate_hz``) is the travel before an activation
    acts."""

    theta_C_rad: tuple[float, ...]
    max_linear_m_s: float
    max_angular_rad_s: float
    control_rate_hz: float
    joint_spread_deg: float = 20.0
    attitude_deg: float = 10.0


def estimate_d_min(model: VehicleModel, obstacle, stiffness: float, damping: float, bounds: ApproachBounds, *,
                   n_samples: int = 256, margin_m: float = 0.05, seed: int = 0) -> DMinEstimate:
    """d_min for a sphere obstacle task (``obstacle.radius_m`` is d_r) with the impedance K_obs = ``stiffness``,
    D_obs = ``damping`` while active, on the controller model ``model``, over the envelope ``bounds``.

    The base speed bound is the camera's, v_max = v_c,max + ω_c,max × (camera lever arm in the reference shape).
    """
    rng = np.random.default_rng(seed)
    theta_C = np.asarray(bounds.theta_C_rad, dtype=float)
    if theta_C.shape != (model.n_joints,):
        raise ValueError(f"theta_C_rad has {theta_C.size} angles, the model {model.n_joints} joints")
    q_ref = model.neutral_configuration()
    q_ref[7:] = theta_C
    lever = float(np.linalg.norm(dynamics.frame_pose(model, q_ref, "camera")[:3, 3] - q_ref[0:3]))
    v_max = bounds.max_linear_m_s + bounds.max_angular_rad_s * lever
    w_max = bounds.max_angular_rad_s
    lams, damps = [], []
    for _ in range(n_samples):
        q = model.neutral_configuration()
        q[3:7] = rpy_to_quat(*np.radians(rng.uniform(-bounds.attitude_deg, bounds.attitude_deg, 2)),
                             rng.uniform(-math.pi, math.pi))
        q[7:] = theta_C + np.radians(rng.uniform(-bounds.joint_spread_deg, bounds.joint_spread_deg, model.n_joints))
        zeta = np.zeros(model.nv)
        zeta[0:3] = _random_unit(rng) * v_max * rng.uniform(0.0, 1.0)
        zeta[3:6] = _random_unit(rng) * w_max * rng.uniform(0.0, 1.0)
        zeta[6:] = rng.uniform(-w_max, w_max, model.n_joints)
        lam, damp = obstacle_task_dynamics(model, q, zeta, _random_unit(rng))
        lams.append(lam)
        damps.append(damp)
    K, D_obs = float(stiffness), float(damping)
    lam_lo, lam_hi, c_lo, c_hi = min(lams), max(lams), min(damps), max(damps)
    penetration = max(penetration_depth(lam, c + D_obs, K, v_max) for lam in (lam_lo, lam_hi) for c in (c_lo, c_hi))
    travel = v_max / bounds.control_rate_hz
    radius = float(obstacle.radius_m)
    return DMinEstimate(
        d_min_m=radius + penetration + travel + margin_m, radius_m=radius, lambda_min=lam_lo, lambda_max=lam_hi,
        damping_min=c_lo, damping_max=c_hi, stiffness=K, task_damping=D_obs, approach_speed_m_s=v_max,
        penetration_m=penetration, activation_travel_m=travel, margin_m=margin_m, samples=n_samples,
    )


def _random_unit(rng) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)

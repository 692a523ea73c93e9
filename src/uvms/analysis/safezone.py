"""A conservative safe-zone bound d_min for set-based distance tasks (the paper's Section V-C, eq. 25).

When a distance task is active it sits at the top of the hierarchy, so its closed loop is exactly (eq. 17
without γ, eq. 25) Λ σ̈ + (μ + δ + D_obs) σ̇ + K_obs(σ − d_min) = 0. Λ, μ and δ are state dependent
(docs/controller.md §13, item 7): the curvature term of J̇ grows like 1/σ, and for a hull task they depend on which link is
closest. So we bound them over sampled states of the operating envelope (joint angles around the C-shape, base
attitude, every approach direction, velocities up to the largest speeds the scenario can reach), with the task
placed at σ = ``evaluated_at_m`` from the body, or **at σ = d_min itself** (``evaluated_at_m=None``: a fixed
point, the bound evaluated where the task activates, then again at the new bound until it moves by less than
0.1 mm), then take the worst corner of those bounds: the deepest penetration below d_min of the scalar system
started at σ = d_min with the largest approach speed. One control period of travel before the activation takes
effect and a fixed margin are added:

    d_min = d_r + max penetration + v_max T_control + margin    (the base origin to a sphere of radius d_r)
    d_min = max penetration + v_max T_control + margin          (a hull task: σ is already a clearance)

For the base task v_max is the bound of the base speed; for a hull task it is the largest −σ̇ over the sampled
states. :func:`envelope_check` says after a run whether the run stayed inside the envelope its bound assumed.

Two ways to bound the penetration (``method``):

* ``"corners"`` — eq. 25 as the paper reads it: Λ and μ + δ taken as constants, the worst corner of their sampled
  bounds (μ + δ as a damping coefficient, which can be negative: then no bound);
* ``"energy"`` — for a scalar task at the top of the hierarchy μ = Λ̇/2 (Λ̇ − 2μ is skew, docs/controller.md §2), which
  does no work: V = ½Λσ̇² + ½K(σ − d_min)² obeys V̇ = −(δ + D)σ̇² ≤ 0 whatever Λ(t) does. With s the depth below
  d_min and W = ½Λṡ² its kinetic part, dW/ds = −(δ + D)ṡ − Ks ≤ −c√(2W/Λ_max) − Ks with c = D + min δ (δ ≥ 0),
  the equation of the constant-inertia system Λ_max at damping c; by comparison W reaches 0 (the deepest point)
  no later than in that system, started at the same speed with W(0) = ½Λ(0)v² ≤ ½Λ_max v². So the penetration
  is at most ``penetration_depth(Λ_max, D + min δ, K, v)``, rigorously for the exact closed loop (no saturation,
  the controller's model), and without μ: the hull task's Λ moves fast between the links' inertias where the
  closest link changes, which makes its μ + δ corner unbounded (docs/controller.md §12).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvms import dynamics
from uvms.dynamics.integrator import integrate_configuration
from uvms.model import layout as K
from uvms.model.vehicle import VehicleModel
from uvms.spatial import rpy_to_quat

FIXED_POINT_TOLERANCE_M = 1e-3  # of d_min at σ = d_min
FIXED_POINT_ITERATIONS = 40


@dataclass(frozen=True)
class DMinEstimate:
    d_min_m: float
    radius_m: float  # d_r of a base task (0 for a hull task)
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
    evaluated_at_m: float = 1.0  # σ at which Λ, μ and δ were bounded (d_min itself after the fixed point)
    method: str = "corners"  # "corners" (μ + δ as a constant damping, its worst corner) or "energy" (μ lossless)
    delta_min: float = math.nan  # the smallest δ_obs [kg/s] over the samples (the "energy" bound's damping D + δ)
    evaluations: int = 1  # evaluations of the bounds (> 1: the fixed point at σ = d_min)
    task: str = "base"  # "base" or "hull"
    joint_spread_deg: float = 20.0  # the envelope: |θ − θ_C| within this
    attitude_deg: float = 10.0  # |roll|, |pitch| within this
    max_base_speed_m_s: float = 0.0  # ‖v‖ of the base within this
    max_angular_rad_s: float = 0.0  # ‖ω‖ of the base within this
    max_joint_rate_rad_s: float = 0.0  # every |θ̇_i| within this

    def report(self) -> str:
        at = (f"at σ = d_min (the smallest σ whose bound is ≤ σ; {self.evaluations} evaluations)"
              if self.evaluations > 1 else f"with the body at σ = {self.evaluated_at_m:.3f} m")
        lines = [
            f"Safe-zone estimate for the {self.task} distance task (eq. 25, worst case over the sampled envelope)",
            f"  samples                      {self.samples}",
            f"  envelope                     |θ − θ_C| ≤ {self.joint_spread_deg:g}°, |roll|, |pitch| ≤ "
            f"{self.attitude_deg:g}°, ‖v‖ ≤ {self.max_base_speed_m_s:.3f} m/s, ‖ω‖ ≤ "
            f"{self.max_angular_rad_s:.3f} rad/s, |θ̇| ≤ {self.max_joint_rate_rad_s:.3f} rad/s",
            f"  task dynamics                {at}",
            f"  Λ_obs                        [{self.lambda_min:.2f}, {self.lambda_max:.2f}] kg",
            f"  μ_obs + δ_obs                [{self.damping_min:.2f}, {self.damping_max:.2f}] kg/s",
            f"  δ_obs ≥                      {self.delta_min:.2f} kg/s",
            f"  penetration bound            {self.method}" + (" (Λ_max at damping D + min δ; μ = Λ̇/2 does no work)"
                                                              if self.method == "energy" else
                                                              " (the worst corner of Λ and μ + δ)"),
            f"  K_obs, D_obs                 {self.stiffness:.1f} N/m, {self.task_damping:.1f} N s/m",
            f"  largest approach speed       {self.approach_speed_m_s:.3f} m/s",
            f"  penetration below d_min      {self.penetration_m:.3f} m",
            f"  travel before activation     {self.activation_travel_m:.3f} m",
            f"  margin                       {self.margin_m:.3f} m",
        ]
        if self.task == "base":
            lines.append(f"  obstacle radius d_r          {self.radius_m:.3f} m")
        lines.append(f"  d_min                        {self.d_min_m:.3f} m" +
                     (" (a clearance of the hull)" if self.task == "hull" else ""))
        return "\n".join(lines)


def penetration_depth(lam: float, damping: float, stiffness: float, speed: float, t_max: float = 60.0) -> float:
    """Deepest excursion below the set-point of Λ ẍ + c ẋ + K x = 0, x(0) = 0, ẋ(0) = −speed (closed form)."""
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


def top_level_dynamics(M, C, D, J, J_dot) -> tuple[float, float, float]:
    """(Λ, μ + δ, δ) of a scalar task J at the top of the hierarchy: Λ_1 = (J_1M⁻¹J_1ᵀ)⁻¹, Z_1 = M⁻¹J_1ᵀΛ_1,
    μ_11 + δ_11 = Z_1ᵀ(C + D)Z_1 − Λ_1 J̇_1 Z_1 and δ_11 = Z_1ᵀDZ_1 (docs/controller.md §3), J̇_1 the row along ζ."""
    Minv_J = np.linalg.solve(M, J)
    lam = 1.0 / float(J @ Minv_J)
    Z = Minv_J * lam
    return lam, float(Z @ (C + D) @ Z - lam * (J_dot @ Z)), float(Z @ D @ Z)


def obstacle_task_dynamics(model: VehicleModel, q, zeta, direction_world, h: float = 1e-6,
                           distance_m: float = 1.0) -> tuple[float, float]:
    """(Λ_obs, μ_obs + δ_obs) of the base-point obstacle task at the top of the hierarchy, for an obstacle centre
    ``distance_m`` away from the base in the unit direction ``direction_world`` (:func:`top_level_dynamics`, J̇_1
    by central difference along ζ)."""
    return obstacle_task_terms(model, q, zeta, direction_world, h, distance_m)[:2]


def obstacle_task_terms(model: VehicleModel, q, zeta, direction_world, h: float = 1e-6,
                        distance_m: float = 1.0) -> tuple[float, float, float]:
    """(Λ_obs, μ_obs + δ_obs, δ_obs) of :func:`obstacle_task_dynamics`."""
    center = np.asarray(q[0:3]) + distance_m * np.asarray(direction_world)  # (1.0 × d is d: the same bits)

    def jac(qq):
        d = center - qq[0:3]
        n = d / np.linalg.norm(d)
        R = dynamics.frame_pose(model, qq, "base")[:3, :3]
        J = np.zeros(model.nv)
        J[0:3] = -n @ R
        return J

    M, C, D, _ = dynamics.dynamics_terms(model, q, zeta)
    J = jac(q)
    speed = float(np.linalg.norm(zeta))
    Jdot = np.zeros(model.nv)
    if speed > 0.0:
        step = h / speed
        Jdot = (jac(integrate_configuration(q, step * zeta)) - jac(integrate_configuration(q, -step * zeta))) / (2 * step)
    return top_level_dynamics(M, C, D, J, Jdot)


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
    max_joint_rate_rad_s: float | None = None  # |θ̇| bound of the samples (None: max_angular_rad_s)

    @property
    def joint_rate_rad_s(self) -> float:
        return self.max_angular_rad_s if self.max_joint_rate_rad_s is None else self.max_joint_rate_rad_s

    def base_speed_m_s(self, model: VehicleModel) -> float:
        """v_max = v_c,max + ω_c,max × (the camera's lever arm from the base in the reference shape)."""
        q_ref = model.neutral_configuration()
        q_ref[7:] = np.asarray(self.theta_C_rad, dtype=float)
        lever = float(np.linalg.norm(dynamics.frame_pose(model, q_ref, "camera")[:3, 3] - q_ref[0:3]))
        return self.max_linear_m_s + self.max_angular_rad_s * lever


def envelope_samples(model: VehicleModel, bounds: ApproachBounds, n_samples: int, seed: int):
    """(q, ζ, a unit direction) per sample of the envelope (the draws of every estimate, in one order)."""
    rng = np.random.default_rng(seed)
    theta_C = np.asarray(bounds.theta_C_rad, dtype=float)
    if theta_C.shape != (model.n_joints,):
        raise ValueError(f"theta_C_rad has {theta_C.size} angles, the model {model.n_joints} joints")
    v_max, w_max = bounds.base_speed_m_s(model), bounds.max_angular_rad_s
    samples = []
    for _ in range(n_samples):
        q = model.neutral_configuration()
        q[3:7] = rpy_to_quat(*np.radians(rng.uniform(-bounds.attitude_deg, bounds.attitude_deg, 2)),
                             rng.uniform(-math.pi, math.pi))
        q[7:] = theta_C + np.radians(rng.uniform(-bounds.joint_spread_deg, bounds.joint_spread_deg, model.n_joints))
        zeta = np.zeros(model.nv)
        zeta[0:3] = _random_unit(rng) * v_max * rng.uniform(0.0, 1.0)
        zeta[3:6] = _random_unit(rng) * w_max * rng.uniform(0.0, 1.0)
        zeta[6:] = rng.uniform(-bounds.joint_rate_rad_s, bounds.joint_rate_rad_s, model.n_joints)
        samples.append((q, zeta, _random_unit(rng)))
    return samples


def _bound(evaluate, lowest_m: float, evaluated_at_m: float | None):
    """The d_min of ``evaluate(σ) → (d_min, parts)`` with the task dynamics at σ = ``evaluated_at_m``, or (None) at
    σ = d_min: the smallest σ ≥ ``lowest_m`` found with evaluate(σ) ≤ σ (the bound that the dynamics at σ ask for
    does not exceed σ), by stepping σ ← evaluate(σ) up from ``lowest_m`` until it holds, then bisecting the last
    step to FIXED_POINT_TOLERANCE_M. Returns (d_min, parts at it, σ used, evaluations)."""
    if evaluated_at_m is not None:
        d, parts = evaluate(float(evaluated_at_m))
        return d, parts, float(evaluated_at_m), 1
    count = 0

    def sufficient(sigma):
        nonlocal count
        count += 1
        d, parts = evaluate(sigma)
        return d <= sigma + 0.1 * FIXED_POINT_TOLERANCE_M, d, parts

    lo = float(lowest_m)
    ok, d, parts = sufficient(lo)
    if ok:
        return lo, parts, lo, count
    hi, hi_parts = lo, parts
    while True:  # σ only grows: it ends once the dynamics at σ ask for no more than σ (or the bound is unbounded)
        if not math.isfinite(d) or count >= FIXED_POINT_ITERATIONS:
            return math.inf, parts, d, count
        lo, hi = hi, max(d, hi + FIXED_POINT_TOLERANCE_M)
        ok, d, parts = sufficient(hi)
        if ok:
            hi_parts = parts
            break
    while hi - lo > FIXED_POINT_TOLERANCE_M and count < FIXED_POINT_ITERATIONS:
        mid = 0.5 * (lo + hi)
        ok, _, parts = sufficient(mid)
        if ok:
            hi, hi_parts = mid, parts
        else:
            lo = mid
    return hi, hi_parts, hi, count


METHODS = ("corners", "energy")


def _penetration(method, lams, damps, deltas, K, D_obs, speed):
    """((Λ_lo, Λ_hi, (μ+δ)_lo, (μ+δ)_hi, δ_lo), the penetration bound of ``method``) (module docstring)."""
    lam_lo, lam_hi, c_lo, c_hi, d_lo = min(lams), max(lams), min(damps), max(damps), min(deltas)
    if method == "corners":
        penetration = max(penetration_depth(lam, c + D_obs, K, speed) for lam in (lam_lo, lam_hi)
                          for c in (c_lo, c_hi))
    elif method == "energy":
        penetration = penetration_depth(lam_hi, D_obs + d_lo, K, speed)
    else:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    return (lam_lo, lam_hi, c_lo, c_hi, d_lo), penetration


def estimate_d_min(model: VehicleModel, obstacle, stiffness: float, damping: float, bounds: ApproachBounds, *,
                   n_samples: int = 256, margin_m: float = 0.05, seed: int = 0,
                   evaluated_at_m: float | None = 1.0, method: str = "corners") -> DMinEstimate:
    """d_min for a sphere obstacle task (``obstacle.radius_m`` is d_r) with the impedance K_obs = ``stiffness``,
    D_obs = ``damping`` while active, on the controller model ``model``, over the envelope ``bounds``; the task's
    dynamics are bounded with the centre ``evaluated_at_m`` from the base (None: at σ = d_min, a fixed point),
    the penetration by ``method`` (module docstring).

    The base speed bound is the camera's, v_max = v_c,max + ω_c,max × (camera lever arm in the reference shape).
    """
    v_max = bounds.base_speed_m_s(model)
    samples = envelope_samples(model, bounds, n_samples, seed)
    K, D_obs = float(stiffness), float(damping)
    travel = v_max / bounds.control_rate_hz
    radius = float(obstacle.radius_m)

    def evaluate_one_by_one(sigma):  # (the reproduction's estimate at one distance: its d_min to the last bit)
        lams, damps, deltas = [], [], []
        for q, zeta, direction in samples:
            lam, damp, delta = obstacle_task_terms(model, q, zeta, direction, distance_m=sigma)
            lams.append(lam)
            damps.append(damp)
            deltas.append(delta)
        bounds_, penetration = _penetration(method, lams, damps, deltas, K, D_obs, v_max)
        return radius + penetration + travel + margin_m, (bounds_, penetration)

    batch = None

    def evaluate_batch(sigma):  # the same terms with J̇ analytic, all samples at once (the fixed point's many σ)
        nonlocal batch
        if batch is None:
            batch = _base_task_batch(model, samples)
        lams, damps, deltas = _base_task_dynamics(batch, sigma)
        bounds_, penetration = _penetration(method, lams, damps, deltas, K, D_obs, v_max)
        return radius + penetration + travel + margin_m, (bounds_, penetration)

    evaluate = evaluate_one_by_one if evaluated_at_m is not None else evaluate_batch
    d_min, ((lam_lo, lam_hi, c_lo, c_hi, d_lo), penetration), at, evaluations = _bound(
        evaluate, radius + travel + margin_m, evaluated_at_m)
    if not math.isfinite(d_min):
        penetration = math.inf
    return DMinEstimate(
        d_min_m=d_min, radius_m=radius, lambda_min=lam_lo, lambda_max=lam_hi,
        damping_min=c_lo, damping_max=c_hi, stiffness=K, task_damping=D_obs, approach_speed_m_s=v_max,
        penetration_m=penetration, activation_travel_m=travel, margin_m=margin_m, samples=n_samples,
        evaluated_at_m=at, evaluations=evaluations, method=method, delta_min=d_lo, task="base",
        joint_spread_deg=bounds.joint_spread_deg,
        attitude_deg=bounds.attitude_deg, max_base_speed_m_s=v_max, max_angular_rad_s=bounds.max_angular_rad_s,
        max_joint_rate_rad_s=bounds.joint_rate_rad_s,
    )


def _base_task_batch(model, samples):
    """(M⁻¹, C + D, R_b, ζ, directions) of every sample, stacked."""
    from uvms.spatial import quat_to_rotation

    Minv, CD, DD, R, Z, U = [], [], [], [], [], []
    for q, zeta, direction in samples:
        M, C, D, _ = dynamics.dynamics_terms(model, q, zeta)
        Minv.append(np.linalg.inv(M))
        CD.append(C + D)
        DD.append(D)
        R.append(np.asarray(quat_to_rotation(q[3:7])))
        Z.append(zeta)
        U.append(direction)
    return tuple(np.array(x) for x in (Minv, CD, DD, R, Z, U))


def _base_task_dynamics(batch, sigma):
    """(Λ, μ + δ, δ) per sample of the base-point task with the centre σ from the base along each direction:
    J = [−uᵀ, 0, 0] with u = R_bᵀn̂, J̇ = [((I − n̂n̂ᵀ)ṗ_b/σ)ᵀR_b + (ω × u)ᵀ, 0, 0] (docs/controller.md §7)."""
    Minv, CD, DD, R, Z, n = batch
    N, nv = Z.shape
    u = np.einsum("sij,si->sj", R, n)
    J = np.zeros((N, nv))
    J[:, 0:3] = -u
    pd = np.einsum("sij,sj->si", R, Z[:, 0:3])
    tangential = pd - n * np.einsum("si,si->s", n, pd)[:, None]
    J_dot = np.zeros((N, nv))
    J_dot[:, 0:3] = np.einsum("si,sij->sj", tangential / sigma, R) + np.cross(Z[:, 3:6], u)
    Minv_J = np.einsum("sij,sj->si", Minv, J)
    lam = 1.0 / np.einsum("si,si->s", J, Minv_J)
    Zt = Minv_J * lam[:, None]
    damp = np.einsum("si,sij,sj->s", Zt, CD, Zt) - lam * np.einsum("si,si->s", J_dot, Zt)
    return lam.tolist(), damp.tolist(), np.einsum("si,sij,sj->s", Zt, DD, Zt).tolist()


def _place_body(task, model, q, sample_rng, sigma):
    """The body's packed row moved so that the hull task reads about σ at q: a sphere or a box beside a random
    point of a random vehicle shape's core, a plane shifted along its normal (exact), anything else along a random
    direction by bisection."""
    from uvms.control.tasks.hull import hull_distance_kernel  # (the analysis layer sits above control)
    from uvms.geometry.distance import PAIR_JACOBIAN, pair_workspace

    body_arrays, _, ints, _ = model.arrays
    rows = task._vehicle
    env = np.array(task._environment)
    n = rows.shape[0]
    pairs = np.empty((n, 1, PAIR_JACOBIAN + model.nv))
    ws = pair_workspace(model.n_bodies)
    J = np.empty(model.nv)
    still = np.zeros(model.nv)
    none = np.empty((0, 0, 0))

    def value(e):
        return hull_distance_kernel(body_arrays, ints, rows, e, float(task.softness_m), q, still, pairs, ws, J,
                                    none, J)[0]

    kind = int(env[0, K.SHAPE_KIND])
    if kind == K.KIND_PLANE:
        normal = env[0, K.SHAPE_R + 2:K.SHAPE_R + 9:3].copy()
        env[0, K.SHAPE_P:K.SHAPE_P + 3] -= (sigma - value(env)) * normal  # every pair shifts by the same amount
        env[0, K.SHAPE_P:K.SHAPE_P + 3] -= (sigma - value(env)) * normal  # (once more: rounding of the first)
        return env
    T = dynamics.link_poses(model, q)
    i = int(sample_rng.integers(n))
    link = int(rows[i, K.SHAPE_BODY])
    R_shape = T[link, :3, :3] @ rows[i, K.SHAPE_R:K.SHAPE_R + 9].reshape(3, 3)
    centre = T[link, :3, :3] @ rows[i, K.SHAPE_P:K.SHAPE_P + 3] + T[link, :3, 3]
    axis = R_shape[:, 0]
    half = rows[i, K.SHAPE_PARAMS + 1] if int(rows[i, K.SHAPE_KIND]) == K.KIND_CAPSULE else 0.0
    point = centre + sample_rng.uniform(-half, half) * axis
    g = sample_rng.normal(size=3)
    if half > 0.0:
        g -= (g @ axis) * axis
    direction = g / np.linalg.norm(g)
    if kind == K.KIND_SPHERE:
        reach = rows[i, K.SHAPE_PARAMS] + env[0, K.SHAPE_PARAMS]
        env[0, K.SHAPE_P:K.SHAPE_P + 3] = point + (reach + sigma) * direction
        return env
    lo, hi = 0.0, 10.0
    for _ in range(60):  # σ grows along the direction once the body is beside the shape
        mid = 0.5 * (lo + hi)
        env[0, K.SHAPE_P:K.SHAPE_P + 3] = point + mid * direction
        lo, hi = (mid, hi) if value(env) < sigma else (lo, mid)
    env[0, K.SHAPE_P:K.SHAPE_P + 3] = point + hi * direction
    return env


def estimate_hull_d_min(model: VehicleModel, task, stiffness: float, damping: float, bounds: ApproachBounds, *,
                        n_samples: int = 256, margin_m: float = 0.05, seed: int = 0,
                        evaluated_at_m: float | None = None, method: str = "energy") -> DMinEstimate:
    """d_min (a clearance) for a hull task (:class:`~uvms.control.tasks.hull.HullDistanceTask`) with the
    impedance K_obs = ``stiffness``, D_obs = ``damping``, over the envelope ``bounds``: at every sampled state the
    body is placed at σ ≈ d_min from a random point of a random vehicle shape (:func:`_place_body`), and Λ and
    μ + δ of the task come from its J and its analytic J̇ row (:func:`top_level_dynamics`). The approach speed is
    the largest −σ̇ over the samples. ``evaluated_at_m`` None: the fixed point at σ = d_min; ``method``: the
    penetration bound (module docstring; "corners" is often unbounded for hull tasks)."""
    from uvms.control.tasks.hull import hull_distance_kernel
    from uvms.geometry.distance import PAIR_JACOBIAN, pair_workspace

    samples = envelope_samples(model, bounds, n_samples, seed)
    terms = [dynamics.dynamics_terms(model, q, zeta) for q, zeta, _ in samples]  # (the same at every σ)
    K_obs, D_obs = float(stiffness), float(damping)
    body_arrays, _, ints, _ = model.arrays
    rows = task._vehicle
    n = rows.shape[0]
    pairs = np.empty((n, 1, PAIR_JACOBIAN + model.nv))
    jdot_rows = np.empty((n, 1, model.nv))
    ws = pair_workspace(model.n_bodies)

    def evaluate(sigma):
        rng = np.random.default_rng(seed + 1)  # the same placements at every σ
        lams, damps, deltas, speed = [], [], [], 0.0
        for (q, zeta, _), (M, C, D, _) in zip(samples, terms):
            env = _place_body(task, model, q, rng, sigma)
            J, J_dot = np.empty(model.nv), np.empty(model.nv)
            hull_distance_kernel(body_arrays, ints, rows, env, float(task.softness_m), q, zeta, pairs, ws, J,
                                 jdot_rows, J_dot)
            lam, damp, delta = top_level_dynamics(M, C, D, J, J_dot)
            lams.append(lam)
            damps.append(damp)
            deltas.append(delta)
            speed = max(speed, abs(float(J @ zeta)))
        bounds_, penetration = _penetration(method, lams, damps, deltas, K_obs, D_obs, speed)
        return penetration + speed / bounds.control_rate_hz + margin_m, (bounds_, penetration, speed)

    d_min, ((lam_lo, lam_hi, c_lo, c_hi, d_lo), penetration, speed), at, evaluations = _bound(
        evaluate, margin_m, evaluated_at_m)
    if not math.isfinite(d_min):
        penetration = math.inf
    return DMinEstimate(
        d_min_m=d_min, radius_m=0.0, lambda_min=lam_lo, lambda_max=lam_hi, damping_min=c_lo, damping_max=c_hi,
        stiffness=K_obs, task_damping=D_obs, approach_speed_m_s=speed, penetration_m=penetration,
        activation_travel_m=speed / bounds.control_rate_hz, margin_m=margin_m, samples=n_samples, evaluated_at_m=at,
        evaluations=evaluations, method=method, delta_min=d_lo, task="hull", joint_spread_deg=bounds.joint_spread_deg,
        attitude_deg=bounds.attitude_deg, max_base_speed_m_s=bounds.base_speed_m_s(model),
        max_angular_rad_s=bounds.max_angular_rad_s, max_joint_rate_rad_s=bounds.joint_rate_rad_s,
    )


def envelope_check(estimate: DMinEstimate, trajectory, theta_C, rates: dict[str, str] | None = None) -> dict:
    """Whether a run stayed inside the envelope its d_min was computed for: the run's largest |θ − θ_C| [deg],
    |roll| and |pitch| [deg], base speed ‖v‖, base angular speed ‖ω‖ and joint rate |θ̇| against the estimate's
    bounds, and, for each column of ``rates`` (a set task's σ̇ column by task name), the largest approach speed
    −σ̇ against the estimate's. Read block by block. Returns {"ok": bool, "checked": the quantities the bound
    depends on (all of them for "corners"; for "energy" the configuration and the approach speeds), quantity:
    [run's largest, bound]}."""
    n = len(theta_C)
    columns = ([f"theta_{i + 1}_rad" for i in range(n)] + ["base_roll_rad", "base_pitch_rad"]
               + ["base_u_m_s", "base_v_m_s", "base_w_m_s", "base_p_rad_s", "base_q_rad_s", "base_r_rad_s"]
               + [f"theta_dot_{i + 1}_rad_s" for i in range(n)] + list((rates or {}).values()))
    worst = np.zeros(5 + len(rates or {}))
    theta_C = np.asarray(theta_C, dtype=float)
    for block in trajectory.chunks(columns):
        if len(block) == 0:
            continue
        b = np.asarray(block)
        worst[0] = max(worst[0], float(np.degrees(np.abs(b[:, :n] - theta_C).max())))
        worst[1] = max(worst[1], float(np.degrees(np.abs(b[:, n:n + 2]).max())))
        worst[2] = max(worst[2], float(np.linalg.norm(b[:, n + 2:n + 5], axis=1).max()))
        worst[3] = max(worst[3], float(np.linalg.norm(b[:, n + 5:n + 8], axis=1).max()))
        worst[4] = max(worst[4], float(np.abs(b[:, n + 8:2 * n + 8]).max()))
        for k in range(len(rates or {})):
            worst[5 + k] = max(worst[5 + k], float(np.nanmax(-b[:, 2 * n + 8 + k], initial=0.0)))
    bounds = [estimate.joint_spread_deg, estimate.attitude_deg, estimate.max_base_speed_m_s,
              estimate.max_angular_rad_s, estimate.max_joint_rate_rad_s] + [estimate.approach_speed_m_s] * len(rates or {})
    names = ["joint_deviation_deg", "roll_pitch_deg", "base_speed_m_s", "base_angular_speed_rad_s",
             "joint_rate_rad_s"] + [f"{name}_approach_speed_m_s" for name in (rates or {})]
    out = {name: [float(w), float(bd)] for name, w, bd in zip(names, worst[:len(names)], bounds)}
    # what the bound depends on: every sampled quantity for "corners" (μ is linear in ζ); for "energy" (μ drops
    # out, δ depends on q alone with linear damping) the configurations and the approach speeds, which were
    # bounded from the sampled velocities but are checked here directly
    relevant = names if estimate.method == "corners" else [n for n in names if n not in
                                                           ("base_speed_m_s", "base_angular_speed_rad_s",
                                                            "joint_rate_rad_s")]
    return {"ok": bool(all(out[n][0] <= out[n][1] for n in relevant)), "checked": relevant, **out}


def _random_unit(rng) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)

"""Allocation of a generalized force to thrusters and joint servos, saturation, and thruster lag."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvms.actuators.thrusters import (
    actuator_bounds,
    actuator_limits,
    actuator_matrix,
    actuator_matrix_kernel,
    thruster_wrenches,
)
from uvms.errors import ConfigError
from uvms.linalg import cholesky_lower, cholesky_solve, matvec, matvec_transposed
from uvms.model.vehicle import VehicleModel
from uvms.spatial import jit


@jit
def allocate_kernel(B, tau, w_inv, bounds, scale):
    """u_req = W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹τ (by the Cholesky factor of BW⁻¹Bᵀ), then the limits (clip, or one common scale
    when ``scale``). Returns (u_req, u, B u, saturated, residual).

    ``bounds`` (2, n) holds each actuator's limit per direction, −bounds[1, k] ≤ u_k ≤ bounds[0, k] (a thruster's
    forward and reverse thrust; :func:`uvms.actuators.thrusters.actuator_bounds`). ``clip`` clips each actuator to
    the bound of the direction it is asked for; ``scale`` divides the whole command by its largest ratio of a
    request to the bound of its direction."""
    nv, n = B.shape
    G = np.empty((nv, nv))  # B W⁻¹ Bᵀ
    for i in range(nv):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += B[i, k] * w_inv[k] * B[j, k]
            G[i, j] = s
            G[j, i] = s
    u_req = matvec_transposed(B, cholesky_solve(cholesky_lower(G), tau))
    saturated = np.zeros(n, dtype=np.bool_)
    worst = 0.0
    for k in range(n):
        u_req[k] *= w_inv[k]
        ratio = u_req[k] / bounds[0, k] if u_req[k] >= 0.0 else -u_req[k] / bounds[1, k]
        saturated[k] = ratio > 1.0
        worst = max(worst, ratio)
    u = u_req.copy()
    if worst > 1.0:
        for k in range(n):
            if scale:
                u[k] = u_req[k] / worst
            else:
                u[k] = min(bounds[0, k], max(-bounds[1, k], u_req[k]))
    applied = matvec(B, u)
    achieved = matvec(B, u_req)
    res2 = 0.0
    tau2 = 0.0
    for i in range(nv):
        res2 += (achieved[i] - tau[i]) ** 2
        tau2 += tau[i] * tau[i]
    return u_req, u, applied, saturated, math.sqrt(res2) / max(math.sqrt(tau2), 1.0)


@dataclass(frozen=True)
class Allocation:
    """Result of one allocation: the command before and after saturation and the force actually applied."""

    u_requested: np.ndarray  # [f_1 … f_7, τ_1 … τ_8] before the limits [N, N m]
    u: np.ndarray  # after saturation
    tau_applied: np.ndarray  # B(q) u: the generalized force that reaches the plant
    saturated: np.ndarray  # bool per actuator: the request exceeded the limit
    residual: float  # ‖B u_requested − τ‖ / max(‖τ‖, 1): zero when B has full row rank

    @property
    def any_saturated(self) -> bool:
        return bool(self.saturated.any())


@dataclass(eq=False)
class ThrusterAllocator:
    """u = W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹τ, the weighted pseudo-inverse with W = diag(1/u_max²) (each actuator's effort relative
    to its limit; u_max the smaller of a thruster's forward and reverse limits), then saturation at the limits of
    the vehicle file, per direction (a thruster pushes harder forward than in reverse).

    ``saturation="clip"`` clips each actuator independently; ``"scale"`` scales the whole command by one factor
    so that it keeps its direction (the generalized force keeps its direction, only its size shrinks).

    ``limits`` (n,) is u_max; ``bounds`` (2, n) the limits per direction, as :func:`allocate_kernel` takes them.
    """

    model: VehicleModel
    saturation: str = "clip"

    def __post_init__(self):
        if self.saturation not in ("clip", "scale"):
            raise ConfigError("actuators.saturation", f"got {self.saturation!r}", "'clip' or 'scale'")
        self.limits = actuator_limits(self.model)
        self.bounds = actuator_bounds(self.model)
        self._w_inv = self.limits**2
        self._thrusters = thruster_wrenches(self.model)
        self._check_full_actuation()

    def _check_full_actuation(self) -> None:
        """The weighted pseudo-inverse needs B of full row rank: the thrusters must span all 6 base directions
        (the joint servos act on the joints). Checked at the neutral configuration."""
        B = actuator_matrix(self.model, self.model.neutral_configuration())
        n = len(self.model.description.thrusters)
        rank = int(np.linalg.matrix_rank(B[:6, :n])) if n else 0
        if rank < 6:
            raise ConfigError("thrusters", f"the {n} thrusters of vehicle {self.model.description.name!r} span "
                              f"{rank} of the 6 base directions, so the allocation u = W⁻¹Bᵀ(BW⁻¹Bᵀ)⁻¹τ is undefined",
                              "thrusters whose wrenches [d; r × d] span all 6 base directions")

    @property
    def kernel_parameters(self) -> tuple:
        """(thruster bodies, thruster wrenches, W⁻¹, bounds (2, n), scale) as the allocation kernels take them."""
        return (*self._thrusters, self._w_inv, self.bounds, self.saturation == "scale")

    def allocate(self, q, tau) -> Allocation:
        body, _, ints, _ = self.model.arrays
        B = actuator_matrix_kernel(body, ints, np.ascontiguousarray(q, dtype=float), *self._thrusters)
        u_req, u, applied, saturated, residual = allocate_kernel(
            B, np.ascontiguousarray(tau, dtype=float), self._w_inv, self.bounds, self.saturation == "scale")
        return Allocation(u_req, u, applied, saturated, float(residual))


@dataclass(eq=False)
class FirstOrderLag:
    """Thruster dynamics u̇ = (u_cmd − u)/T_k, discretized exactly for a zero-order-held command over dt."""

    time_constants_s: np.ndarray

    def __post_init__(self):
        self.time_constants_s = np.asarray(self.time_constants_s, dtype=float)
        self.state = None

    def reset(self, u0=None):
        self.state = None if u0 is None else np.asarray(u0, dtype=float).copy()

    def alpha(self, dt: float) -> np.ndarray:
        """The exact ZOH weights 1 − exp(−dt/T_k) (1 where T_k = 0: no lag)."""
        T = self.time_constants_s
        return np.where(T > 0.0, 1.0 - np.exp(-dt / np.where(T > 0.0, T, 1.0)), 1.0)

    def step(self, u_cmd, dt: float) -> np.ndarray:
        u_cmd = np.ascontiguousarray(u_cmd, dtype=float)
        if self.state is None:
            self.state = np.zeros_like(u_cmd)
        lag_step(self.state, u_cmd, self.alpha(dt))
        return self.state.copy()


@jit
def lag_step(state, u_cmd, alpha):
    """u ← u + α(u_cmd − u) in place: one period of :class:`FirstOrderLag`."""
    for k in range(state.shape[0]):
        state[k] += alpha[k] * (u_cmd[k] - state[k])

"""Image-based visual servoing law and a filtered numerical derivative (CONTROLLER.md §8, VEHICLE.md §4).

Sign convention (Corke style): the feature error is p̃ = p* − p, **desired minus actual**, and the gain λ is
positive: ν_c = λ E⁺ (p* − p), which is the paper's Eq. (22) (= −λ E⁺ (p − p*), Chaumette & Hutchinson). This is
the opposite of the controller's x̃ = x − x^d (CONTROLLER.md §3); do not mix the two.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numba as nb
import numpy as np

from uvms.errors import ConfigError
from uvms.vision.interaction import _as_depths, _as_features, _fill_interaction_for_mode, depth_mode_code

_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")


@_jit
def _adaptive_gain(error_inf, lambda0, lambda_inf, slope0):
    a = lambda0 - lambda_inf
    if a <= 0.0:
        return lambda_inf
    return a * math.exp(-slope0 * error_inf / a) + lambda_inf


@_jit
def _ibvs_twist(code, p, Z, p_star, Z_star, gain, adaptive, lambda0, lambda_inf, slope0, v_max, w_max):
    """ν_c = s λ E⁺ (p* − p) with one common scale s ≤ 1 for the caps (see IBVS.velocity)."""
    m = p.shape[0]
    E = np.empty((m, 6))
    _fill_interaction_for_mode(code, p, Z, p_star, Z_star, E)
    e = np.empty(m)
    e_inf = 0.0
    for i in range(m):
        e[i] = p_star[i] - p[i]
        e_inf = max(e_inf, abs(e[i]))
    lam = _adaptive_gain(e_inf, lambda0, lambda_inf, slope0) if adaptive else gain
    # minimum-norm least-squares solution = E⁺ e (SVD, LAPACK gelsd)
    nu = np.linalg.lstsq(E, e)[0]
    v2 = nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2
    w2 = nu[3] ** 2 + nu[4] ** 2 + nu[5] ** 2
    scale = lam
    speed = lam * math.sqrt(v2)
    if speed > v_max:
        scale = v_max / math.sqrt(v2)
    turn = scale * math.sqrt(w2)
    if turn > w_max:
        scale = w_max / math.sqrt(w2)
    out = np.empty(6)
    for k in range(6):
        out[k] = scale * nu[k]
    return out


def _check_positive(field: str, value: float | None, allow_none: bool) -> float:
    if value is None and allow_none:
        return math.inf
    if value is None or not (isinstance(value, numbers.Real) and value > 0.0 and not math.isnan(value)):
        allowed = "a positive number or None (no cap)" if allow_none else "a positive finite number"
        raise ConfigError(field, f"must be positive, got {value!r}", allowed)
    return float(value)


@dataclass(frozen=True)
class IBVS:
    """IBVS velocity law ν_c = λ E⁺ (p* − p), Eq. (22) of the paper with E of Eqs. (19)–(20) (CONTROLLER.md §8).

    Parameters
        gain: λ (1/s), positive (the error is desired − actual, module docstring).
        max_linear_m_s: cap on ‖v_c‖ (m/s), None for no cap.
        max_angular_rad_s: cap on ‖ω_c‖ (rad/s), None for no cap.
        depth: depth mode of E, one of ``"true"``, ``"desired"``, ``"mean"`` (see ``uvms.vision.interaction``).
        adaptive: ``(lambda0, lambda_inf, slope0)`` for ViSP's adaptive gain
            λ(x) = (λ0 − λ∞) exp(−λ′0 x / (λ0 − λ∞)) + λ∞ with x = ‖p* − p‖_∞ (ViSP ``vpAdaptiveGain``);
            λ(0) = λ0, λ(∞) = λ∞, dλ/dx(0) = −λ′0. When given, it replaces ``gain``. None: constant gain.

    The object holds configuration only; :meth:`velocity` is a pure function of its arguments.
    """

    gain: float = 0.3
    max_linear_m_s: float | None = 0.2
    max_angular_rad_s: float | None = 0.2
    depth: str = "true"
    adaptive: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        _check_positive("vision.gain", self.gain, allow_none=False)
        if math.isinf(self.gain):
            raise ConfigError("vision.gain", "must be finite", "a positive finite number")
        v_max = _check_positive("vision.max_linear_m_s", self.max_linear_m_s, allow_none=True)
        w_max = _check_positive("vision.max_angular_rad_s", self.max_angular_rad_s, allow_none=True)
        code = depth_mode_code(self.depth)
        if self.adaptive is None:
            adaptive = (0.0, 0.0, 0.0)
        else:
            try:
                lambda0, lambda_inf, slope0 = (float(a) for a in self.adaptive)
            except (TypeError, ValueError):
                raise ConfigError(
                    "vision.adaptive", f"must be three numbers, got {self.adaptive!r}",
                    "(lambda0, lambda_inf, slope0) or None",
                ) from None
            if not (0.0 < lambda_inf <= lambda0 < math.inf and 0.0 < slope0 < math.inf):
                raise ConfigError(
                    "vision.adaptive", f"invalid gains {self.adaptive!r}",
                    "0 < lambda_inf <= lambda0 and slope0 > 0 (1/s)",
                )
            adaptive = (lambda0, lambda_inf, slope0)
            object.__setattr__(self, "adaptive", adaptive)
        object.__setattr__(self, "_code", code)
        object.__setattr__(self, "_v_max", v_max)
        object.__setattr__(self, "_w_max", w_max)
        object.__setattr__(self, "_adaptive_args", adaptive)

    def gain_at(self, error_inf: float) -> float:
        """λ (1/s) used for a feature error of infinity norm ``error_inf`` (constant unless ``adaptive``)."""
        if self.adaptive is None:
            return float(self.gain)
        return float(_adaptive_gain(float(error_inf), *self._adaptive_args))

    def velocity(
        self, p: np.ndarray, p_star: np.ndarray, Z_m: np.ndarray, Z_star_m: np.ndarray
    ) -> np.ndarray:
        """Camera twist ν_c = (v_c, ω_c) (6,) in the camera frame, Eq. (22): ν_c = λ E⁺ (p* − p), then capped.

        ``p``, ``p_star``: current and desired features (2N,) or (N, 2); ``Z_m``, ``Z_star_m`` (N,) current and
        desired depths (m); E is chosen by the depth mode. E⁺ e is the minimum-norm least-squares solution
        (= pinv(E) e). Caps: **one common factor** s = min(1, v_max/‖v‖, ω_max/‖ω‖) scales the whole 6-vector,
        so the direction of the twist is kept and both ‖v_c‖ ≤ max_linear_m_s and ‖ω_c‖ ≤ max_angular_rad_s.
        """
        p_now = _as_features(p)
        p_goal = _as_features(p_star)
        n = p_now.shape[0] // 2
        if p_goal.shape[0] != 2 * n:
            raise ValueError(f"p and p_star differ in size: {2 * n} and {p_goal.shape[0]}")
        lambda0, lambda_inf, slope0 = self._adaptive_args
        return _ibvs_twist(
            self._code, p_now, _as_depths(Z_m, n), p_goal, _as_depths(Z_star_m, n), float(self.gain),
            self.adaptive is not None, lambda0, lambda_inf, slope0, self._v_max, self._w_max,
        )


class FilteredDerivative:
    """First-order low-pass filtered numerical derivative of a vector signal (for ẍ_c^des, CONTROLLER.md §8).

    Discretisation: the backward difference d_k = (x_k − x_{k−1}) / h_k, h_k = t_k − t_{k−1}, drives the filter
    τ ẏ = d − y, discretised **exactly** for a d held constant over the step (zero-order hold):
    y_k = a_k y_{k−1} + (1 − a_k) d_k with a_k = exp(−h_k / τ). This is exact for any, also varying, period.
    ``tau_s = 0`` gives the plain backward difference.

    After construction or :meth:`reset` the filter state is y = 0: the first :meth:`update` stores the sample
    and returns zeros, and the output then rises smoothly from zero (no kick at a mode switch; reset it there).
    An update at the same time as the previous one returns the current estimate unchanged; an earlier time
    raises ValueError.
    """

    def __init__(self, tau_s: float = 0.1):
        if not (isinstance(tau_s, numbers.Real) and 0.0 <= tau_s < math.inf):
            raise ConfigError("vision.derivative_tau_s", f"must be a non-negative time, got {tau_s!r}", ">= 0 s")
        self.tau_s = float(tau_s)
        self._t_s: float | None = None
        self._last: np.ndarray | None = None
        self._y: np.ndarray | None = None

    def __repr__(self) -> str:
        return f"FilteredDerivative(tau_s={self.tau_s!r})"

    def reset(self) -> None:
        """Forget the stored sample and set the estimate to zero."""
        self._t_s = None
        self._last = None
        self._y = None

    @property
    def value(self) -> np.ndarray | None:
        """The current derivative estimate (a copy), None before the first update."""
        return None if self._y is None else self._y.copy()

    def update(self, t_s: float, value: np.ndarray) -> np.ndarray:
        """Add the sample ``value`` taken at time ``t_s`` (s); return the filtered derivative (a new array)."""
        x = np.asarray(value, dtype=float)
        if self._t_s is None:
            self._t_s = float(t_s)
            self._last = x.copy()
            self._y = np.zeros_like(self._last)
            return self._y.copy()
        if x.shape != self._last.shape:
            raise ValueError(f"sample shape {x.shape} differs from the first sample's {self._last.shape}")
        h = float(t_s) - self._t_s
        if h < 0.0:
            raise ValueError(f"time went backwards: t = {t_s} s after t = {self._t_s} s; call reset() first")
        if h == 0.0:
            return self._y.copy()
        a = 1.0 - h / self.tau_s
        # y ← a y + (1 − a)(x − x_prev)/h, in place
        self._y *= a
        self._y += ((1.0 - a) / h) * (x - self._last)
        self._last[...] = x
        self._t_s = float(t_s)
        return self._y.copy()

"""Image-based visual servoing law and a filtered numerical derivative (docs/controller.md §8, docs/vehicle-model.md §4).

Sign convention (Corke style): the feature error is p̃ = p* − p, **desired minus actual**, and the gain λ is
positive: ν_c = λ E⁺ (p* − p), which is the paper's Eq. (22) (= −λ E⁺ (p − p*), Chaumette & Hutchinson).
This is the opposite of the controller's x̃ = x − x^d (docs/controller.md §3); do not mix the two.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError
from uvms.linalg import least_squares_qr as _least_squares_qr
from uvms.records import record
from uvms.spatial import jit
from uvms.vision.interaction import _as_depths, _as_features, _fill_interaction_for_mode, depth_mode_code


IBVSGains = record("IBVSGains", "depth_code gain adaptive lambda0 lambda_inf slope0 v_max w_max kappa", """IBVS of
eq. 22 as the kernels take it (:meth:`IBVS.gains`): the depth mode of E (:func:`~uvms.vision.interaction.
depth_mode_code`), the gain λ [1/s] or the adaptive gain (whether, λ_0, λ_∞, λ'_0), the caps on ‖v_c‖ [m/s] and
‖ω_c‖ [rad/s] (inf: none), and κ = k_I/λ of the integral action (0: none).""")


@jit
def _adaptive_gain(error_inf, lambda0, lambda_inf, slope0):
    a = lambda0 - lambda_inf
    if a <= 0.0:
        return lambda_inf
    return a * math.exp(-slope0 * error_inf / a) + lambda_inf




@jit
def _scale_twist(nu, error_inf, g):
    """In place: ν ← s λ ν with λ the (adaptive) gain of ``g`` (:data:`IBVSGains`) and one common s ≤ 1 for the
    caps."""
    lam = _adaptive_gain(error_inf, g.lambda0, g.lambda_inf, g.slope0) if g.adaptive else g.gain
    speed = math.sqrt(nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2)
    turn = math.sqrt(nu[3] ** 2 + nu[4] ** 2 + nu[5] ** 2)
    scale = lam
    if scale * speed > g.v_max:
        scale = g.v_max / speed
    if scale * turn > g.w_max:
        scale = g.w_max / turn
    for k in range(6):
        nu[k] *= scale
    return nu


@jit
def _ibvs_twist(g, p, Z, p_star, Z_star, nu):
    """ν_c = s λ E⁺ (p* − p) into ``nu`` (see IBVS.velocity), ``g`` the :data:`IBVSGains`. Returns (solved,
    ‖e‖_∞); solved is False when E is rank deficient, and the caller then solves with the SVD."""
    m = p.shape[0]
    E = np.empty((m, 6))
    _fill_interaction_for_mode(g.depth_code, p, Z, p_star, Z_star, E)
    e = np.empty(m)
    e_inf = 0.0
    for i in range(m):
        e[i] = p_star[i] - p[i]
        e_inf = max(e_inf, abs(e[i]))
    if not _least_squares_qr(E, e, nu):
        return False, e_inf
    _scale_twist(nu, e_inf, g)
    return True, e_inf


@jit
def _capped(nu, error_inf, g):
    """Whether :func:`_scale_twist` would cap ν (scale it by less than λ)."""
    lam = _adaptive_gain(error_inf, g.lambda0, g.lambda_inf, g.slope0) if g.adaptive else g.gain
    speed = math.sqrt(nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2)
    turn = math.sqrt(nu[3] ** 2 + nu[4] ** 2 + nu[5] ** 2)
    return lam * speed > g.v_max or lam * turn > g.w_max


@jit
def ibvs_integral_twist(g, p, Z, p_star, Z_star, integral, h, nu):
    """PI visual servoing: ν_c = λ E⁺ (e + κ s) with e = p* − p, s = ∫e dt and κ = k_I/λ (``g.kappa``), so that
    ν_c = λE⁺e + k_I E⁺s; then the caps of :func:`_scale_twist`.

    Conditional integration (anti-windup): s ← s + h e only in a period whose twist is not capped; a capped
    period keeps s and solves with it. ``integral`` (s) is updated in place. Returns (solved, ‖e‖_∞) like
    :func:`_ibvs_twist` (False: E is rank deficient, ``integral`` untouched)."""
    m = p.shape[0]
    E = np.empty((m, 6))
    _fill_interaction_for_mode(g.depth_code, p, Z, p_star, Z_star, E)
    E_copy = E.copy()
    e = np.empty(m)
    rhs = np.empty(m)
    e_inf = 0.0
    for i in range(m):
        e[i] = p_star[i] - p[i]
        e_inf = max(e_inf, abs(e[i]))
        rhs[i] = e[i] + g.kappa * (integral[i] + h * e[i])
    if not _least_squares_qr(E, rhs, nu):
        return False, e_inf
    if _capped(nu, e_inf, g):
        for i in range(m):
            rhs[i] = e[i] + g.kappa * integral[i]
        if not _least_squares_qr(E_copy, rhs, nu):
            return False, e_inf
    else:
        for i in range(m):
            integral[i] += h * e[i]
    _scale_twist(nu, e_inf, g)
    return True, e_inf


def _check_positive(field: str, value: float | None, allow_none: bool) -> float:
    if value is None and allow_none:
        return math.inf
    if value is None or not (isinstance(value, numbers.Real) and value > 0.0 and not math.isnan(value)):
        allowed = "a positive number or None (no cap)" if allow_none else "a positive finite number"
        raise ConfigError(field, f"must be positive, got {value!r}", allowed)
    return float(value)


@dataclass(frozen=True)
class IBVS:
    """IBVS law ν_c = λ E⁺ (p* − p), Eq. (22) of the paper with E of Eqs. (19)–(20) (docs/controller.md §8).

    Parameters
        gain: λ (1/s), positive (the error is desired − actual, module docstring).
        max_linear_m_s: cap on ‖v_c‖ (m/s), None for no cap.
        max_angular_rad_s: cap on ‖ω_c‖ (rad/s), None for no cap.
        depth: depth mode of E, ``"true"``, ``"desired"`` or ``"mean"`` (see ``uvms.vision.interaction``).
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
                    "vision.adaptive",
                    f"must be three numbers, got {self.adaptive!r}",
                    "(lambda0, lambda_inf, slope0) or None",
                ) from None
            if not (0.0 < lambda_inf <= lambda0 < math.inf and 0.0 < slope0 < math.inf):
                raise ConfigError(
                    "vision.adaptive",
                    f"invalid gains {self.adaptive!r}",
                    "0 < lambda_inf <= lambda0 and slope0 > 0 (1/s)",
                )
            adaptive = (lambda0, lambda_inf, slope0)
            object.__setattr__(self, "adaptive", adaptive)
        object.__setattr__(self, "_code", code)
        object.__setattr__(self, "_adaptive_args", adaptive)
        object.__setattr__(self, "_gains", IBVSGains(int(code), float(self.gain), self.adaptive is not None,
                                                     *(float(a) for a in adaptive), v_max, w_max, 0.0))

    def gains(self, integral_gain: float = 0.0) -> IBVSGains:
        """The law as the kernels take it, with the integral action of ``integral_gain`` k_I [1/s²] (κ = k_I/λ,
        λ_0 with ``adaptive``; 0: none)."""
        kappa = integral_gain / self.integral_ratio if integral_gain > 0.0 else 0.0
        return self._gains._replace(kappa=float(kappa))

    def gain_at(self, error_inf: float) -> float:
        """λ (1/s) used for a feature error of infinity norm ``error_inf`` (constant unless ``adaptive``)."""
        if self.adaptive is None:
            return float(self.gain)
        return float(_adaptive_gain(float(error_inf), *self._adaptive_args))

    def velocity(self, p: np.ndarray, p_star: np.ndarray, Z: np.ndarray, Z_star: np.ndarray) -> np.ndarray:
        """Camera twist ν_c = (v_c, ω_c) (6,) in the camera frame, Eq. (22): ν_c = λ E⁺ (p* − p), then capped.

        ``p``, ``p_star``: current and desired features (2N,) or (N, 2); ``Z``, ``Z_star`` (N,) current
        and desired depths (m); E is chosen by the depth mode. E⁺ e is the minimum-norm least-squares solution
        (= pinv(E) e): by Householder QR when E has full column rank, by the SVD (``np.linalg.pinv``)
        otherwise. Caps: **one common factor** s = min(1, v_max/‖v‖, ω_max/‖ω‖) scales the whole 6-vector,
        so the direction of the twist is kept and both ‖v_c‖ ≤ max_linear_m_s and ‖ω_c‖ ≤ max_angular_rad_s.
        """
        p_now = _as_features(p)
        p_goal = _as_features(p_star)
        n = p_now.shape[0] // 2
        if p_goal.shape[0] != 2 * n:
            raise ValueError(f"p and p_star differ in size: {2 * n} and {p_goal.shape[0]}")
        Z_now = _as_depths(Z, n)
        Z_goal = _as_depths(Z_star, n)
        nu = np.empty(6)
        solved, error_inf = _ibvs_twist(self._gains, p_now, Z_now, p_goal, Z_goal, nu)
        if not solved:
            # rank-deficient E (degenerate marker image): minimum-norm solution by the SVD
            E = np.empty((2 * n, 6))
            _fill_interaction_for_mode(self._code, p_now, Z_now, p_goal, Z_goal, E)
            nu = np.linalg.pinv(E) @ (p_goal - p_now)
            _scale_twist(nu, error_inf, self._gains)
        return nu

    def velocity_with_integral(self, p, p_star, Z, Z_star, integral: np.ndarray, h: float,
                               integral_gain: float) -> np.ndarray:
        """ν_c of :meth:`velocity` plus the integral action k_I E⁺ ∫(p* − p) dt (:func:`ibvs_integral_twist`,
        conditional integration while the twist is not capped); ``integral`` (2N, the running ∫(p* − p) dt) is
        updated in place with the step ``h`` [s]. ``integral_gain`` k_I [1/s²] is taken relative to ``gain``
        (with ``adaptive``: relative to λ_0)."""
        p_now = _as_features(p)
        p_goal = _as_features(p_star)
        n = p_now.shape[0] // 2
        Z_now, Z_goal = _as_depths(Z, n), _as_depths(Z_star, n)
        g = self.gains(integral_gain)
        nu = np.empty(6)
        solved, error_inf = ibvs_integral_twist(g, p_now, Z_now, p_goal, Z_goal, integral, float(h), nu)
        if not solved:  # rank-deficient E: the minimum-norm solution by the SVD, the integral held
            E = np.empty((2 * n, 6))
            _fill_interaction_for_mode(self._code, p_now, Z_now, p_goal, Z_goal, E)
            nu = np.linalg.pinv(E) @ (p_goal - p_now + g.kappa * integral)
            _scale_twist(nu, error_inf, g)
        return nu

    @property
    def integral_ratio(self) -> float:
        """λ of the integral action's κ = k_I/λ (λ_0 with ``adaptive``)."""
        return float(self.adaptive[0] if self.adaptive is not None else self.gain)


@jit
def low_pass_step(y, x, a):
    """y ← a y + (1 − a) x in place: one period of a first-order low-pass (a = exp(−h/T); 0: y = x)."""
    for k in range(y.shape[0]):
        y[k] = a * y[k] + (1.0 - a) * x[k]


@jit
def filtered_derivative_step(y, last, h, tau_s, x):
    """One update of :class:`FilteredDerivative` in place, for h > 0: y ← a y + (1 − a)(x − x_prev)/h with
    a = exp(−h/τ) (0 for τ = 0), then x_prev ← x."""
    a = math.exp(-h / tau_s) if tau_s > 0.0 else 0.0
    c = (1.0 - a) / h
    for k in range(y.shape[0]):
        y[k] = y[k] * a + c * (x[k] - last[k])
        last[k] = x[k]


class FilteredDerivative:
    """First-order low-pass filtered numerical derivative of a vector signal (for ẍ_c^des, docs/controller.md §8).

    Discretisation: the backward difference d_k = (x_k − x_{k−1}) / h_k, h_k = t_k − t_{k−1}, drives the
    filter τ ẏ = d − y, discretised **exactly** for a d held constant over the step (zero-order hold):
    y_k = a_k y_{k−1} + (1 − a_k) d_k with a_k = exp(−h_k / τ). This is exact for any, also varying, period.
    ``tau_s = 0`` gives the plain backward difference.

    After construction or :meth:`reset` the filter state is y = 0: the first :meth:`update` stores the sample
    and returns zeros; the output then rises smoothly from zero (no kick at a mode switch; reset it there).
    An update at the same time as the previous one returns the current estimate unchanged; an earlier time
    raises ValueError.
    """

    def __init__(self, tau_s: float = 0.1):
        if not (isinstance(tau_s, numbers.Real) and 0.0 <= tau_s < math.inf):
            raise ConfigError(
                "vision.derivative_tau_s", f"must be a non-negative time, got {tau_s!r}", ">= 0 s"
            )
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
    def state(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(time of the last sample, the last sample, the estimate), the arrays live (a compiled loop updates
        them in place and then sets :attr:`time_s`); None before the first update."""
        return None if self._t_s is None else (self._t_s, self._last, self._y)

    @property
    def time_s(self) -> float | None:
        return self._t_s

    @time_s.setter
    def time_s(self, t: float) -> None:
        self._t_s = float(t)

    @property
    def value(self) -> np.ndarray | None:
        """The current derivative estimate (a copy), None before the first update."""
        return None if self._y is None else self._y.copy()

    def update(self, t: float, value: np.ndarray) -> np.ndarray:
        """Add the sample ``value`` taken at time ``t`` (s); return the filtered derivative (new array)."""
        x = np.asarray(value, dtype=float)
        if self._t_s is None:
            self._t_s = float(t)
            self._last = x.copy()
            self._y = np.zeros_like(self._last)
            return self._y.copy()
        if x.shape != self._last.shape:
            raise ValueError(f"sample shape {x.shape} differs from the first sample's {self._last.shape}")
        h = float(t) - self._t_s
        if h < 0.0:
            raise ValueError(f"time went backwards: t = {t} s after t = {self._t_s} s; call reset() first")
        if h == 0.0:
            return self._y.copy()
        filtered_derivative_step(self._y, self._last, h, self.tau_s, np.ascontiguousarray(x))
        self._t_s = float(t)
        return self._y.copy()

"""A generalized-momentum observer of the external force τ_ext, on the controller's model (docs/controller.md §9).

No force sensor: the controller knows its model (M, C, D, g), the measured ζ and the generalized force it had
applied, so whatever else moved the generalized momentum p = Mζ is τ_ext — the drag of a current the model does
not know, every model error, contact. De Luca and Mattone (2003); Haddadin, De Luca and Albu-Schäffer (2017):

    r(t) = K_O (p(t) − p(0) − ∫₀ᵗ (τ + Cᵀζ − Dζ − g + r) ds),    p = Mζ,

which, with ṗ = τ + τ_ext + Cᵀζ − Dζ − g (from Ṁ = C + Cᵀ), is ṙ = K_O(τ_ext − r): a first-order filter of τ_ext
with the time constant 1/K_O, per DOF, decoupled, whatever the state (no M⁻¹, no acceleration).

**Discretization** (one update per control period h, from the period's samples). The momentum balance over the
period [t_{k−1}, t_k] gives its mean external force exactly up to the quadrature of β = Cᵀζ − Dζ − g, taken by the
trapezoid (τ is held over the period, so its integral is exact):

    w_k = (p_k − p_{k−1})/h − τ_{k−1} − (β_{k−1} + β_k)/2,

and the filter ṙ = K_O(w − r) is integrated exactly for w held over the period:

    r_k = a r_{k−1} + (1 − a) w_k,    a = exp(−K_O h).

This is the sum form above with ∫r over a period taken exactly rather than held (Euler would use 1 − K_O h for a,
unstable for K_O h > 2): a constant τ_ext is approached as e^{−K_O t}, at any K_O. τ_{k−1} is the force the
controller had *allocated* in the last period (after saturation: B(q)u, which the plant receives when there is no
thruster lag), given by :meth:`DisturbanceObserver.actuated`; with ``applied_force="delivered"`` it is that force
through the actuators' lag model instead (the same without a lag).

**Compensation.** The controller may subtract τ_c from its torque, where τ_c follows r through a low-pass of time
constant T_c (T_c = 0: τ_c = r), and stops following it once *frozen*: :meth:`DisturbanceObserver.freeze` (a
mission's phase, e.g. insertion), or on its own when ‖r − τ_c‖ exceeds ``freeze_threshold`` (a contact's step,
the collision detection of Haddadin et al.: the estimate's fast part leaves the slow compensation). While frozen, r
goes on estimating, so the acceleration prior keeps the contact force, and τ_c holds the drag that was compensated
when contact began: the compliance of the task answers the contact force, not the current.

Both loops step the observer through :func:`observer_step` (the engine's compiled chunk too), so they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvms.errors import ConfigError
from uvms.records import record
from uvms.spatial import inlined, jit

# rows of the observer state (5, nv) and entries of its flags
ESTIMATE, COMPENSATION, MOMENTUM, BIAS, APPLIED = range(5)
HAS_PREVIOUS, FROZEN = range(2)
APPLIED_FORCES = ("allocated", "delivered")

ObserverParams = record("ObserverParams", "a h b threshold compensate in_prior delivered", """The observer as the
kernels take it: a = exp(−K_O h), the control period h [s], b = exp(−h/T_c) of the compensation's low-pass (0:
none), the freeze threshold [N, N m] (inf: none), whether τ_c is subtracted from the torque, whether τ̂_ext
enters the acceleration prior, and whether the momentum balance takes the force delivered through the
actuators' lag (else the allocated one). No observer: h = 0 (:data:`NO_OBSERVER`); the kernels test it at run
time, so a controller compiles one loop with an observer or without.""")

NO_OBSERVER = ObserverParams(0.0, 0.0, 0.0, math.inf, False, False, False)


@inlined
def observing(params):
    """Whether ``params`` is an observer's (not :data:`NO_OBSERVER`)."""
    return params.h != 0.0


@jit
def observer_step(params, state, flags, p, beta, new_state, new_flags):
    """One update of the observer from this period's momentum p = Mζ and bias β = Cᵀζ − Dζ − g, written into
    ``new_state``, ``new_flags`` (``state`` and ``flags`` are left as they are: a caller commits the new ones once
    its period is committed). The applied force row is carried over (:meth:`DisturbanceObserver.actuated`).

    The first update only stores p and β (no period to balance yet): r and τ_c keep their initial values.
    """
    nv = p.shape[0]
    a, h, b, threshold = params.a, params.h, params.b, params.threshold
    for j in range(5):
        for i in range(nv):
            new_state[j, i] = state[j, i]
    new_flags[HAS_PREVIOUS] = 1.0
    new_flags[FROZEN] = flags[FROZEN]
    if flags[HAS_PREVIOUS] != 0.0:
        for i in range(nv):
            w = (p[i] - state[MOMENTUM, i]) / h - state[APPLIED, i] - 0.5 * (state[BIAS, i] + beta[i])
            new_state[ESTIMATE, i] = a * state[ESTIMATE, i] + (1.0 - a) * w
        if new_flags[FROZEN] == 0.0 and math.isfinite(threshold):  # a step of the estimate away from τ_c: contact
            d = 0.0
            for i in range(nv):
                d += (new_state[ESTIMATE, i] - state[COMPENSATION, i]) ** 2
            if math.sqrt(d) > threshold:
                new_flags[FROZEN] = 1.0
        if new_flags[FROZEN] == 0.0:
            for i in range(nv):
                new_state[COMPENSATION, i] = b * state[COMPENSATION, i] + (1.0 - b) * new_state[ESTIMATE, i]
    for i in range(nv):
        new_state[MOMENTUM, i] = p[i]
        new_state[BIAS, i] = beta[i]


@dataclass(eq=False)
class DisturbanceObserver:
    """The momentum observer of τ_ext (module docstring) and how the controller uses its estimate.

    ``gain_per_s`` is K_O (the estimate's time constant is 1/K_O); ``period_s`` the control period h between
    updates. ``compensate``: subtract τ_c from the controller's torque; ``compensation_time_constant_s`` (T_c) the
    low-pass from the estimate r to τ_c; ``freeze_threshold`` [N, N m: the norm of the generalized force] the jump
    ‖r − τ_c‖ at which τ_c freezes by itself (``inf``: only :meth:`freeze` freezes it). ``in_prior``: Algorithm 1's
    acceleration prior takes τ̂_ext = r (the paper's "only works if τ_ext is known").

    State (live arrays, the compiled loop updates them in place): :attr:`state` (5, nv) = [r, τ_c, p_{k−1},
    β_{k−1}, τ_{k−1}] and :attr:`flags` = [has a previous sample, frozen].
    """

    nv: int
    gain_per_s: float = 5.0
    period_s: float = 0.01
    compensate: bool = True
    compensation_time_constant_s: float = 0.0
    freeze_threshold: float = math.inf
    in_prior: bool = True
    applied_force: str = "allocated"  # the τ of the momentum balance: "allocated" B(q)u_sat, or "delivered" (lagged)
    initial_estimate: np.ndarray | None = None  # r(0) (default 0)
    state: np.ndarray = field(init=False, repr=False)
    flags: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        for name in ("gain_per_s", "period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"observer.{name}", f"got {value!r}", "a positive finite number")
        if not (math.isfinite(self.compensation_time_constant_s) and self.compensation_time_constant_s >= 0.0):
            raise ConfigError("observer.compensation_time_constant_s", f"got {self.compensation_time_constant_s!r}",
                              "a time >= 0 s (0: the compensation follows the estimate)")
        if not self.freeze_threshold > 0.0:
            raise ConfigError("observer.freeze_threshold", f"got {self.freeze_threshold!r}", "a norm > 0, or inf")
        if self.applied_force not in APPLIED_FORCES:
            raise ConfigError("observer.applied_force", f"got {self.applied_force!r}", "'allocated' or 'delivered'")
        self.state = np.zeros((5, self.nv))
        self.flags = np.zeros(2)
        self._new_state = np.zeros((5, self.nv))
        self._new_flags = np.zeros(2)
        self.reset()

    @property
    def parameters(self) -> ObserverParams:
        """The :data:`ObserverParams` of the kernels."""
        T_c = self.compensation_time_constant_s
        b = math.exp(-self.period_s / T_c) if T_c > 0.0 else 0.0
        return ObserverParams(math.exp(-self.gain_per_s * self.period_s), float(self.period_s), b,
                              float(self.freeze_threshold), bool(self.compensate), bool(self.in_prior),
                              self.applied_force == "delivered")

    def reset(self) -> None:
        """Back to r = r(0), τ_c = r(0), nothing stored, not frozen."""
        self.state[:] = 0.0
        if self.initial_estimate is not None:
            r0 = np.asarray(self.initial_estimate, dtype=float)
            if r0.shape != (self.nv,):
                raise ConfigError("observer.initial_estimate", f"has shape {r0.shape}", f"({self.nv},)")
            self.state[ESTIMATE] = r0
            self.state[COMPENSATION] = r0
        self.flags[:] = 0.0
        self._params = self.parameters

    def update(self, p, beta) -> None:
        """One control period: this period's p = Mζ and β = Cᵀζ − Dζ − g of the controller's model."""
        observer_step(self._params, self.state, self.flags, np.ascontiguousarray(p, dtype=float),
                      np.ascontiguousarray(beta, dtype=float), self._new_state, self._new_flags)
        self.state[:] = self._new_state
        self.flags[:] = self._new_flags

    def actuated(self, tau_applied) -> None:
        """The generalized force allocated in this period (held over it): the next update's τ_{k−1}."""
        self.state[APPLIED] = tau_applied

    @property
    def estimate(self) -> np.ndarray:
        """r = τ̂_ext (a copy)."""
        return self.state[ESTIMATE].copy()

    @property
    def compensation(self) -> np.ndarray:
        """τ_c, what the torque law subtracts when ``compensate`` (a copy; zeros otherwise)."""
        return self.state[COMPENSATION].copy() if self.compensate else np.zeros(self.nv)

    @property
    def prior_force(self) -> np.ndarray | None:
        """The τ_ext that the acceleration prior assumes (r when ``in_prior``, else None: free movement)."""
        return self.state[ESTIMATE].copy() if self.in_prior else None

    @property
    def frozen(self) -> bool:
        return bool(self.flags[FROZEN])

    def freeze(self, frozen: bool = True) -> None:
        """Hold τ_c where it is (``frozen=False`` lets it follow the estimate again, from where it is)."""
        self.flags[FROZEN] = 1.0 if frozen else 0.0

    def release(self) -> None:
        """Let τ_c follow the estimate again."""
        self.freeze(False)


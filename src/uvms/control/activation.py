"""Activation policies of set-based tasks: when must a set task enter the hierarchy (docs/controller.md §6)?

A set task σ with safe set [σ_min, σ_max] is activated when its absence would let σ leave the extended tangent
cone (eq. 18). At torque level the paper tests the **acceleration prior** σ̈_pri of the hierarchy without the
task (Algorithm 1). Three policies:

* :class:`PaperPolicy` — Algorithm 1 exactly as printed (the exact σ̇ = 0 test included); memoryless.
* :class:`RobustPolicy` — the fixes of §7: a look-ahead σ̇ + t_h σ̈_pri in place of the exact σ̇ = 0 test, a
  hysteresis band (an active task is regulated to σ_min + Δ_h and released only once σ ≥ σ_min + Δ_h/2 with an
  inward-pointing prior), and a minimum dwell time between switches.
* :class:`SmoothPolicy` — :class:`RobustPolicy` plus blending of the torque over ``blend_time_s`` at each switch.

Every policy answers one question, :meth:`may_be_inactive`, for a task in a candidate mode; the controller picks
the first mode (in priority order) in which every inactive set task may stay inactive (Moe et al. 2016), and
skips the modes that leave out a task which :func:`must_stay_active` (their test fails whatever their torque).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uvms.errors import ConfigError
from uvms.spatial import jit

PAPER, ROBUST = 0, 1  # policy families of :func:`may_be_inactive`


@jit
def may_be_inactive(family, look_ahead_s, velocity_tolerance_m_s, hysteresis, min_dwell_s,
                    sigma, sd, sdd, active, time_since_switch_s, lower, upper):
    """The activation test of a set task (True: it may stay, or become, inactive), for the policy ``family``:

    * PAPER — Algorithm 1 as printed: inside the set; or on/over a boundary moving inward; or on/over it at rest
      (σ̇ = 0 exactly) with the acceleration prior σ̈_pri pointing inward;
    * ROBUST — look-ahead σ̇ + t_h σ̈_pri instead of the σ̇ = 0 test, release only after ``min_dwell_s`` and beyond
      half the hysteresis band with an inward prediction (docs/controller.md §6).
    """
    if family == PAPER:
        if lower < sigma < upper:
            return True
        if sigma <= lower and (sd > 0.0 or (sd == 0.0 and sdd >= 0.0)):
            return True
        return sigma >= upper and (sd < 0.0 or (sd == 0.0 and sdd <= 0.0))
    predicted = sd + look_ahead_s * sdd
    if active:
        if time_since_switch_s < min_dwell_s:
            return False
        released_low = sigma >= lower + 0.5 * hysteresis and predicted >= 0.0
        released_high = sigma <= upper - 0.5 * hysteresis and predicted <= 0.0
        if math.isinf(upper):
            return released_low
        if math.isinf(lower):
            return released_high
        return released_low and released_high
    if sigma <= lower:
        return predicted > velocity_tolerance_m_s
    if sigma >= upper:
        return predicted < -velocity_tolerance_m_s
    return True


@jit
def must_stay_active(family, hysteresis, min_dwell_s, sigma, active, time_since_switch_s, lower, upper):
    """Whether :func:`may_be_inactive` is False whatever σ̇ and σ̈: a task of the ROBUST family that is active
    within its dwell time, or short of half the hysteresis band inside its set, cannot be released, so a mode
    without it fails the test whatever its torque (and its hierarchy need not be computed)."""
    if family == PAPER or not active:
        return False
    if time_since_switch_s < min_dwell_s:
        return True
    inside_low = sigma >= lower + 0.5 * hysteresis
    inside_high = sigma <= upper - 0.5 * hysteresis
    if math.isinf(upper):
        return not inside_low
    if math.isinf(lower):
        return not inside_high
    return not (inside_low and inside_high)


@dataclass(frozen=True)
class SetTaskState:
    """What a policy knows of a set task at one instant."""

    sigma: float  # σ
    sigma_dot: float  # σ̇ (actual)
    sigma_ddot_prior: float  # σ̈_pri: acceleration of σ under the candidate mode's torque
    active: bool  # is the task active now (before this decision)?
    time_since_switch_s: float  # time since the task last changed state


class _Policy:
    """What every policy shares: the activation test of :func:`may_be_inactive` with the policy's ``parameters``."""

    def may_be_inactive(self, s: SetTaskState, lower: float, upper: float) -> bool:
        return bool(may_be_inactive(*self.parameters, s.sigma, s.sigma_dot, s.sigma_ddot_prior, s.active,
                                    s.time_since_switch_s, lower, upper))


@dataclass(frozen=True)
class PaperPolicy(_Policy):
    """Algorithm 1 of the paper; returns True when the task may stay inactive (the paper's inverted name)."""

    name: str = "paper"
    blend_time_s: float = 0.0

    def setpoint(self, lower: float, upper: float, sigma: float) -> float:
        """x^d of the active task: the violated boundary (docs/controller.md §6)."""
        return lower if sigma <= 0.5 * (lower + upper) or math.isinf(upper) else upper

    @property
    def parameters(self) -> tuple:
        """(family, look-ahead, velocity tolerance, hysteresis, dwell) for :func:`may_be_inactive`."""
        return (PAPER, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class RobustPolicy(_Policy):
    """Algorithm 1 with the fixes of docs/controller.md §6 and §13 (item 6).

    * Activation (inactive task): outside or on the lower boundary and the look-ahead velocity
      σ̇ + t_h σ̈_pri is below ``velocity_tolerance_m_s`` (heading out, or not clearly heading back).
    * Release (active task): only after ``min_dwell_s``, once σ ≥ σ_min + Δ_h/2, and with the prior of the mode
      without the task pointing inward (σ̇ + t_h σ̈_pri ≥ 0). The active task is regulated to σ_min + Δ_h.
    The upper bound is handled symmetrically.
    """

    name: str = "robust"
    look_ahead_s: float = 0.5
    velocity_tolerance_m_s: float = 1e-3
    hysteresis: float = 0.05
    min_dwell_s: float = 0.5
    blend_time_s: float = 0.0

    def __post_init__(self):
        for field_name in ("look_ahead_s", "velocity_tolerance_m_s", "hysteresis", "min_dwell_s", "blend_time_s"):
            if getattr(self, field_name) < 0.0:
                raise ConfigError(f"controller.{field_name}", f"got {getattr(self, field_name)}", "a value >= 0")

    def setpoint(self, lower: float, upper: float, sigma: float) -> float:
        if math.isinf(upper) or sigma <= 0.5 * (lower + upper):
            return lower + self.hysteresis
        return upper - self.hysteresis

    @property
    def parameters(self) -> tuple:
        return (ROBUST, self.look_ahead_s, self.velocity_tolerance_m_s, self.hysteresis, self.min_dwell_s)


@dataclass(frozen=True)
class SmoothPolicy(RobustPolicy):
    """The robust policy with the torque blended over ``blend_time_s`` at each switch (the paper's future work):
    τ = (1 − α)τ_old + ατ_new, α a smoothstep from 0 to 1. Strict priority holds only at α ∈ {0, 1}."""

    name: str = "smooth"
    blend_time_s: float = 0.5


POLICIES = {"paper": PaperPolicy, "robust": RobustPolicy, "smooth": SmoothPolicy}


def make_policy(name: str, **parameters):
    """A policy by name with its parameters (unknown parameters are a ConfigError)."""
    if name not in POLICIES:
        raise ConfigError("controller.activation", f"got {name!r}", f"one of {sorted(POLICIES)}")
    cls = POLICIES[name]
    allowed = set(cls.__dataclass_fields__) - {"name"}
    unknown = set(parameters) - allowed
    if unknown:
        raise ConfigError(f"controller.{sorted(unknown)[0]}", f"not a parameter of the {name!r} policy",
                          f"one of {sorted(allowed)}")
    return cls(**parameters)


def smoothstep(x: float) -> float:
    """3x² − 2x³ on [0, 1]: the blending weight α."""
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)

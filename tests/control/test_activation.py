"""Activation policies of set-based tasks (docs/controller.md §6, the paper's Algorithm 1 and its fixes).

Every branch of Algorithm 1 is exercised on constructed :class:`SetTaskState` values; ``may_be_inactive`` returns
True when the task may stay out of the hierarchy (the paper's inverted name, docs/controller.md §13 item 6). The robust policy replaces the
exact σ̇ = 0 test by the look-ahead σ̇ + t_h σ̈_pri, adds a hysteresis band and a minimum dwell time; the smooth
policy is the robust one with a torque blend.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms.control.activation import (
    PAPER,
    POLICIES,
    PaperPolicy,
    RobustPolicy,
    SetTaskState,
    SmoothPolicy,
    make_policy,
    may_be_inactive,
    must_stay_active,
    smoothstep,
)
from uvms.errors import ConfigError

LOWER, UPPER = 1.0, 3.0  # a safe set with a finite upper bound, for the σ_max branches
INF = math.inf
LONG_AGO = 1e9  # time since the last switch: any dwell time has elapsed


def state(sigma, sigma_dot, sigma_ddot_prior=0.0, active=False, since=LONG_AGO) -> SetTaskState:
    return SetTaskState(sigma=sigma, sigma_dot=sigma_dot, sigma_ddot_prior=sigma_ddot_prior, active=active,
                        time_since_switch_s=since)


ALL_POLICIES = [PaperPolicy(), RobustPolicy(), SmoothPolicy()]


# ------------------------------------------------------------------------------------------------------------
# Algorithm 1 exactly as printed: the paper policy
# ------------------------------------------------------------------------------------------------------------
# (σ, σ̇, σ̈_pri, expected may_be_inactive, Algorithm 1 line that decides)
PAPER_LOWER_CASES = [
    (2.0, -5.0, -5.0, True, "line 1: inside the set, heading out fast"),
    (2.0, 0.0, -1.0, True, "line 1: inside the set"),
    (LOWER, 0.1, -3.0, True, "line 3: on σ_min, σ̇ > 0"),
    (0.5, 0.1, -3.0, True, "line 3: below σ_min, σ̇ > 0 (σ̈_pri ignored)"),
    (0.5, -0.1, 3.0, False, "line 11: below σ_min, σ̇ < 0 (σ̈_pri ignored)"),
    (LOWER, -1e-12, 0.0, False, "line 11: on σ_min, σ̇ < 0"),
    (0.5, 0.0, 0.0, True, "line 7: σ̇ == 0 exactly, σ̈_pri == 0"),
    (0.5, 0.0, 2.0, True, "line 7: σ̇ == 0 exactly, σ̈_pri > 0"),
    (0.5, 0.0, -2.0, False, "line 11: σ̇ == 0 exactly, σ̈_pri < 0"),
    (0.5, -0.0, -1e-300, False, "line 11: σ̇ == −0, σ̈_pri < 0"),
]


@pytest.mark.parametrize("sigma, sd, sdd, expected, why", PAPER_LOWER_CASES, ids=[c[4] for c in PAPER_LOWER_CASES])
def test_paper_policy_lower_bound_branches(sigma, sd, sdd, expected, why):
    policy = PaperPolicy()
    for upper in (INF, UPPER):  # the σ_max branches must not interfere with the lower ones
        for active in (False, True):  # Algorithm 1 is memoryless
            got = policy.may_be_inactive(state(sigma, sd, sdd, active=active, since=0.0), LOWER, upper)
            assert got is expected, f"{why}: σ = {sigma}, σ̇ = {sd}, σ̈_pri = {sdd}, upper = {upper}, active = {active}"


PAPER_UPPER_CASES = [
    (UPPER, -0.1, 3.0, True, "line 5: on σ_max, σ̇ < 0"),
    (3.5, -0.1, 3.0, True, "line 5: above σ_max, σ̇ < 0 (σ̈_pri ignored)"),
    (3.5, 0.1, -3.0, False, "line 11: above σ_max, σ̇ > 0 (σ̈_pri ignored)"),
    (UPPER, 1e-12, 0.0, False, "line 11: on σ_max, σ̇ > 0"),
    (3.5, 0.0, 0.0, True, "line 9: σ̇ == 0 exactly, σ̈_pri == 0"),
    (3.5, 0.0, -2.0, True, "line 9: σ̇ == 0 exactly, σ̈_pri < 0"),
    (3.5, 0.0, 2.0, False, "line 11: σ̇ == 0 exactly, σ̈_pri > 0"),
]


@pytest.mark.parametrize("sigma, sd, sdd, expected, why", PAPER_UPPER_CASES, ids=[c[4] for c in PAPER_UPPER_CASES])
def test_paper_policy_upper_bound_branches(sigma, sd, sdd, expected, why):
    policy = PaperPolicy()
    for lower in (-INF, LOWER):
        got = policy.may_be_inactive(state(sigma, sd, sdd), lower, UPPER)
        assert got is expected, f"{why}: σ = {sigma}, σ̇ = {sd}, σ̈_pri = {sdd}, lower = {lower}"


def test_paper_policy_upper_branches_mirror_the_lower_ones():
    """Algorithm 1 is symmetric: the decision at (σ, σ̇, σ̈) below σ_min equals that at the mirrored state above
    σ_max (σ ↦ σ_min + σ_max − σ, σ̇ ↦ −σ̇, σ̈ ↦ −σ̈)."""
    policy = PaperPolicy()
    rng = np.random.default_rng(3)
    values = [-1.0, -1e-9, 0.0, 1e-9, 1.0]
    for _ in range(200):
        sigma = float(rng.uniform(0.0, LOWER))
        sd, sdd = float(rng.choice(values)), float(rng.choice(values))
        low = policy.may_be_inactive(state(sigma, sd, sdd), LOWER, UPPER)
        high = policy.may_be_inactive(state(LOWER + UPPER - sigma, -sd, -sdd), LOWER, UPPER)
        assert low is high, f"σ = {sigma}, σ̇ = {sd}, σ̈ = {sdd}: lower → {low}, mirrored upper → {high}"


def test_paper_policy_uses_the_exact_zero_velocity_test():
    """Defect (i) of Alg. 1 (§7): a σ̇ one ulp away from 0 ignores σ̈_pri entirely."""
    policy = PaperPolicy()
    assert policy.may_be_inactive(state(0.5, 0.0, -1.0), LOWER, INF) is False
    assert policy.may_be_inactive(state(0.5, 5e-324, -1.0), LOWER, INF) is True
    assert policy.may_be_inactive(state(0.5, -5e-324, +1.0), LOWER, INF) is False


def test_paper_setpoint_is_the_violated_boundary():
    policy = PaperPolicy()
    assert policy.setpoint(LOWER, INF, 0.5) == LOWER
    assert policy.setpoint(LOWER, UPPER, 0.5) == LOWER
    assert policy.setpoint(LOWER, UPPER, 3.5) == UPPER


# ------------------------------------------------------------------------------------------------------------
# every policy: nothing is activated while σ is inside the set
# ------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("policy", ALL_POLICIES, ids=lambda p: p.name)
def test_no_activation_inside_the_set(policy):
    rng = np.random.default_rng(11)
    for lower, upper in ((LOWER, INF), (LOWER, UPPER), (-INF, UPPER)):
        lo = lower if math.isfinite(lower) else UPPER - 10.0
        hi = upper if math.isfinite(upper) else LOWER + 10.0
        for _ in range(300):
            sigma = float(rng.uniform(lo, hi))
            if not lower < sigma < upper:
                continue
            sd, sdd = (float(x) for x in rng.normal(0.0, 10.0, 2))
            s = state(sigma, sd, sdd, active=False, since=float(rng.uniform(0.0, 2.0)))
            assert policy.may_be_inactive(s, lower, upper), (
                f"{policy.name}: activated inside [{lower}, {upper}] at σ = {sigma}, σ̇ = {sd}, σ̈_pri = {sdd}")
        for sd, sdd in ((-1e6, -1e6), (0.0, -1e6), (1e6, 1e6)):  # even heading out very fast
            mid = 0.5 * (lo + hi)
            assert policy.may_be_inactive(state(mid, sd, sdd), lower, upper)


@pytest.mark.parametrize("policy", ALL_POLICIES, ids=lambda p: p.name)
def test_every_policy_activates_when_heading_out_below_the_lower_bound(policy):
    """σ < σ_min, σ̇ < 0 and σ̈_pri < 0: the task is needed, whatever the policy."""
    for upper in (INF, UPPER):
        assert policy.may_be_inactive(state(0.5, -0.2, -1.0), LOWER, upper) is False
    assert policy.may_be_inactive(state(3.5, 0.2, 1.0), LOWER, UPPER) is False


# ------------------------------------------------------------------------------------------------------------
# the robust policy
# ------------------------------------------------------------------------------------------------------------
def test_robust_look_ahead_replaces_the_exact_zero_velocity_test():
    """σ̇ = 1e-12 (not exactly 0) with an outward prior: Alg. 1 stays inactive (line 3), the look-ahead
    σ̇ + t_h σ̈_pri < 0 activates."""
    s = state(0.5, 1e-12, -1.0)
    assert PaperPolicy().may_be_inactive(s, LOWER, INF) is True
    assert RobustPolicy().may_be_inactive(s, LOWER, INF) is False
    # the upper bound, mirrored
    s_up = state(3.5, -1e-12, 1.0)
    assert PaperPolicy().may_be_inactive(s_up, LOWER, UPPER) is True
    assert RobustPolicy().may_be_inactive(s_up, LOWER, UPPER) is False


def test_robust_activation_threshold_is_the_look_ahead_velocity():
    """Inactive below σ_min: stay inactive iff σ̇ + t_h σ̈_pri > velocity_tolerance."""
    p = RobustPolicy(look_ahead_s=0.5, velocity_tolerance_m_s=1e-3)
    # σ̇ > 0 but decelerating hard: the look-ahead predicts it turns outward → activate (Alg. 1 would not)
    assert p.may_be_inactive(state(0.5, 0.1, -1.0), LOWER, INF) is False
    assert PaperPolicy().may_be_inactive(state(0.5, 0.1, -1.0), LOWER, INF) is True
    # σ̇ < 0 but accelerating back strongly: stays inactive (Alg. 1 activates)
    assert p.may_be_inactive(state(0.5, -0.1, 1.0), LOWER, INF) is True
    assert PaperPolicy().may_be_inactive(state(0.5, -0.1, 1.0), LOWER, INF) is False
    # around the tolerance: predicted = 0.1 + 0.5 σ̈
    assert p.may_be_inactive(state(0.5, 0.1, -0.198), LOWER, INF) is True  # predicted = 1e-3 + 1e-3
    assert p.may_be_inactive(state(0.5, 0.1, -0.2), LOWER, INF) is False  # predicted = 0 < tolerance
    # at rest with no prior: not clearly heading back → activate
    assert p.may_be_inactive(state(0.5, 0.0, 0.0), LOWER, INF) is False
    # the look-ahead time matters
    assert RobustPolicy(look_ahead_s=0.0).may_be_inactive(state(0.5, 0.1, -1.0), LOWER, INF) is True


def test_robust_hysteresis_releases_only_above_half_the_band_with_an_inward_prior():
    dh = 0.2
    p = RobustPolicy(hysteresis=dh, min_dwell_s=0.0)
    release = LOWER + 0.5 * dh
    inward, outward = (0.05, 0.0), (-0.05, -0.1)
    # below σ_min + Δ_h/2: never released, however strongly the prior points inward
    for sigma in (LOWER - 0.1, LOWER, LOWER + 0.25 * dh, release - 1e-9):
        for sd, sdd in (inward, (1.0, 1.0), outward):
            assert p.may_be_inactive(state(sigma, sd, sdd, active=True), LOWER, INF) is False, sigma
    # the very same states are not activated when the task is inactive and inside the set
    assert p.may_be_inactive(state(LOWER + 0.25 * dh, *outward, active=False), LOWER, INF) is True
    # above it: released only with an inward look-ahead σ̇ + t_h σ̈_pri ≥ 0
    for sigma in (release + 1e-9, LOWER + dh, LOWER + 5 * dh):
        assert p.may_be_inactive(state(sigma, *inward, active=True), LOWER, INF) is True, sigma
        assert p.may_be_inactive(state(sigma, *outward, active=True), LOWER, INF) is False, sigma
        assert p.may_be_inactive(state(sigma, 0.1, -0.3, active=True), LOWER, INF) is False  # 0.1 − 0.15 < 0
        assert p.may_be_inactive(state(sigma, 0.0, 0.0, active=True), LOWER, INF) is True  # predicted = 0
    # the active task is regulated to σ_min + Δ_h, inside the release region
    assert p.setpoint(LOWER, INF, 0.7) == pytest.approx(LOWER + dh)
    assert p.setpoint(LOWER, UPPER, 0.7) == pytest.approx(LOWER + dh)
    assert p.setpoint(LOWER, UPPER, 3.3) == pytest.approx(UPPER - dh)
    assert p.setpoint(LOWER, INF, 0.7) >= release


def test_robust_hysteresis_upper_bound_is_symmetric():
    dh = 0.2
    p = RobustPolicy(hysteresis=dh, min_dwell_s=0.0)
    release = UPPER - 0.5 * dh
    for sigma in (UPPER + 0.1, UPPER, release + 1e-9):
        assert p.may_be_inactive(state(sigma, -0.05, 0.0, active=True), -INF, UPPER) is False
    for sigma in (release - 1e-9, UPPER - dh):
        assert p.may_be_inactive(state(sigma, -0.05, 0.0, active=True), -INF, UPPER) is True
        assert p.may_be_inactive(state(sigma, 0.05, 0.1, active=True), -INF, UPPER) is False
    # inactive above σ_max: activate unless the look-ahead points clearly inward
    assert p.may_be_inactive(state(3.5, -0.1, 0.0), LOWER, UPPER) is True
    assert p.may_be_inactive(state(3.5, 0.0, 0.0), LOWER, UPPER) is False
    assert p.may_be_inactive(state(3.5, -0.1, 0.3), LOWER, UPPER) is False  # −0.1 + 0.15 > 0


def test_robust_two_sided_release_needs_both_conditions():
    """With both bounds finite, an active task is released only when it is clear of both release thresholds."""
    p = RobustPolicy(hysteresis=0.2, min_dwell_s=0.0)
    assert p.may_be_inactive(state(2.0, 0.0, 0.0, active=True), LOWER, UPPER) is True
    assert p.may_be_inactive(state(2.0, 0.1, 0.0, active=True), LOWER, UPPER) is False  # heading to σ_max
    assert p.may_be_inactive(state(2.0, -0.1, 0.0, active=True), LOWER, UPPER) is False  # heading to σ_min
    assert p.may_be_inactive(state(1.05, 0.0, 0.0, active=True), LOWER, UPPER) is False


def test_robust_minimum_dwell_time():
    p = RobustPolicy(hysteresis=0.05, min_dwell_s=0.5)
    releasable = {"sigma": LOWER + 1.0, "sigma_dot": 0.1, "sigma_ddot_prior": 0.0, "active": True}
    for since in (0.0, 0.25, 0.5 - 1e-9):
        assert p.may_be_inactive(SetTaskState(time_since_switch_s=since, **releasable), LOWER, INF) is False, since
    for since in (0.5, 0.75, 100.0):
        assert p.may_be_inactive(SetTaskState(time_since_switch_s=since, **releasable), LOWER, INF) is True, since
    # the dwell time holds an active task, it never delays an activation
    fresh = state(0.5, -0.1, -1.0, active=False, since=0.0)
    assert p.may_be_inactive(fresh, LOWER, INF) is False
    assert RobustPolicy(min_dwell_s=0.0).may_be_inactive(SetTaskState(time_since_switch_s=0.0, **releasable),
                                                          LOWER, INF) is True


@pytest.mark.parametrize("policy", [PaperPolicy(), RobustPolicy(hysteresis=0.05, min_dwell_s=0.5)],
                         ids=["paper", "robust"])
def test_must_stay_active_is_exactly_the_test_that_no_torque_passes(policy):
    """The decision skips a mode that leaves out a task which must stay active: that is sound (no σ̇, σ̈ lets the
    task go) and complete (otherwise σ̇ = σ̈ = 0 does), on both sides of the band, in and after the dwell time."""
    family, _, _, hysteresis, dwell = policy.parameters
    rates = (-INF, -1.0, -1e-3, 0.0, 1e-3, 1.0, INF)
    held = 0
    for lower, upper in ((LOWER, INF), (-INF, UPPER), (LOWER, UPPER)):
        finite = [b for b in (lower, upper) if math.isfinite(b)]
        for sigma in sorted({b + d for b in finite for d in (-0.5, -0.02, 0.0, 0.02, 0.03, 0.5)}):
            for active in (False, True):
                for since in (0.0, 0.49, 0.5, 10.0):
                    must = bool(must_stay_active(family, hysteresis, dwell, sigma, active, since, lower, upper))
                    passes = [bool(may_be_inactive(*policy.parameters, sigma, sd, sdd, active, since, lower, upper))
                              for sd in rates for sdd in rates]
                    where = (lower, upper, sigma, active, since)
                    if must:
                        assert not any(passes), where
                    else:
                        assert not (family != PAPER and active) or \
                            may_be_inactive(*policy.parameters, sigma, 0.0, 0.0, active, since, lower, upper), where
                    held += must
    assert (held > 0) == (family != PAPER)  # (the paper's test always depends on σ̇: nothing is skipped)


# ------------------------------------------------------------------------------------------------------------
# the smooth policy, make_policy, smoothstep
# ------------------------------------------------------------------------------------------------------------
def test_smooth_policy_blends_and_otherwise_decides_like_the_robust_one():
    smooth, robust = SmoothPolicy(), RobustPolicy()
    assert smooth.name == "smooth" and smooth.blend_time_s > 0.0
    assert PaperPolicy().blend_time_s == 0.0 and robust.blend_time_s == 0.0
    rng = np.random.default_rng(5)
    for _ in range(300):
        sigma = float(rng.uniform(0.0, 4.0))
        sd, sdd = (float(x) for x in rng.normal(0.0, 0.3, 2))
        s = state(sigma, sd, sdd, active=bool(rng.integers(2)), since=float(rng.uniform(0.0, 1.0)))
        for upper in (INF, UPPER):
            assert smooth.may_be_inactive(s, LOWER, upper) is robust.may_be_inactive(s, LOWER, upper), s
    assert smooth.setpoint(LOWER, INF, 0.5) == robust.setpoint(LOWER, INF, 0.5)


def test_make_policy_builds_each_policy_with_its_parameters():
    assert set(POLICIES) == {"paper", "robust", "smooth"}
    assert isinstance(make_policy("paper"), PaperPolicy)
    robust = make_policy("robust", look_ahead_s=0.2, hysteresis=0.1, min_dwell_s=0.3)
    assert type(robust) is RobustPolicy
    assert (robust.look_ahead_s, robust.hysteresis, robust.min_dwell_s) == (0.2, 0.1, 0.3)
    smooth = make_policy("smooth", blend_time_s=0.8)
    assert type(smooth) is SmoothPolicy and smooth.blend_time_s == 0.8
    assert make_policy("smooth").blend_time_s > 0.0


@pytest.mark.parametrize("name", ["Paper", "robust ", "tanh", ""])
def test_make_policy_rejects_unknown_names(name):
    with pytest.raises(ConfigError) as info:
        make_policy(name)
    assert info.value.field == "controller.activation"
    assert repr(name) in str(info.value) and "robust" in str(info.value)


@pytest.mark.parametrize("name, parameter", [("paper", "look_ahead_s"), ("paper", "hysteresis"),
                                             ("robust", "blend_s"), ("smooth", "theta_delta"), ("robust", "velocity_tolerance")])
def test_make_policy_rejects_unknown_parameters_naming_the_field(name, parameter):
    with pytest.raises(ConfigError) as info:
        make_policy(name, **{parameter: 0.1})
    assert info.value.field == f"controller.{parameter}"
    assert name in str(info.value)


@pytest.mark.parametrize("parameter", ["look_ahead_s", "velocity_tolerance_m_s", "hysteresis", "min_dwell_s",
                                       "blend_time_s"])
def test_negative_parameters_are_rejected_naming_the_field(parameter):
    for name in ("robust", "smooth"):
        with pytest.raises(ConfigError) as info:
            make_policy(name, **{parameter: -0.1})
        assert info.value.field == f"controller.{parameter}"


def test_smoothstep_endpoints_clamping_and_monotonicity():
    assert smoothstep(0.0) == 0.0 and smoothstep(1.0) == 1.0
    assert smoothstep(0.5) == pytest.approx(0.5, abs=1e-15)
    assert smoothstep(-3.0) == 0.0 and smoothstep(7.0) == 1.0
    x = np.linspace(0.0, 1.0, 2001)
    y = np.array([smoothstep(float(v)) for v in x])
    assert np.all(np.diff(y) > 0.0), "smoothstep must be strictly increasing on [0, 1]"
    assert np.all((0.0 <= y) & (y <= 1.0))
    # C¹: zero slope at both ends (so the blend starts and ends without a torque kink)
    h = 1e-6
    assert smoothstep(h) / h < 1e-5 and (1.0 - smoothstep(1.0 - h)) / h < 1e-5
    # symmetric: α(1 − x) = 1 − α(x)
    assert np.allclose(y[::-1], 1.0 - y, atol=1e-15)

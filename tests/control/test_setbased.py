"""The set-based layer on the AIAUV (the paper's Sections IV, V-C, V-D; docs/controller.md §7).

Regular hierarchy [camera (6, K = 0, D = 300); joints (8, K = 20, D = 15)] plus the obstacle SphereDistanceTask as
a set task (safe set [d_min, ∞)). Checked: a far obstacle changes nothing; an approach activates the task on top
with one joint given up (eqs. 26-28, with the θ_δ hysteresis); the new hierarchy keeps strict priority; the s_k
test keeps the chooser off joints that make the active hierarchy singular; two set tasks (obstacle and a minimum
altitude) are enumerated as modes, the violated ones becoming active.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from helpers import assert_close, assert_hierarchy_properties, base_rotation, fd_along
from uvms import dynamics as dyn
from uvms.control import (
    CameraTask,
    HierarchicalComplianceController,
    JointTask,
    Level,
    SphereDistanceTask,
    TaskReference,
    decompose,
)
from uvms.control.activation import PaperPolicy, RobustPolicy, SmoothPolicy
from uvms.control.setbased import SetBasedController, SetBasedTask
from uvms.control.tasks.base import Task
from uvms.errors import SingularityError
from uvms.spatial import rpy_to_quat

THETA_C = np.radians([45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0])  # the C-shape
D_MIN = 0.8  # lower bound of the obstacle's safe set [m]
SIGMA = 0.6  # distance of a violating state [m] (< D_MIN)
SPEED = 0.1  # approach speed [m/s]
THETA_DELTA = 0.05  # θ_δ of eq. 28 [rad] (the controller's default)


def regular_levels():
    return [Level(CameraTask(), 0.0, 300.0), Level(JointTask(n_joints=8), 20.0, 15.0)]


def set_based(model, set_tasks, policy=None, **options) -> SetBasedController:
    return SetBasedController(model, regular_levels(), set_tasks, policy=policy or PaperPolicy(), **options)


def obstacle_at(center, lower=D_MIN) -> SetBasedTask:
    return SetBasedTask(SphereDistanceTask(center_m=tuple(float(c) for c in center), radius_m=0.3), lower=lower)


def references(theta_C=THETA_C, rng=None):
    rng = rng or np.random.default_rng(0)
    return {"camera": TaskReference(velocity=rng.normal(0.0, 0.05, 6), acceleration=rng.normal(0.0, 0.05, 6)),
            "joints": TaskReference(position=np.asarray(theta_C, dtype=float), velocity=np.zeros(8),
                                    acceleration=np.zeros(8))}


def configuration(model, theta=None, position=(0.5, -0.3, 0.4), rpy=(0.05, -0.03, 0.3)):
    q = model.neutral_configuration()
    q[0:3] = position
    q[3:7] = rpy_to_quat(*rpy)
    q[7:] = THETA_C + np.radians([3.0, -2.0, 5.0, 1.0, -4.0, 2.0, 6.0, -1.0]) if theta is None else theta
    return q


def approaching(model, q, direction_world, rng=None, sigma=SIGMA, speed=SPEED):
    """(obstacle center, ζ): the obstacle at ``sigma`` from the base in ``direction_world``; the base moves towards
    it at ``speed`` (σ̇ = −speed) while every other velocity is random."""
    rng = rng or np.random.default_rng(1)
    d = np.asarray(direction_world, dtype=float)
    d = d / np.linalg.norm(d)
    zeta = rng.normal(0.0, 0.03, model.nv)
    zeta[0:3] = base_rotation(q).T @ (speed * d)
    return q[0:3] + sigma * d, zeta


def candidate_sigma_min(model, q, tasks_above, joints: JointTask, k) -> float:
    """min_i σ_min(L_ii) of [*tasks_above; joints − k] at q."""
    M = dyn.mass_matrix(model, q)
    excluded = (k,) if np.isscalar(k) else tuple(k)
    for j in excluded:
        joints = joints.without(j)
    return float(decompose(M, [t.jacobian(model, q) for t in tasks_above] + [joints.jacobian(model, q)])
                 .sigma_min.min())


def base_motion_of_joints(model, q) -> np.ndarray:
    """3 × 8: the world velocity of the base origin produced by θ̇_k = 1 with the camera held still
    (ν_k = −J_c,base⁻¹ J_c,arm e_k, docs/controller.md §7)."""
    J = CameraTask().jacobian(model, q)
    nu = -np.linalg.solve(J[:, :6], J[:, 6:])
    return base_rotation(q) @ nu[0:3]


def s_values(model, q, n_hat) -> np.ndarray:
    """s_k = −n̂ᵀR_b[ν_k]_lin for every joint (det A ∝ s_k)."""
    return -np.asarray(n_hat) @ base_motion_of_joints(model, q)


# ------------------------------------------------------------------------------------------------------------
# far from the obstacle: nothing changes
# ------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("policy", [PaperPolicy(), RobustPolicy(), SmoothPolicy()], ids=lambda p: p.name)
def test_far_obstacle_gives_the_plain_hierarchy_output(aiauv, policy):
    rng = np.random.default_rng(21)
    plain = HierarchicalComplianceController(aiauv, regular_levels())
    for step in range(5):
        q = configuration(aiauv, theta=THETA_C + rng.uniform(-0.3, 0.3, 8), position=rng.uniform(-2.0, 2.0, 3),
                          rpy=rng.uniform(-0.3, 0.3, 3))
        zeta = rng.normal(0.0, 0.1, aiauv.nv)
        zeta[0:3] = [0.2, -0.1, 0.1]  # heading towards the obstacle, which is far away
        obstacle = obstacle_at(q[0:3] + base_rotation(q) @ np.array([8.0, -4.0, 4.0]))
        ctl = set_based(aiauv, [obstacle], policy)
        refs = references(rng=rng)
        out = ctl.compute(0.1 * step, q, zeta, refs)
        expected = plain.compute(0.1 * step, q, zeta, refs)
        assert np.array_equal(out.tau, expected.tau), f"τ differs by {np.abs(out.tau - expected.tau).max():.3e}"
        assert out.active == () and out.excluded_joints == () and not out.switched and out.blend == 1.0
        assert out.control.level_names == ("camera", "joints")
        sigma = float(np.linalg.norm(np.asarray(obstacle.task.center_m) - q[0:3]))
        assert out.sigma["obstacle"] == pytest.approx(sigma, rel=1e-14)
        assert out.sigma_dot["obstacle"] == pytest.approx(float((obstacle.task.jacobian(aiauv, q) @ zeta)[0]), rel=1e-12)
        assert out.sigma_dot["obstacle"] < 0.0
        # the acceleration prior of Alg. 1: σ̈_pri = J_obs ζ̇_pri + J̇_obs ζ with ζ̇_pri under the inactive τ
        zeta_dot = dyn.forward_dynamics(aiauv, q, zeta, expected.tau)
        prior = float((obstacle.task.jacobian(aiauv, q) @ zeta_dot)[0] + obstacle.task.jdot_zeta(aiauv, q, zeta)[0])
        assert out.sigma_ddot_prior["obstacle"] == pytest.approx(prior, rel=1e-10, abs=1e-12)


def test_violated_bound_heading_back_stays_inactive_with_the_paper_policy(aiauv):
    q = configuration(aiauv)
    center, zeta = approaching(aiauv, q, [0.3, -0.5, 0.8], speed=-SPEED)  # inside d_min but moving away
    out = set_based(aiauv, [obstacle_at(center)]).compute(0.0, q, zeta, references())
    assert out.sigma["obstacle"] < D_MIN and out.sigma_dot["obstacle"] > 0.0
    assert out.active == ()


# ------------------------------------------------------------------------------------------------------------
# activation and the joint swap (eqs. 26-28)
# ------------------------------------------------------------------------------------------------------------
GENERIC_DIRECTIONS = [[0.3, -0.5, 0.8], [0.0, 1.0, 0.0], [-0.7, 0.2, -0.4]]


@pytest.mark.parametrize("direction", GENERIC_DIRECTIONS)
def test_approach_activates_the_obstacle_task_on_top(aiauv, direction):
    q = configuration(aiauv)
    center, zeta = approaching(aiauv, q, direction)
    ctl = set_based(aiauv, [obstacle_at(center)])
    refs = references()
    out = ctl.compute(0.0, q, zeta, refs)
    assert out.sigma["obstacle"] == pytest.approx(SIGMA) and out.sigma_dot["obstacle"] == pytest.approx(-SPEED)
    assert out.active == ("obstacle",) and out.switched
    assert len(out.excluded_joints) == 1
    k = out.excluded_joints[0]
    assert out.control.level_names == ("obstacle", "camera", "joints")
    assert list(np.diff(out.control.offsets)) == [1, 6, 7] and out.control.offsets[-1] == aiauv.nv
    active_ctl = ctl.controller_for((0,), (k,))
    assert active_ctl.levels[2].task.joints == tuple(j for j in range(8) if j != k)
    assert sum(lv.task.dim for lv in active_ctl.levels) == aiauv.nv
    # eq. 26 among the joints that keep the hierarchy non-singular
    distance = np.abs(q[7:] - THETA_C)
    obstacle = active_ctl.levels[0].task
    sig = np.array([candidate_sigma_min(aiauv, q, [obstacle, CameraTask()], JointTask(), j) for j in range(8)])
    assert sig[k] > 1e-3, f"dropped joint {k} leaves σ_min = {sig[k]:.2e}"
    closer = [j for j in range(8) if distance[j] < distance[k]]
    assert all(sig[j] < 1e-2 for j in closer), (
        f"k = {k} (|θ − θ_C| = {distance[k]:.4f}) although the well-conditioned joints {closer} are closer "
        f"(σ_min {np.round(sig[closer], 4)})")
    # the applied τ is that hierarchy's output, with the obstacle regulated to d_min (paper setpoint)
    keep = [j for j in range(8) if j != k]
    ref = dict(refs)
    ref["obstacle"] = TaskReference(position=np.array([D_MIN]), velocity=np.zeros(1), acceleration=np.zeros(1))
    ref["joints"] = TaskReference(position=THETA_C[keep], velocity=np.zeros(7), acceleration=np.zeros(7))
    expected = active_ctl.compute(0.0, q, zeta, ref)
    assert np.array_equal(out.tau, expected.tau)
    assert out.control.level("obstacle", "task_error")[0] == pytest.approx(SIGMA - D_MIN)
    assert_close(out.control.level("joints", "task_error"), q[7:][keep] - THETA_C[keep], 1e-14)


def test_dropped_joint_is_the_closest_to_its_reference(aiauv):
    """With every joint valid, k = argmin_i |θ_i − θ_C,i| (eq. 26), whichever joint that is."""
    q = configuration(aiauv, theta=THETA_C + 0.3)
    center, zeta = approaching(aiauv, q, GENERIC_DIRECTIONS[0])
    obstacle = SphereDistanceTask(center_m=tuple(center))
    sig = [candidate_sigma_min(aiauv, q, [obstacle, CameraTask()], JointTask(), j) for j in range(8)]
    well = [j for j in range(8) if sig[j] > 1e-2]
    assert len(well) >= 4, f"too few well-conditioned joints: σ_min = {np.round(sig, 4)}"
    for target in well:
        theta_C = q[7:] - 0.3
        theta_C[target] = q[7 + target] - 0.01
        out = set_based(aiauv, [obstacle_at(center)]).compute(0.0, q, zeta, references(theta_C))
        assert out.excluded_joints == (target,), f"expected joint {target}, got {out.excluded_joints}"


def test_joint_swap_hysteresis_theta_delta(aiauv):
    """Eq. 28: k leaves k_p only if |θ_kp − θ_C,kp| > θ_δ + min_{i≠kp}|θ_i − θ_C,i| (θ_δ = 0.05 rad)."""
    rng = np.random.default_rng(4)
    a, b = 2, 4  # two well-conditioned yaw joints
    base = THETA_C + 0.3  # every other joint 0.3 rad from its reference
    ctl = set_based(aiauv, [obstacle_at(np.zeros(3))], theta_delta_rad=THETA_DELTA)
    center = None
    steps = [  # (|θ_a − θ_C,a|, |θ_b − θ_C,b|, expected k, why)
        (0.00, 0.10, a, "a is the closest"),
        (0.08, 0.04, a, "b better by 0.04 < θ_δ: keep k_p = a"),
        (0.08, 0.031, a, "b better by 0.049 < θ_δ: keep k_p = a"),
        (0.10, 0.04, b, "b better by 0.06 > θ_δ: switch to b"),
        (0.05, 0.08, b, "a better by 0.03 < θ_δ: keep k_p = b"),
        (0.00, 0.08, a, "a better by 0.08 > θ_δ: switch back to a"),
    ]
    previous = None
    for t, (da, db, expected, why) in enumerate(steps):
        theta = base.copy()
        theta[a], theta[b] = THETA_C[a] + da, THETA_C[b] - db
        q = configuration(aiauv, theta=theta)
        if center is None:
            center, _ = approaching(aiauv, q, GENERIC_DIRECTIONS[0])
            ctl = set_based(aiauv, [obstacle_at(center)], theta_delta_rad=THETA_DELTA)
        d = center - q[0:3]
        _, zeta = approaching(aiauv, q, d, rng=rng, sigma=float(np.linalg.norm(d)))
        obstacle = ctl.set_tasks[0].task
        for j in (a, b):
            s = candidate_sigma_min(aiauv, q, [obstacle, CameraTask()], JointTask(), j)
            assert s > 1e-2, f"step {t}: joint {j} is not clearly valid (σ_min = {s:.2e})"
        out = ctl.compute(0.01 * t, q, zeta, references())
        assert out.active == ("obstacle",), f"step {t}: obstacle task not active ({why})"
        assert out.excluded_joints == (expected,), f"step {t} ({why}): excluded {out.excluded_joints}"
        assert out.switched == (t == 0)
        if previous is not None and expected != previous:
            # after the switch, the new hierarchy keeps strict priority
            active = ctl.controller_for((0,), (expected,))
            assert active.levels[2].task.joints == tuple(j for j in range(8) if j != expected)
            assert_hierarchy_properties(aiauv, active, q, zeta, out.tau, rng)
            assert np.array_equal(out.control.tau, out.tau)
        previous = expected


def test_without_hysteresis_the_closest_joint_is_always_taken(aiauv):
    """The same sequence with θ_δ = 0: step 2 already switches (so the test above does test θ_δ)."""
    a, b = 2, 4
    theta = THETA_C + 0.3
    theta[a], theta[b] = THETA_C[a], THETA_C[b] - 0.10
    q = configuration(aiauv, theta=theta)
    center, zeta = approaching(aiauv, q, GENERIC_DIRECTIONS[0])
    ctl = set_based(aiauv, [obstacle_at(center)], theta_delta_rad=0.0)
    assert ctl.compute(0.0, q, zeta, references()).excluded_joints == (a,)
    theta[a], theta[b] = THETA_C[a] + 0.08, THETA_C[b] - 0.04
    q = configuration(aiauv, theta=theta)
    assert ctl.compute(0.01, q, zeta, references()).excluded_joints == (b,)


@pytest.mark.parametrize("direction", GENERIC_DIRECTIONS)
def test_active_hierarchy_keeps_strict_priority(aiauv, direction):
    rng = np.random.default_rng(9)
    q = configuration(aiauv)
    center, zeta = approaching(aiauv, q, direction)
    ctl = set_based(aiauv, [obstacle_at(center)])
    out = ctl.compute(0.0, q, zeta, references())
    active = ctl.controller_for((0,), out.excluded_joints)
    assert active.level_names == out.control.level_names == ("obstacle", "camera", "joints")
    assert_hierarchy_properties(aiauv, active, q, zeta, out.tau, rng)


# ------------------------------------------------------------------------------------------------------------
# the s_k test: never drop a joint that makes the active hierarchy singular
# ------------------------------------------------------------------------------------------------------------
def behind_the_base(model, q):
    """n̂ = −x_b: the obstacle straight behind the base, along its own axis."""
    return -base_rotation(q)[:, 0]


def test_singular_dropped_joints_are_found_by_s_k(aiauv):
    """C-shape with the obstacle on the base axis: the first yaw/pitch pair (joints 1, 2, next to the base) move
    the base origin perpendicular to n̂, so s_k = 0 and dropping them leaves the hierarchy singular."""
    q = configuration(aiauv)
    n_hat = behind_the_base(aiauv, q)
    center, _ = approaching(aiauv, q, n_hat)
    obstacle = SphereDistanceTask(center_m=tuple(center))
    sig = np.array([candidate_sigma_min(aiauv, q, [obstacle, CameraTask()], JointTask(), k) for k in range(8)])
    s = s_values(aiauv, q, n_hat)
    singular = {k for k in range(8) if sig[k] < 1e-9}
    assert singular == {0, 1}, f"σ_min per dropped joint {sig}"
    assert singular == {k for k in range(8) if abs(s[k]) < 1e-12}, f"s_k = {s}"
    assert all(sig[k] > 1e-4 for k in range(8) if k not in singular)
    # det A ∝ s_k (docs/controller.md §7): |det A| / |s_k| is the same for every joint
    A = [np.vstack([obstacle.jacobian(aiauv, q), CameraTask().jacobian(aiauv, q), JointTask().without(k)
                    .jacobian(aiauv, q)]) for k in range(8)]
    ratios = [abs(np.linalg.det(A[k])) / abs(s[k]) for k in range(8) if k not in singular]
    assert np.allclose(ratios, ratios[0], rtol=1e-9), ratios


def test_chooser_skips_singular_joints_even_when_they_are_closest(aiauv):
    q = configuration(aiauv)
    n_hat = behind_the_base(aiauv, q)
    center, zeta = approaching(aiauv, q, n_hat)
    obstacle = SphereDistanceTask(center_m=tuple(center))
    sig = np.array([candidate_sigma_min(aiauv, q, [obstacle, CameraTask()], JointTask(), k) for k in range(8)])
    good = int(np.argmax(sig))
    theta_C = q[7:] - 0.3
    theta_C[0] = q[7]  # joint 1 exactly at its reference: eq. 26 alone would drop it
    theta_C[1] = q[8] - 0.001
    theta_C[good] = q[7 + good] - 0.01
    ctl = set_based(aiauv, [obstacle_at(center)])
    out = ctl.compute(0.0, q, zeta, references(theta_C))
    assert out.active == ("obstacle",)
    assert out.excluded_joints == (good,), f"σ_min per dropped joint {np.round(sig, 5)}"
    assert min(out.control.sigma_min) > ctl.singular_value_bound
    assert_hierarchy_properties(aiauv, ctl.controller_for((0,), (good,)), q, zeta, out.tau,
                                np.random.default_rng(3))


def test_previous_joint_is_abandoned_when_it_becomes_singular(aiauv):
    """k_p is kept by eq. 28 only while it is valid: the base turns until dropping k_p would be singular."""
    q1 = configuration(aiauv)
    theta_C = q1[7:] - 0.3
    theta_C[0] = q1[7]  # joint 1 closest, then joint 3
    theta_C[2] = q1[9] - 0.02
    center, zeta1 = approaching(aiauv, q1, GENERIC_DIRECTIONS[1])
    ctl = set_based(aiauv, [obstacle_at(center)])
    assert ctl.compute(0.0, q1, zeta1, references(theta_C)).excluded_joints == (0,)
    # same joints and attitude, the base moved so that the obstacle is straight behind it
    q2 = q1.copy()
    q2[0:3] = np.asarray(center) - SIGMA * behind_the_base(aiauv, q1)
    _, zeta2 = approaching(aiauv, q2, behind_the_base(aiauv, q2))
    obstacle = ctl.set_tasks[0].task
    assert candidate_sigma_min(aiauv, q2, [obstacle, CameraTask()], JointTask(), 0) < 1e-9
    out = ctl.compute(0.01, q2, zeta2, references(theta_C))
    assert out.active == ("obstacle",)
    assert out.excluded_joints == (2,), out.excluded_joints
    assert min(out.control.sigma_min) > ctl.singular_value_bound


def test_chooser_never_drops_a_joint_that_makes_the_hierarchy_singular(aiauv):
    """Random states; in two thirds of them n̂ is chosen perpendicular to the base motion of one joint (s_k = 0)
    and that joint is put at its reference. The chosen k always leaves σ_min above the controller's bound."""
    rng = np.random.default_rng(17)
    camera, joints = CameraTask(), JointTask()
    n_singular_cases = 0
    for trial in range(30):
        theta = THETA_C + rng.uniform(-0.6, 0.6, 8)
        q = configuration(aiauv, theta=theta, position=rng.uniform(-2.0, 2.0, 3),
                          rpy=(*rng.uniform(-0.5, 0.5, 2), rng.uniform(-3.0, 3.0)))
        theta_C = theta - rng.uniform(-0.2, 0.2, 8)
        if trial % 3:
            bad = int(rng.integers(8))
            n_hat = np.cross(base_motion_of_joints(aiauv, q)[:, bad], rng.normal(size=3))
            theta_C[bad] = theta[bad]
        else:
            bad = None
            n_hat = rng.normal(size=3)
        n_hat /= np.linalg.norm(n_hat)
        center, zeta = approaching(aiauv, q, n_hat, rng=rng)
        obstacle = SphereDistanceTask(center_m=tuple(center))
        sig = np.array([candidate_sigma_min(aiauv, q, [obstacle, camera], joints, k) for k in range(8)])
        if bad is not None:
            assert sig[bad] < 1e-9, f"trial {trial}: constructed joint {bad} is not singular (σ_min {sig[bad]:.2e})"
            n_singular_cases += 1
        ctl = set_based(aiauv, [obstacle_at(center)])
        out = ctl.compute(0.0, q, zeta, references(theta_C))
        assert out.active == ("obstacle",)
        k = out.excluded_joints[0]
        assert sig[k] >= ctl.singular_value_bound, (
            f"trial {trial}: dropped joint {k} with σ_min = {sig[k]:.2e} (all: {np.round(sig, 5)})")
        assert k != bad
        assert min(out.control.sigma_min) >= ctl.singular_value_bound
    assert n_singular_cases == 20


def test_no_valid_joint_raises_a_singularity_error(aiauv):
    """Straight vehicle with the obstacle on its axis: no joint moves the base along n̂ with the camera still, every
    candidate is singular, and the controller says so instead of applying a singular hierarchy."""
    q = configuration(aiauv, theta=np.zeros(8))
    n_hat = behind_the_base(aiauv, q)
    assert np.abs(s_values(aiauv, q, n_hat)).max() < 1e-12
    center, zeta = approaching(aiauv, q, n_hat)
    with pytest.raises(SingularityError):
        set_based(aiauv, [obstacle_at(center)]).compute(0.0, q, zeta, references())


# A configuration found by a random scan (seed 1, 400 states) where a column-normalized determinant test (the
# swap test before it became |s_k| > ε) disagreed with |s_k|: joint 2 (index 1, |s_k| = 0.036, σ_min = 2.1e-2) was
# rejected while joints 6 and 7 (|s_k| = 0.036, 0.030; σ_min = 4.6e-3, 2.3e-3) were accepted. The accepted joints
# must be exactly those above one |s_k| threshold.
SCAN_Q = np.array([-0.49437565, -0.17443167, 1.56674162, 0.12430811, -0.12139449, 0.02450999, -0.9844847,
                   0.5319033, 0.33686902, 0.20960329, -0.40200729, 0.55856027, 0.03841329, 0.62105015, 0.45916763])
SCAN_N = np.array([0.61737854, 0.78231614, -0.08261469])


def test_valid_joints_are_a_threshold_set_of_s_k(aiauv):
    q = SCAN_Q.copy()
    q[3:7] /= np.linalg.norm(q[3:7])
    center = q[0:3] + SIGMA * SCAN_N
    ctl = set_based(aiauv, [obstacle_at(center)])
    s = np.abs(s_values(aiauv, q, SCAN_N))
    obstacle = ctl.set_tasks[0].task
    sig = np.array([candidate_sigma_min(aiauv, q, [obstacle, CameraTask()], JointTask(), k) for k in range(8)])
    results = []
    for k in range(8):  # which joints does the chooser accept? put each one at its reference in turn
        theta_C = q[7:] - 0.3
        theta_C[k] = q[7 + k]
        _, zeta = approaching(aiauv, q, SCAN_N)
        results.append(set_based(aiauv, [obstacle_at(center)]).compute(0.0, q, zeta, references(theta_C))
                       .excluded_joints[0] == k)
    accepted = np.array(results)
    assert accepted.any() and not accepted.all()
    assert s[accepted].min() > s[~accepted].max(), (
        f"accepted {np.flatnonzero(accepted)}, |s_k| = {np.round(s, 4)}, σ_min = {np.round(sig, 4)}")


# ------------------------------------------------------------------------------------------------------------
# two set tasks: obstacle and minimum altitude
# ------------------------------------------------------------------------------------------------------------
@dataclass(eq=False)
class AltitudeTask(Task):
    """Altitude above a flat seabed at depth ``seabed_z_m`` (NED, z down): σ = z_seabed − z_base.
    σ̇ = −(R_b v)_z, so J = [−e_zᵀR_b, 0, 0], and J̇ζ = −(R_b(ω × v))_z."""

    name: str = "altitude"
    seabed_z_m: float = 1.0

    @property
    def dim(self) -> int:
        return 1

    def value(self, model, q):
        return np.array([self.seabed_z_m - float(q[2])])

    def jacobian(self, model, q):
        J = np.zeros((1, model.nv))
        J[0, 0:3] = -base_rotation(q)[2, :]
        return J

    def jdot_zeta(self, model, q, zeta):
        zeta = np.asarray(zeta)
        return np.array([-(base_rotation(q) @ np.cross(zeta[3:6], zeta[0:3]))[2]])


ALTITUDE_MIN = 0.8  # [m]


def test_altitude_task_kinematics(aiauv):
    rng = np.random.default_rng(6)
    task = AltitudeTask(seabed_z_m=3.0)
    for _ in range(5):
        q = configuration(aiauv, position=rng.uniform(-1.0, 1.0, 3), rpy=rng.uniform(-0.6, 0.6, 3))
        zeta = rng.normal(0.0, 0.3, aiauv.nv)
        assert_close(task.jacobian(aiauv, q) @ zeta, fd_along(lambda qs: task.value(aiauv, qs), q, zeta), 1e-7)
        jdot = fd_along(lambda qs, zeta=zeta: task.jacobian(aiauv, qs) @ zeta, q, zeta)
        assert_close(task.jdot_zeta(aiauv, q, zeta), jdot, 1e-6, atol=1e-10)


def two_set_tasks(aiauv, obstacle_violated: bool, altitude_violated: bool, rng):
    """(controller, q, ζ): each set task inside or outside its safe set, approaching its bound where violated."""
    q = configuration(aiauv)
    d = np.array([0.3, -0.5, 0.2]) / np.linalg.norm([0.3, -0.5, 0.2])
    center = q[0:3] + (SIGMA if obstacle_violated else 5.0) * d
    seabed = q[2] + (0.6 if altitude_violated else 3.0)
    velocity_world = SPEED * d + np.array([0.0, 0.0, SPEED])  # towards the obstacle and down
    zeta = rng.normal(0.0, 0.03, aiauv.nv)
    zeta[0:3] = base_rotation(q).T @ velocity_world
    set_tasks = [obstacle_at(center),
                 SetBasedTask(AltitudeTask(seabed_z_m=float(seabed)), lower=ALTITUDE_MIN, stiffness=80.0,
                              damping=160.0)]
    return set_based(aiauv, set_tasks), q, zeta


@pytest.mark.parametrize("obstacle_violated, altitude_violated, expected", [
    (False, False, ()),
    (True, False, ("obstacle",)),
    (False, True, ("altitude",)),
    (True, True, ("obstacle", "altitude")),
])
def test_mode_enumeration_activates_exactly_the_violated_set_tasks(aiauv, obstacle_violated, altitude_violated,
                                                                   expected):
    rng = np.random.default_rng(12)
    ctl, q, zeta = two_set_tasks(aiauv, obstacle_violated, altitude_violated, rng)
    refs = references(q[7:] - np.radians([1.0, 7.0, 2.0, 9.0, 3.0, 11.0, 4.0, 13.0]))
    out = ctl.compute(0.0, q, zeta, refs)
    assert out.sigma_dot["obstacle"] < 0.0 and out.sigma_dot["altitude"] < 0.0
    assert (out.sigma["obstacle"] < D_MIN) == obstacle_violated
    assert (out.sigma["altitude"] < ALTITUDE_MIN) == altitude_violated
    assert out.active == expected, f"σ = {out.sigma}, σ̇ = {out.sigma_dot}"
    assert out.control.level_names == expected + ("camera", "joints")
    dims = list(np.diff(out.control.offsets))
    assert dims == [1] * len(expected) + [6, 8 - len(expected)] and sum(dims) == aiauv.nv
    assert len(out.excluded_joints) == len(expected) == len(set(out.excluded_joints))
    active_ids = tuple(["obstacle", "altitude"].index(n) for n in expected)
    hierarchy = ctl.controller_for(active_ids, out.excluded_joints)
    assert hierarchy.levels[-1].task.joints == tuple(j for j in range(8) if j not in out.excluded_joints)
    assert min(out.control.sigma_min) > 1e-4
    if expected:
        assert_hierarchy_properties(aiauv, hierarchy, q, zeta, out.tau, rng)
    if expected == ("obstacle", "altitude"):
        # the first joint dropped is the closest to its reference (index 0, 1° off), the second the next closest
        # valid one: the chooser works slot by slot
        distance = np.abs(q[7:] - refs["joints"].position)
        assert out.excluded_joints[0] == int(np.argmin(distance))


def test_altitude_violated_but_rising_stays_inactive(aiauv):
    rng = np.random.default_rng(13)
    ctl, q, zeta = two_set_tasks(aiauv, False, True, rng)
    zeta[0:3] = base_rotation(q).T @ np.array([0.0, 0.0, -SPEED])  # going up: σ̇_alt > 0
    out = ctl.compute(0.0, q, zeta, references())
    assert out.sigma["altitude"] < ALTITUDE_MIN and out.sigma_dot["altitude"] > 0.0
    assert out.active == ()

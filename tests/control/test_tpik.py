"""TPIK, the kinematic baseline (uvms.control.tpik): its textbook properties.

* The kinematic layer (singularity-robust multiple task priority) tracks the top task's velocity exactly,
  J_1ζ_ref = ẋ_1^d − G_1x̃_1, and every lower level acts only in the null space of the levels above it.
* ζ̇_ref is the derivative of ζ_ref along the motion; the computed-torque velocity loop closes
  ζ̇ = ζ̇_ref + K_v(ζ_ref − ζ) exactly on the controller's model.
* Near a singularity the damped pseudo-inverse keeps ζ_ref bounded; the compiled kernel equals the numpy form.
* The set-based layer activates a set task at velocity level: when the candidate ζ_ref would take σ out of the
  extended tangent cone.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_close, nonsingular_dropped_joint, random_state
from uvms import dynamics as dyn
from uvms.control import CameraTask, JointTask, SphereDistanceTask, TaskReference
from uvms.control.activation import PaperPolicy
from uvms.control.baseline_kernels import srmtp_velocity
from uvms.control.setbased import SetBasedTask
from uvms.control.tpik import SetBasedTPIK, TaskPriorityIK, TPIKLevel, srmtp_numpy
from uvms.dynamics.integrator import integrate_configuration
from uvms.spatial import rotation_about_axis, transform

GAINS = (0.8, np.array([0.5, 0.6, 0.7, 1.0, 1.1, 1.2]), 0.4)  # G_i [1/s] of the three levels


def case(model, rng, camera_pose=True):
    """A random state, the hierarchy [obstacle distance; camera; joints − k] and references with positions."""
    q, zeta = random_state(model, rng)
    direction = rng.normal(size=3)
    obstacle = SphereDistanceTask(center_m=tuple(q[0:3] + 1.5 * direction / np.linalg.norm(direction)))
    camera = CameraTask()
    joints = JointTask().without(nonsingular_dropped_joint(model, q, [obstacle, camera], JointTask()))
    tasks = [obstacle, camera, joints]
    T_cam = dyn.frame_pose(model, q, "camera")
    refs = {
        "obstacle": TaskReference(position=obstacle.value(model, q) + 0.05, velocity=np.array([0.02]),
                                  acceleration=np.array([0.01])),
        "camera": TaskReference(
            position=T_cam @ transform(rotation_about_axis(np.array([0.0, 0.0, 1.0]), 0.05), [0.03, 0.0, 0.04])
            if camera_pose else None, velocity=rng.normal(0, 0.1, 6), acceleration=rng.normal(0, 0.1, 6)),
        "joints": TaskReference(position=joints.value(model, q) + rng.normal(0, 0.1, 7), velocity=np.zeros(7),
                                acceleration=np.zeros(7)),
    }
    return q, zeta, tasks, refs


def controller(model, tasks, **options):
    return TaskPriorityIK(model, [TPIKLevel(t, g) for t, g in zip(tasks, GAINS)], velocity_gain=3.0, **options)


@pytest.mark.parametrize("seed", range(6))
def test_the_kinematic_layer_tracks_the_top_task_exactly_and_lower_levels_act_in_its_null_space(aiauv, seed):
    rng = np.random.default_rng(seed)
    q, zeta, tasks, refs = case(aiauv, rng)
    ctl = controller(aiauv, tasks)
    out = ctl.compute(0.0, q, zeta, refs)
    A = ctl.stacked_jacobian(q)
    G = ctl.gain
    xd = np.concatenate([refs[t.name].velocity for t in tasks])
    r = xd - G @ out.task_error
    # the top level: exactly its reference velocity (no damping away from singularities)
    assert_close(A[:1] @ out.zeta_ref, r[:1], rtol=1e-12, atol=1e-14, what="J_1 ζ_ref")
    # a lower level's reference changes ζ_ref only in the null space of the levels above it
    for level, (a, b) in enumerate(((1, 7), (7, 14))):
        bumped = r.copy()
        bumped[a:b] += rng.normal(0.0, 0.2, b - a)
        change = srmtp_velocity(A, ctl.offsets, bumped, ctl.baseline.eps, ctl.baseline.lam2_max) - \
            srmtp_velocity(A, ctl.offsets, r, ctl.baseline.eps, ctl.baseline.lam2_max)
        assert np.linalg.norm(change) > 1e-3
        assert_close(A[:a] @ change, np.zeros(a), rtol=0.0, atol=1e-12, what=f"level {level + 2} above")
    # SRMTP: the lowest level moves within the null space of both higher ones, not necessarily onto its reference
    assert out.sigma_min.shape == (3,) and np.all(out.sigma_min > 0.0)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_step_equals_numpy(aiauv, seed):
    rng = np.random.default_rng(10 + seed)
    q, zeta, tasks, refs = case(aiauv, rng)
    fast, slow = controller(aiauv, tasks), controller(aiauv, tasks, use_compiled=False)
    a, b = fast.compute(0.0, q, zeta, refs), slow.compute(0.0, q, zeta, refs)
    assert fast.compiled and not slow.compiled
    assert_close(a.zeta_ref, b.zeta_ref, rtol=1e-12, what="ζ_ref")
    assert_close(a.zeta_ref_dot, b.zeta_ref_dot, rtol=1e-8, what="ζ̇_ref")  # two difference quotients
    assert_close(a.tau, b.tau, rtol=1e-8, what="τ")
    assert_close(a.sigma_min, b.sigma_min, rtol=1e-10, what="σ_min(J_i N_{i−1})")


@pytest.mark.parametrize("seed", range(4))
def test_zeta_ref_dot_is_the_derivative_along_the_motion(aiauv, seed):
    """ζ̇_ref against a central difference of ζ_ref along q(t) = q ⊕ tζ with the references moving as
    x^d(t) = x^d + tẋ^d, ẋ^d(t) = ẋ^d + tẍ^d (vector-valued tasks, so ẋ̃ = Aζ − ẋ^d is exact)."""
    rng = np.random.default_rng(20 + seed)
    q, zeta, tasks, refs = case(aiauv, rng, camera_pose=False)
    ctl = controller(aiauv, tasks)
    out = ctl.compute(0.0, q, zeta, refs)

    def zeta_ref_at(t):
        moved = {k: TaskReference(None if r.position is None else r.position + t * r.velocity,
                                  r.velocity + t * r.acceleration, r.acceleration) for k, r in refs.items()}
        return ctl.compute(0.0, integrate_configuration(q, t * zeta), zeta, moved).zeta_ref

    h = 1e-4
    numeric = (8 * (zeta_ref_at(h) - zeta_ref_at(-h)) - (zeta_ref_at(2 * h) - zeta_ref_at(-2 * h))) / (12 * h)
    assert_close(out.zeta_ref_dot, numeric, rtol=1e-6, what="ζ̇_ref")


@pytest.mark.parametrize("seed", range(3))
def test_the_velocity_loop_closes_exactly_on_the_model(aiauv, seed):
    """Computed torque: with the plant = the controller's model, ζ̇ = ζ̇_ref + K_v(ζ_ref − ζ)."""
    rng = np.random.default_rng(30 + seed)
    q, zeta, tasks, refs = case(aiauv, rng)
    ctl = controller(aiauv, tasks)
    out = ctl.compute(0.0, q, zeta, refs)
    zeta_dot = dyn.forward_dynamics(aiauv, q, zeta, out.tau)
    expected = out.zeta_ref_dot + ctl.velocity_gain_matrix @ (out.zeta_ref - zeta)
    assert_close(zeta_dot, expected, rtol=1e-9, what="ζ̇")
    # uniform K_v = kI: every task axis's velocity error decays at k (A ė = −k A e for the current A)
    A = ctl.stacked_jacobian(q)
    e = zeta - out.zeta_ref
    assert_close(A @ (zeta_dot - out.zeta_ref_dot), -3.0 * A @ e, rtol=1e-9, what="A ė")


def test_the_damped_pseudo_inverse_keeps_zeta_ref_bounded_at_a_singularity():
    """A top level with two equal rows (σ_min(J_1) = 0): the damping λ_max engages, ζ_ref stays finite and equals
    the numpy form; the second level still acts only in the null space of the first one's row space."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 6))
    A[1] = A[0]
    offsets = np.array([0, 2, 6])
    rhs = rng.normal(size=6)
    eps, lam2 = 0.05, 0.1 ** 2
    z = srmtp_velocity(A, offsets, rhs, eps, lam2)
    assert np.all(np.isfinite(z)) and np.linalg.norm(z) < 1e3
    assert_close(z, srmtp_numpy(A, offsets, rhs, eps, lam2), rtol=1e-10, what="damped ζ")
    bumped = rhs.copy()
    bumped[2:] += 1.0
    change = srmtp_velocity(A, offsets, bumped, eps, lam2) - z
    assert abs(A[0] @ change) < 1e-12
    # away from a singularity no damping: the top level exactly
    A2 = rng.normal(size=(6, 6))
    assert_close(A2[:2] @ srmtp_velocity(A2, offsets, rhs, 1e-3, lam2), rhs[:2], rtol=1e-12, what="J_1 ζ")


def test_a_set_task_enters_when_the_candidate_velocity_leaves_the_cone(aiauv):
    """At the bound, the candidate ζ_ref of the inactive mode drives σ down (the camera reference points at the
    obstacle): the obstacle task enters on top; driven up, it stays out."""
    q = aiauv.neutral_configuration()
    q[7:] = np.radians([45, 0, 45, 0, 45, 0, 45, 0])
    zeta = np.zeros(aiauv.nv)
    R_wc = dyn.frame_pose(aiauv, q, "camera")[:3, :3]
    center = q[0:3] + np.array([0.6, 0.0, 0.0])  # 0.6 m ahead of the base along world x
    obstacle = SphereDistanceTask(center_m=tuple(center), radius_m=0.3)
    levels = [TPIKLevel(CameraTask(), 0.0), TPIKLevel(JointTask(n_joints=8), 0.5)]
    ctl = SetBasedTPIK(aiauv, levels, [SetBasedTask(obstacle, lower=0.7)], policy=PaperPolicy(),
                       velocity_gain=3.0, set_task_gains=(0.5,))
    theta = TaskReference(position=q[7:].copy(), velocity=np.zeros(8), acceleration=np.zeros(8))
    towards = np.concatenate([R_wc.T @ np.array([0.1, 0.0, 0.0]), np.zeros(3)])  # camera frame
    out = ctl.compute(0.0, q, zeta, {"camera": TaskReference(velocity=towards), "joints": theta})
    assert out.active == ("obstacle",) and len(out.excluded_joints) == 1
    top = out.control.level_names[0]
    assert top == "obstacle"
    ctl.reset()
    out = ctl.compute(0.0, q, zeta, {"camera": TaskReference(velocity=-towards), "joints": theta})
    assert out.active == ()
    assert "obstacle" in out.sigma_ddot_prior  # the log's prior: σ̈ under the inactive mode's torque

"""The compiled controller step (one kernel) against the reference path (one kernel per piece)."""

import numpy as np
import pytest

from tests.helpers import random_state
from uvms import dynamics
from uvms.control import CameraTask, HierarchicalComplianceController, JointTask, Level, SphereDistanceTask, TaskReference
from uvms.spatial import rotation_about_axis, transform


@pytest.mark.parametrize("seed", range(6))
def test_compiled_step_equals_reference_path(aiauv, seed):
    rng = np.random.default_rng(seed)
    q, zeta = random_state(aiauv, rng)
    obstacle = SphereDistanceTask(center_m=tuple(q[0:3] + rng.normal(size=3)))
    tasks = [obstacle, CameraTask(), JointTask(n_joints=8).without(int(rng.integers(2, 8)))]
    levels = [Level(tasks[0], 80.0, 150.0), Level(tasks[1], np.diag([50.0] * 3 + [5.0] * 3), 200.0),
              Level(tasks[2], 10.0, 20.0)]
    T_cam = dynamics.frame_pose(aiauv, q, "camera")
    refs = {
        "obstacle": TaskReference(position=obstacle.value(aiauv, q) + 0.1, velocity=rng.normal(size=1),
                                  acceleration=rng.normal(size=1)),
        "camera": TaskReference(position=T_cam @ transform(rotation_about_axis(np.array([0.0, 1.0, 0.0]), 0.1),
                                                           rng.normal(scale=0.05, size=3)),
                                velocity=rng.normal(scale=0.1, size=6), acceleration=rng.normal(scale=0.1, size=6)),
        "joints": TaskReference(position=tasks[2].value(aiauv, q) + rng.normal(scale=0.1, size=7)),
    }
    fast = HierarchicalComplianceController(aiauv, levels, on_singularity="report")
    slow = HierarchicalComplianceController(aiauv, levels, on_singularity="report", use_compiled=False)
    assert fast.compiled and not slow.compiled
    a, b = fast.compute(0.0, q, zeta, refs), slow.compute(0.0, q, zeta, refs)
    np.testing.assert_allclose(a.task_error, b.task_error, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.task_velocity_error, b.task_velocity_error, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.sigma_min, b.sigma_min, rtol=1e-9)
    # the two paths difference J̄ with the same step but different (equivalent) factorizations
    assert np.linalg.norm(a.tau - b.tau) <= 1e-7 * np.linalg.norm(b.tau)


def _three_level_controller(model, q, rng, **options):
    obstacle = SphereDistanceTask(center_m=tuple(q[0:3] + rng.normal(size=3)))
    tasks = [obstacle, CameraTask(), JointTask(n_joints=8).without(int(rng.integers(2, 8)))]
    levels = [Level(t, 10.0, 20.0) for t in tasks]
    return HierarchicalComplianceController(model, levels, on_singularity="report", **options)


@pytest.mark.parametrize("seed", range(6))
def test_exact_derivatives_equal_the_directional_difference(aiauv, seed):
    """J̄̇ and Ȧ through the factors (Ṁ = C + Cᵀ, analytic Ȧ of the camera, joint and sphere tasks) equal the
    §4a central difference, at rest too. The difference is taken at the step where its truncation and rounding
    errors balance (h‖ζ‖ = 1.6e-5; at the controller's 1e-6 rounding alone reaches 1e-7 relative)."""
    rng = np.random.default_rng(seed)
    q, zeta = random_state(aiauv, rng)
    ctl = _three_level_controller(aiauv, q, rng)
    assert ctl.jbar_dot_method == "exact"
    Jbar_dot, A_dot = ctl.derivatives(q, zeta)
    ctl.fd_step = 1.6e-5
    Jbar_dot_fd, A_dot_fd = ctl.derivatives(q, zeta, "difference")
    assert np.abs(A_dot - A_dot_fd).max() <= 1e-8 * max(1.0, np.abs(A_dot).max())
    assert np.abs(Jbar_dot - Jbar_dot_fd).max() <= 1e-8 * max(1.0, np.abs(Jbar_dot).max())
    at_rest = ctl.derivatives(q, np.zeros(aiauv.nv))
    assert not np.any(at_rest[0]) and not np.any(at_rest[1])


@pytest.mark.parametrize("seed", range(3))
def test_exact_and_difference_steps_agree(aiauv, seed):
    rng = np.random.default_rng(seed)
    q, zeta = random_state(aiauv, rng)
    exact = _three_level_controller(aiauv, q, np.random.default_rng(seed))
    difference = _three_level_controller(aiauv, q, np.random.default_rng(seed), jbar_dot="difference")
    assert difference.jbar_dot_method == "difference"
    refs = {"camera": TaskReference(velocity=rng.normal(scale=0.1, size=6), acceleration=rng.normal(size=6))}
    a, b = exact.compute(0.0, q, zeta, refs), difference.compute(0.0, q, zeta, refs)
    assert np.linalg.norm(a.tau - b.tau) <= 1e-7 * np.linalg.norm(b.tau)
    np.testing.assert_allclose(a.sigma_min, b.sigma_min, rtol=1e-12)


def test_exact_derivative_falls_back_where_it_does_not_apply(aiauv):
    """A model with current (J̄̇ would need J̇ along ζ, not ζ_r) and the reference path use the difference."""
    from uvms.errors import ConfigError
    from uvms.model.vehicle import load_vehicle

    q, _ = random_state(aiauv, np.random.default_rng(0))
    drifting = load_vehicle("aiauv", current_m_s=(0.2, 0.0, 0.0))
    assert _three_level_controller(drifting, q, np.random.default_rng(0)).jbar_dot_method == "difference"
    reference = _three_level_controller(aiauv, q, np.random.default_rng(0), use_compiled=False)
    assert reference.jbar_dot_method == "difference"
    with pytest.raises(ConfigError, match="jbar_dot"):
        reference.derivatives(q, np.ones(aiauv.nv), "exact")
    with pytest.raises(ConfigError, match="jbar_dot"):
        _three_level_controller(aiauv, q, np.random.default_rng(0), jbar_dot="analytic")


def test_a_python_task_falls_back_to_the_reference_path(aiauv):
    class Wrapped(JointTask):
        def compiled(self, model):
            return None

    ctl = HierarchicalComplianceController(aiauv, [Level(CameraTask(), 0.0, 100.0), Level(Wrapped(n_joints=8), 5.0, 5.0)])
    assert not ctl.compiled
    q, zeta = random_state(aiauv, np.random.default_rng(0))
    assert np.all(np.isfinite(ctl.compute(0.0, q, zeta).tau))


def test_the_model_terms_are_the_models_dynamics_of_one_pass_and_a_kinematic_step_gets_none(aiauv):
    """Every hierarchy of a period runs on one ModelTerms: M, C, D, g are the model's (the kernel that computes
    them on their own gives the same bits), the poses those of forward kinematics; a kind whose step reads no
    dynamics (TPIK) gets none computed."""
    from uvms.control.baseline_kernels import BASELINES
    from uvms.control.compiled import model_terms
    from uvms.control.osf import OSFParams
    from uvms.control.tpik import TPIKParams
    from uvms.dynamics.kernels import dynamics_terms_kernel, forward_kinematics

    q, zeta = random_state(aiauv, np.random.default_rng(3))
    body, _, ints, current = aiauv.arrays
    terms = model_terms(aiauv.arrays, q, zeta, True)
    for got, expected in zip((terms.M, terms.C, terms.D, terms.g), dynamics_terms_kernel(body, ints, current, q, zeta),
                             strict=True):
        np.testing.assert_array_equal(got, expected)
    for got, expected in zip((terms.R_w, terms.p_w, terms.R_rel), forward_kinematics(body, ints, q), strict=True):
        np.testing.assert_array_equal(got, expected)
    kinematic = model_terms(aiauv.arrays, q, zeta, False)
    assert kinematic.M.shape == kinematic.C.shape == kinematic.D.shape == (0, 0) and kinematic.g.shape == (0,)
    np.testing.assert_array_equal(kinematic.J, terms.J)
    np.testing.assert_array_equal(kinematic.J_dot, terms.J_dot)
    assert not BASELINES[TPIKParams].dynamics and BASELINES[OSFParams].dynamics

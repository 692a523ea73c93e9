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


def test_a_python_task_falls_back_to_the_reference_path(aiauv):
    class Wrapped(JointTask):
        def compiled(self, model):
            return None

    ctl = HierarchicalComplianceController(aiauv, [Level(CameraTask(), 0.0, 100.0), Level(Wrapped(n_joints=8), 5.0, 5.0)])
    assert not ctl.compiled
    q, zeta = random_state(aiauv, np.random.default_rng(0))
    assert np.all(np.isfinite(ctl.compute(0.0, q, zeta).tau))

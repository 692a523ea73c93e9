"""The tasks of the hierarchy (docs/controller.md §7–8): every Jacobian against finite differences of the task
value (the camera against the body twist of its pose), every analytic J̇ζ against the central difference of
J(q ⊕ ±hζ)ζ, and the sign and zero of the errors x̃ = x − x^d.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_close, fd_along, fd_body_twist, random_state
from uvms import dynamics as dyn
from uvms.control import CameraTask, JointTask, SphereDistanceTask, TaskReference
from uvms.dynamics.integrator import integrate_configuration
from uvms.spatial import Ad_inv, rotation_about_axis, transform

N_STATES = 10


@pytest.fixture(scope="module")
def states(aiauv):
    rng = np.random.default_rng(31)
    return [random_state(aiauv, rng) for _ in range(N_STATES)]


def sphere_near(q, offset=(1.2, -0.7, 0.4)) -> SphereDistanceTask:
    return SphereDistanceTask(center_m=tuple(np.asarray(q[0:3]) + np.asarray(offset)), radius_m=0.3)


def all_tasks(q):
    return [CameraTask(), JointTask(), JointTask().without(3), JointTask(name="pair", joints=(5, 2)),
            sphere_near(q)]


# --- Jacobians ----------------------------------------------------------------------------------------------
def test_camera_jacobian_is_the_body_twist_of_the_camera_pose(aiauv, states):
    """J_c ζ = the camera twist in the camera frame: log(T(−h)⁻¹T(h))/2h of frame_pose along q ⊕ tζ."""
    task = CameraTask()
    for q, zeta in states:
        twist = fd_body_twist(lambda qs: dyn.frame_pose(aiauv, qs, "camera"), q, zeta)
        assert_close(task.jacobian(aiauv, q) @ zeta, twist, 1e-6, what="J_c ζ vs FD body twist")


def test_camera_jacobian_base_block_is_the_inverse_adjoint_of_the_mount(aiauv, states):
    """§8: J_c = [Ad_{T_bc⁻¹}, J^c_arm(θ)]; depends on θ only (not on the base pose)."""
    task = CameraTask()
    for q, _ in states[:4]:
        T_bc = np.linalg.solve(dyn.frame_pose(aiauv, q, "base"), dyn.frame_pose(aiauv, q, "camera"))
        J = task.jacobian(aiauv, q)
        R_bc, p_bc = np.ascontiguousarray(T_bc[:3, :3]), np.ascontiguousarray(T_bc[:3, 3])
        assert_close(J[:, :6], Ad_inv(R_bc, p_bc), 1e-12, what="base block = Ad_{T_bc⁻¹}")
        q_moved = q.copy()
        q_moved[0:7] = [1.0, -2.0, 3.0, 0.5, 0.5, -0.5, 0.5]
        assert_close(task.jacobian(aiauv, q_moved), J, 1e-12, what="J_c independent of the base pose")


@pytest.mark.parametrize("index", [1, 2, 3, 4])
def test_jacobian_is_the_derivative_of_the_value(aiauv, states, index):
    """ẋ = Jζ for the joint and distance tasks: central difference of x(q ⊕ tζ)."""
    for q, zeta in states:
        task = all_tasks(q)[index]
        J = task.jacobian(aiauv, q)
        assert J.shape == (task.dim, aiauv.nv)
        rate = fd_along(lambda qs: task.value(aiauv, qs), q, zeta)
        assert_close(J @ zeta, rate, 1e-6, atol=1e-10, what=f"{task.name}: J ζ vs d/dt x")


@pytest.mark.parametrize("index", [0, 1, 2, 3, 4])
def test_jdot_zeta_is_the_derivative_of_the_jacobian(aiauv, states, index):
    """Analytic J̇ζ against the central difference of J(q ⊕ ±hζ)ζ."""
    for q, zeta in states:
        task = all_tasks(q)[index]
        expected = fd_along(lambda qs: task.jacobian(aiauv, qs) @ zeta, q, zeta)
        actual = task.jdot_zeta(aiauv, q, zeta)
        assert actual.shape == (task.dim,)
        assert_close(actual, expected, 1e-6, atol=1e-10, what=f"{task.name}: J̇ζ")


def test_sphere_distance_value_and_rate(aiauv, states):
    """σ = ‖p_o − p_b‖ and σ̇ = −n̂ᵀṗ_b with ṗ_b = R_b v; J̇ζ is not zero in general (the test can fail)."""
    for q, zeta in states:
        task = sphere_near(q)
        p_b = dyn.frame_pose(aiauv, q, "base")[:3, 3]
        d = np.asarray(task.center_m) - p_b
        assert task.value(aiauv, q)[0] == pytest.approx(np.linalg.norm(d), rel=1e-14)
        R_b = dyn.frame_pose(aiauv, q, "base")[:3, :3]
        sigma_dot = -(d / np.linalg.norm(d)) @ (R_b @ zeta[0:3])
        assert (task.jacobian(aiauv, q) @ zeta)[0] == pytest.approx(sigma_dot, rel=1e-12)
        assert abs(task.jdot_zeta(aiauv, q, zeta)[0]) > 1e-6
        assert np.all(task.jacobian(aiauv, q)[0, 3:] == 0.0)


def test_sphere_distance_rate_is_J_zeta(aiauv, states):
    """``rate`` is the scalar σ̇ = Jζ, used by the set-based activation test (§7)."""
    q, zeta = states[0]
    task = sphere_near(q)
    rate = task.rate(aiauv, q, zeta)
    assert isinstance(rate, float)
    assert rate == pytest.approx((task.jacobian(aiauv, q) @ zeta)[0], rel=1e-14)


def test_joint_task_selects_joint_coordinates(aiauv, states):
    q, zeta = states[0]
    task = JointTask(name="pair", joints=(5, 2))
    assert_close(task.value(aiauv, q), q[[7 + 5, 7 + 2]], 0.0)
    assert_close(task.jacobian(aiauv, q) @ zeta, zeta[[6 + 5, 6 + 2]], 0.0)
    assert np.all(task.jdot_zeta(aiauv, q, zeta) == 0.0)
    reduced = JointTask().without(4)
    assert reduced.dim == 7 and 4 not in reduced.joints
    assert np.all(reduced.jacobian(aiauv, q)[:, 6 + 4] == 0.0)
    assert_close(task.select(np.arange(8.0)), [5.0, 2.0], 0.0)
    for bad in [(0, 0), (8,), (-1,)]:
        with pytest.raises(ValueError):
            JointTask(joints=bad)


# --- errors -------------------------------------------------------------------------------------------------
def _reference_at(task, model, q):
    if isinstance(task, CameraTask):
        return TaskReference(position=dyn.frame_pose(model, q, "camera"))
    return TaskReference(position=task.value(model, q))


def test_error_is_zero_at_the_reference_and_without_one(aiauv, states):
    for q, _ in states[:4]:
        for task in all_tasks(q):
            assert np.abs(task.error(aiauv, q, _reference_at(task, aiauv, q))).max() <= 1e-12, task.name
            assert np.all(task.error(aiauv, q, None) == 0.0)
            assert np.all(task.error(aiauv, q, TaskReference(velocity=np.ones(task.dim))) == 0.0)
            assert task.error(aiauv, q, None).shape == (task.dim,)


@pytest.mark.parametrize("index", [1, 4])
def test_error_is_value_minus_reference(aiauv, states, index):
    q, _ = states[1]
    task = all_tasks(q)[index]
    x_des = task.value(aiauv, q) - 0.1
    assert_close(task.error(aiauv, q, TaskReference(position=x_des)), np.full(task.dim, 0.1), 1e-12)


def test_camera_pose_error_sign(aiauv, states):
    """x̃_c = [R_cᵀ(p_c − p_d); log(R_dᵀR_c)]: a target ahead by δp (camera frame) gives −δp, a target rotated
    by +α about a gives −αa."""
    task = CameraTask()
    q, _ = states[2]
    T = dyn.frame_pose(aiauv, q, "camera")
    dp = np.array([0.02, -0.03, 0.05])
    err = task.error(aiauv, q, TaskReference(position=T @ transform(np.eye(3), dp)))
    assert_close(err, np.concatenate([-dp, np.zeros(3)]), 1e-10, atol=1e-13)
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    alpha = np.radians(3.0)
    T_des = T @ transform(rotation_about_axis(axis, alpha), np.zeros(3))
    err = task.error(aiauv, q, TaskReference(position=T_des))
    assert_close(err, np.concatenate([np.zeros(3), -alpha * axis]), 1e-10, atol=1e-13)


def test_moving_the_camera_towards_the_target_reduces_the_error(aiauv, states):
    """ζ = −J_c⁺x̃ (a velocity that points the camera twist at the target) reduces ‖x̃_c‖; −ζ increases it.
    Exactly, d/dt ½‖x̃_c‖² = x̃_cᵀJ_cζ at any error (the property the level-1 Lyapunov function needs)."""
    task = CameraTask()
    for q, _ in states[:5]:
        T = dyn.frame_pose(aiauv, q, "camera")
        axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
        T_des = T @ transform(rotation_about_axis(axis, np.radians(30.0)), [0.2, -0.1, 0.25])
        ref = TaskReference(position=T_des)
        err = task.error(aiauv, q, ref)
        zeta = -np.linalg.pinv(task.jacobian(aiauv, q)) @ err
        before = np.linalg.norm(err)
        towards = np.linalg.norm(task.error(aiauv, integrate_configuration(q, 0.05 * zeta), ref))
        away = np.linalg.norm(task.error(aiauv, integrate_configuration(q, -0.05 * zeta), ref))
        assert towards < before < away
        rate = fd_along(lambda qs: 0.5 * task.error(aiauv, qs, ref) @ task.error(aiauv, qs, ref), q, zeta)
        assert rate == pytest.approx(err @ task.jacobian(aiauv, q) @ zeta, rel=1e-6)
        assert rate < 0.0


def test_roll_pitch_task_rates_and_its_compiled_rows(aiauv, states):
    """The attitude task: Jζ = d/dt (φ, θ) and J̇ζ = d/dt (Jζ) by central differences (away from θ = ±90°, where
    the Euler rates are singular), and the rows of the compiled ROLL_PITCH kind are the same matrices."""
    from uvms.control import RollPitchTask
    from uvms.control.compiled import roll_pitch_rows
    from uvms.spatial import quat_to_rotation

    task = RollPitchTask()
    checked = 0
    for q, zeta in states:
        roll, pitch = task.value(aiauv, q)
        if abs(pitch) > 1.2 or abs(abs(roll) - np.pi) < 0.1:  # (singular, or the roll's wrap at ±π)
            continue
        checked += 1
        J = task.jacobian(aiauv, q)
        assert J.shape == (2, aiauv.nv)
        assert_close(J @ zeta, fd_along(lambda qs: task.value(aiauv, qs), q, zeta), 1e-6, atol=1e-10,
                     what="attitude: J ζ vs d/dt x")
        assert_close(task.jdot_zeta(aiauv, q, zeta), fd_along(lambda qs: task.jacobian(aiauv, qs) @ zeta, q, zeta),
                     1e-6, atol=1e-10, what="attitude: J̇ζ")
        A, A_dot = np.zeros((2, aiauv.nv)), np.zeros((2, aiauv.nv))
        roll_pitch_rows(np.ascontiguousarray(quat_to_rotation(q[3:7])), zeta, A, A_dot, 0)
        assert_close(A, J, 1e-14, atol=1e-14, what="compiled rows")
        assert_close(A_dot @ zeta, task.jdot_zeta(aiauv, q, zeta), 1e-14, atol=1e-14, what="compiled J̇ζ")
    assert checked >= 5
    level = np.zeros(7)
    level[3] = 1.0
    assert_close(task.value(aiauv, np.concatenate([level, np.zeros(aiauv.n_joints)])), np.zeros(2), 0, atol=1e-15)

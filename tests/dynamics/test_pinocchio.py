"""Cross-check of the rigid-body dynamics against Pinocchio (an independent, trusted implementation).

With added mass, damping and restoring switched off, each packaged vehicle is an ordinary rigid floating-base
chain (the AIAUV's snake, the BlueROV2's arm with rotated joint frames), so
M, C ζ, forward dynamics, link poses and body Jacobians must match Pinocchio's CRBA, RNEA, ABA and
kinematics to round-off. The Pinocchio twin is built from the uvms description by ``uvms.model.pinocchio``
(a plain conversion: any error there shows up as a disagreement, it cannot hide one in the dynamics).
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from helpers import assert_close, random_state  # noqa: E402

from uvms import dynamics as dyn  # noqa: E402
from uvms.model.pinocchio import pinocchio_model  # noqa: E402
from uvms.model.pinocchio import to_pinocchio_configuration as to_pinocchio  # noqa: E402

N_STATES = 100
RTOL = 1e-9
NED_GRAVITY = np.array([0.0, 0.0, 9.81])


def pinocchio_twin(description, gravity=(0.0, 0.0, 0.0)):
    return pinocchio_model(description, gravity)


@pytest.fixture(scope="module")
def twin(rigid_vehicle):
    model, joint_ids = pinocchio_twin(rigid_vehicle.description)
    return model, model.createData(), joint_ids


@pytest.fixture(scope="module")
def states(rigid_vehicle):
    rng = np.random.default_rng(20240611)
    out = []
    for _ in range(N_STATES):
        q, zeta = random_state(rigid_vehicle, rng)
        out.append((q, zeta, rng.normal(0.0, 10.0, rigid_vehicle.nv)))
    return out


def test_twin_has_the_same_sizes(rigid_vehicle, twin):
    model, _, joint_ids = twin
    assert (model.nq, model.nv) == (rigid_vehicle.nq, rigid_vehicle.nv)
    assert len(joint_ids) == rigid_vehicle.n_bodies
    assert sum(i.mass for i in model.inertias) == pytest.approx(rigid_vehicle.total_mass_kg(), rel=1e-14)


def test_mass_matrix_matches_crba(rigid_vehicle, twin, states):
    model, data, _ = twin
    for q, _, _ in states:
        M_pin = pin.crba(model, data, to_pinocchio(q)).copy()
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert_close(dyn.mass_matrix(rigid_vehicle, q), M_pin, RTOL, what="M vs crba")


def test_nonlinear_effects_match_rnea(rigid_vehicle, twin, states):
    model, data, _ = twin
    zero = np.zeros(rigid_vehicle.nv)
    for q, zeta, _ in states:
        h_pin = pin.rnea(model, data, to_pinocchio(q), zeta, zero).copy()
        assert_close(dyn.nonlinear_effects(rigid_vehicle, q, zeta), h_pin, RTOL, what="h vs rnea")
        assert_close(dyn.coriolis_matrix(rigid_vehicle, q, zeta) @ zeta, h_pin, RTOL, what="C ζ vs rnea")
        assert_close(dyn.inverse_dynamics(rigid_vehicle, q, zeta, zero), h_pin, RTOL, what="inverse_dynamics")


def test_inverse_dynamics_matches_rnea_with_acceleration(rigid_vehicle, twin, states):
    model, data, _ = twin
    rng = np.random.default_rng(7)
    for q, zeta, _ in states[:20]:
        zeta_dot = rng.normal(0.0, 1.0, rigid_vehicle.nv)
        tau_pin = pin.rnea(model, data, to_pinocchio(q), zeta, zeta_dot).copy()
        assert_close(dyn.inverse_dynamics(rigid_vehicle, q, zeta, zeta_dot), tau_pin, RTOL, what="rnea(a)")


def test_forward_dynamics_matches_aba(rigid_vehicle, twin, states):
    model, data, _ = twin
    for q, zeta, tau in states:
        a_pin = pin.aba(model, data, to_pinocchio(q), zeta, tau).copy()
        assert_close(dyn.forward_dynamics(rigid_vehicle, q, zeta, tau), a_pin, RTOL, what="ζ̇ vs aba")


def test_link_poses_match_forward_kinematics(rigid_vehicle, twin, states):
    model, data, joint_ids = twin
    for q, _, _ in states:
        pin.forwardKinematics(model, data, to_pinocchio(q))
        poses = dyn.link_poses(rigid_vehicle, q)
        for b, name in enumerate(rigid_vehicle.link_names):
            T_pin = data.oMi[joint_ids[b]].homogeneous
            assert_close(dyn.frame_pose(rigid_vehicle, q, name), T_pin, RTOL, what=f"pose of {name}")
            assert_close(poses[b], T_pin, RTOL, what=f"link_poses[{b}]")
        assert_close(
            dyn.frame_pose(rigid_vehicle, q, "base"), data.oMi[joint_ids[0]].homogeneous, RTOL, what="base"
        )


def test_frame_jacobians_match_local_joint_jacobians(rigid_vehicle, twin, states):
    model, data, joint_ids = twin
    for q, zeta, _ in states:
        pin.computeJointJacobians(model, data, to_pinocchio(q))
        nu = dyn.body_velocities(rigid_vehicle, q, zeta)
        for b, name in enumerate(rigid_vehicle.link_names):
            J_pin = pin.getJointJacobian(model, data, joint_ids[b], pin.ReferenceFrame.LOCAL)
            assert_close(dyn.frame_jacobian(rigid_vehicle, q, name), J_pin, RTOL, what=f"J of {name}")
            assert_close(nu[b], J_pin @ zeta, RTOL, what=f"body twist of {name}")


def test_camera_pose_is_its_link_pose_composed_with_the_mount(rigid_vehicle, twin, states):
    model, data, joint_ids = twin
    cam = rigid_vehicle.description.camera
    T_link_cam = pin.SE3(cam.rotation, cam.position_m)
    for q, _, _ in states[:10]:
        pin.forwardKinematics(model, data, to_pinocchio(q))
        T_pin = (data.oMi[joint_ids[cam.link]] * T_link_cam).homogeneous
        assert_close(dyn.frame_pose(rigid_vehicle, q, "camera"), T_pin, RTOL, what="camera pose")


def test_restoring_is_gravity_minus_buoyancy(vehicle, states):
    """g(q) = Pinocchio's generalized gravity (NED gravity) − the generalized buoyancy force, computed by
    hand: an upward (−z in NED) force ρ∇g at each link's centre of buoyancy."""
    model_pin, joint_ids = pinocchio_twin(vehicle.description, gravity=NED_GRAVITY)
    data = model_pin.createData()
    restoring_only = vehicle.with_options(added_mass=False, damping=False)
    d = vehicle.description
    rho, g = d.fluid_density_kg_m3, d.gravity_m_s2
    worst = 0.0
    for q, _, _ in states:
        q_pin = to_pinocchio(q)
        g_gravity = pin.computeGeneralizedGravity(model_pin, data, q_pin).copy()
        pin.computeJointJacobians(model_pin, data, q_pin)
        buoyancy = np.zeros(vehicle.nv)
        for b, link in enumerate(d.links):
            R_world_link = data.oMi[joint_ids[b]].rotation
            f_link = R_world_link.T @ np.array([0.0, 0.0, -rho * link.displaced_volume_m3 * g])
            wrench = np.concatenate([f_link, np.cross(link.cob_m, f_link)])
            J = pin.getJointJacobian(model_pin, data, joint_ids[b], pin.ReferenceFrame.LOCAL)
            buoyancy += J.T @ wrench
        expected = g_gravity - buoyancy
        worst = max(worst, np.linalg.norm(expected))
        assert_close(dyn.restoring_forces(vehicle, q), expected, RTOL, what="g vs gravity − buoyancy")
        assert_close(dyn.restoring_forces(restoring_only, q), expected, RTOL, what="g, restoring-only model")
    assert worst > 1.0  # the check is not vacuous: the CG/CB offsets give restoring moments of several N m

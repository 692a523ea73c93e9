"""Physical and algorithmic properties of the full model (added mass on): symmetry and definiteness of M and
D, skew symmetry of Ṁ − 2C, ABA against CRBA + RNEA, inverse ∘ forward = identity, Jacobians against finite
differences of the poses, energy conservation and dissipation, drift with a current.

The general properties run on every packaged vehicle (the ``vehicle`` fixture: the AIAUV's cylinders and the
BlueROV2 Heavy + Alpha 5's general bodies, whose per-DOF quadratic damping the ``quadratic_drag`` variants
exercise); the straight-body checks are the AIAUV's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import PACKAGED_VEHICLES
from helpers import assert_close, base_rotation, fd_along, fd_body_twist, random_state
from hypothesis import given, settings
from hypothesis import strategies as st

from uvms import dynamics as dyn
from uvms import load_vehicle
from uvms.dynamics.integrator import integrate_configuration, rk4_step, simulate_free
from uvms.spatial import Ad_inv

N_STATES = 25
CURRENT = (0.3, -0.2, 0.1)


@pytest.fixture(scope="module")
def states(vehicle):
    rng = np.random.default_rng(99)
    return [random_state(vehicle, rng) for _ in range(N_STATES)]


def _variants(vehicle):
    return {
        "linear": vehicle,
        "quadratic_drag": vehicle.with_options(quadratic_drag=True),
        "current": vehicle.with_options(current_m_s=CURRENT),
        "quadratic_drag+current": vehicle.with_options(quadratic_drag=True, current_m_s=CURRENT),
    }


# --- mass matrix --------------------------------------------------------------------------------------------
def test_mass_matrix_symmetric_positive_definite(vehicle, states):
    for q, _ in states:
        M = dyn.mass_matrix(vehicle, q)
        assert np.abs(M - M.T).max() <= 1e-13 * np.abs(M).max()
        eig = np.linalg.eigvalsh(M)
        assert eig.min() > 1e-6 * eig.max()


def test_added_mass_makes_the_mass_matrix_heavier(vehicle, rigid_vehicle, states):
    """M − M_RB = Σ J_iᵀ M_A,i J_i is positive semi-definite and not zero."""
    for q, _ in states[:5]:
        extra = dyn.mass_matrix(vehicle, q) - dyn.mass_matrix(rigid_vehicle, q)
        eig = np.linalg.eigvalsh(0.5 * (extra + extra.T))
        assert eig.min() > -1e-10 * eig.max()
        assert eig.max() > 10.0


def test_mass_matrix_is_the_sum_of_link_inertias_through_the_jacobians(vehicle, states):
    for q, _ in states[:5]:
        expected = np.zeros((vehicle.nv, vehicle.nv))
        for link in vehicle.description.links:
            J = dyn.frame_jacobian(vehicle, q, link.name)
            expected += J.T @ (link.rigid_inertia + link.added_mass) @ J
        assert_close(dyn.mass_matrix(vehicle, q), expected, 1e-12, what="M = Σ Jᵀ M_i J")


@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_mass_matrix_spd_for_any_joint_angles(vehicle, data):
    theta = data.draw(st.lists(st.floats(-math.pi, math.pi, allow_nan=False), min_size=vehicle.n_joints,
                               max_size=vehicle.n_joints))
    q = vehicle.neutral_configuration()
    q[7:] = theta
    M = dyn.mass_matrix(vehicle, q)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
    assert np.linalg.eigvalsh(M).min() > 0.0
    np.linalg.cholesky(M)


def test_straight_vehicle_base_block_is_the_composite_inertia(aiauv):
    """At θ = 0 the base block of M is Σ Ad_iᵀ M_i Ad_i with Ad_i the twist map from the base to link i, the
    links sitting one after the other along x (offset = the parent's length)."""
    q = aiauv.neutral_configuration()
    expected = np.zeros((6, 6))
    x = 0.0
    for link in aiauv.description.links:
        X = Ad_inv(np.eye(3), np.array([x, 0.0, 0.0]))
        expected += X.T @ (link.rigid_inertia + link.added_mass) @ X
        x += link.length_m
    assert x == pytest.approx(3.37, abs=1e-12)
    M = dyn.mass_matrix(aiauv, q)
    assert_close(M[:6, :6], expected, 1e-12, what="base block")
    d = aiauv.description
    m_total = sum(link.mass_kg for link in d.links)
    a11 = sum(link.added_mass[0, 0] for link in d.links)
    a22 = sum(link.added_mass[1, 1] for link in d.links)
    assert M[0, 0] == pytest.approx(m_total + a11, rel=1e-12)
    assert M[1, 1] == pytest.approx(m_total + a22, rel=1e-12)


def test_locked_joints_base_block_at_any_angles(vehicle, states):
    """The base block is the composite inertia of the locked vehicle at any joint angles (link poses)."""
    for q, _ in states[:5]:
        T = dyn.link_poses(vehicle, q)
        T_base_inv = np.linalg.inv(T[0])
        expected = np.zeros((6, 6))
        for b, link in enumerate(vehicle.description.links):
            T_base_link = T_base_inv @ T[b]
            X = Ad_inv(np.ascontiguousarray(T_base_link[:3, :3]), np.ascontiguousarray(T_base_link[:3, 3]))
            expected += X.T @ (link.rigid_inertia + link.added_mass) @ X
        assert_close(dyn.mass_matrix(vehicle, q)[:6, :6], expected, 1e-11, what="locked base block")


# --- Coriolis -----------------------------------------------------------------------------------------------
def test_mdot_minus_2c_is_skew_symmetric(vehicle, states):
    for q, zeta in states:
        M_dot = fd_along(lambda qq: dyn.mass_matrix(vehicle, qq), q, zeta, h=1e-5)
        C = dyn.coriolis_matrix(vehicle, q, zeta)
        N = M_dot - 2.0 * C
        scale = np.linalg.norm(M_dot) + 2.0 * np.linalg.norm(C)
        assert np.linalg.norm(N + N.T) <= 1e-6 * scale, "Ṁ − 2C not skew-symmetric"
        assert abs(zeta @ N @ zeta) <= 1e-6 * scale * (zeta @ zeta)
        # the joint rates make Ṁ non-trivial (relative to M: the BlueROV2's arm is light against its vehicle)
        assert np.linalg.norm(M_dot) > 1e-3 * np.linalg.norm(dyn.mass_matrix(vehicle, q))


def test_coriolis_power_is_half_mdot(vehicle, states):
    """ζᵀCζ = ½ ζᵀṀζ: the Coriolis forces exchange energy only as M changes; with θ̇ = 0 (a rigid vehicle)
    they do no work at all, since each link's C_i(ν) = m2c(M_i, ν) is skew."""
    for q, zeta in states:
        C = dyn.coriolis_matrix(vehicle, q, zeta)
        M_dot = fd_along(lambda qq: dyn.mass_matrix(vehicle, qq), q, zeta, h=1e-5)
        assert zeta @ C @ zeta == pytest.approx(0.5 * zeta @ M_dot @ zeta, rel=1e-6, abs=1e-9)
        rigid_motion = zeta.copy()
        rigid_motion[6:] = 0.0
        C_rigid = dyn.coriolis_matrix(vehicle, q, rigid_motion)
        power = rigid_motion @ C_rigid @ rigid_motion
        assert abs(power) <= 1e-10 * np.linalg.norm(C_rigid) * (rigid_motion @ rigid_motion)


def test_coriolis_is_linear_in_the_velocity_for_the_rigid_part(rigid_vehicle, states):
    """C(ζ)ζ is quadratic in ζ: h(2ζ) = 4 h(ζ) with damping and restoring off."""
    for q, zeta in states[:5]:
        h1 = dyn.nonlinear_effects(rigid_vehicle, q, zeta)
        assert_close(dyn.nonlinear_effects(rigid_vehicle, q, 2.0 * zeta), 4.0 * h1, 1e-12, what="h(2ζ)")


# --- damping ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("quadratic", [False, True])
def test_damping_symmetric_positive_definite_and_dissipative(vehicle, states, quadratic):
    model = vehicle.with_options(quadratic_drag=quadratic)
    rng = np.random.default_rng(5)
    for q, zeta in states:
        D = dyn.damping_matrix(model, q, zeta)
        assert np.abs(D - D.T).max() <= 1e-12 * np.abs(D).max()
        eig = np.linalg.eigvalsh(D)
        assert eig.min() >= -1e-12 * eig.max()
        assert zeta @ D @ zeta > 0.0
        other = rng.normal(size=model.nv)
        assert other @ D @ other > 0.0


def test_quadratic_drag_adds_to_linear_damping(vehicle, states):
    quad = vehicle.with_options(quadratic_drag=True)
    for q, zeta in states[:5]:
        extra = dyn.damping_matrix(quad, q, zeta) - dyn.damping_matrix(vehicle, q, zeta)
        eig = np.linalg.eigvalsh(extra)
        assert eig.min() >= -1e-10 * eig.max() and eig.max() > 1.0
        # quadratic drag grows with the speed: D(2ζ) − D_linear = 2 (D(ζ) − D_linear)
        extra2 = dyn.damping_matrix(quad, q, 2 * zeta) - dyn.damping_matrix(vehicle, q, 2 * zeta)
        assert_close(extra2, 2.0 * extra, 1e-10, what="quadratic part scales with |ζ|")


# --- forward and inverse dynamics ---------------------------------------------------------------------------
def _relative(model, q, zeta):
    zr = zeta.copy()
    zr[0:3] -= base_rotation(q).T @ np.asarray(model.current_m_s)
    return zr


@pytest.mark.parametrize("variant", ["linear", "quadratic_drag", "current", "quadratic_drag+current"])
def test_aba_equals_crba_plus_rnea(vehicle, states, variant):
    """ζ̇ (ABA) = M⁻¹(τ − Cζ_r − Dζ_r − g) − [ω × R_bᵀv_c; 0] from the assembled matrices (ζ_r relative)."""
    model = _variants(vehicle)[variant]
    rng = np.random.default_rng(17)
    for q, zeta in states:
        tau = rng.normal(0.0, 20.0, model.nv)
        M, C, D, g = dyn.dynamics_terms(model, q, zeta)
        zr = _relative(model, q, zeta)
        expected = np.linalg.solve(M, tau - C @ zr - D @ zr - g)
        expected[0:3] -= np.cross(zeta[3:6], zeta[0:3] - zr[0:3])
        assert_close(
            dyn.forward_dynamics(model, q, zeta, tau), expected, 1e-9, what=f"ABA vs CRBA ({variant})"
        )
        # RNEA at ζ̇ = 0 (so ζ̇_r = [ω × R_bᵀv_c; 0]) is the bias of the assembled terms
        h = dyn.nonlinear_effects(model, q, zeta)
        h_expected = (
            C @ zr
            + D @ zr
            + g
            + M @ np.concatenate([np.cross(zeta[3:6], zeta[0:3] - zr[0:3]), np.zeros(model.nv - 3)])
        )
        assert_close(h, h_expected, 1e-9, what=f"RNEA bias ({variant})")


@pytest.mark.parametrize("variant", ["linear", "quadratic_drag", "current", "quadratic_drag+current"])
def test_inverse_of_forward_dynamics_is_identity(vehicle, states, variant):
    model = _variants(vehicle)[variant]
    rng = np.random.default_rng(23)
    for q, zeta in states:
        tau = rng.normal(0.0, 20.0, model.nv)
        zeta_dot = dyn.forward_dynamics(model, q, zeta, tau)
        assert_close(dyn.inverse_dynamics(model, q, zeta, zeta_dot), tau, 1e-9, what=f"ID(FD(τ)) ({variant})")


def test_external_force_adds_to_tau(vehicle, states):
    rng = np.random.default_rng(3)
    for q, zeta in states[:5]:
        tau, ext = rng.normal(0, 10, vehicle.nv), rng.normal(0, 10, vehicle.nv)
        assert_close(
            dyn.forward_dynamics(vehicle, q, zeta, tau, ext),
            dyn.forward_dynamics(vehicle, q, zeta, tau + ext),
            1e-14,
            what="τ_ext",
        )


# --- Jacobians against finite differences of the poses ------------------------------------------------------
def test_frame_jacobians_match_pose_finite_differences(vehicle, states):
    frames = vehicle.frame_names
    for q, zeta in states[:10]:
        for frame in frames:
            J = dyn.frame_jacobian(vehicle, q, frame)
            twist_fd = fd_body_twist(
                lambda qq, frame=frame: dyn.frame_pose(vehicle, qq, frame), q, zeta, h=1e-5
            )
            assert_close(J @ zeta, twist_fd, 1e-6, atol=1e-9, what=f"J ζ of {frame}")


def test_body_velocities_are_link_jacobians_times_zeta(vehicle, states):
    for q, zeta in states[:5]:
        nu = dyn.body_velocities(vehicle, q, zeta)
        for b, name in enumerate(vehicle.link_names):
            assert_close(nu[b], dyn.frame_jacobian(vehicle, q, name) @ zeta, 1e-12, what=name)


def test_integrate_configuration_moves_along_the_base_twist(vehicle, states):
    """The perturbation used above: q ⊕ δ has p = p + R δ_p, R = R exp(S(δ_φ)), θ = θ + δ_θ, unit norm."""
    for q, zeta in states[:3]:
        q2 = integrate_configuration(q, 1e-3 * zeta)
        assert np.linalg.norm(q2[3:7]) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(q2[7:], q[7:] + 1e-3 * zeta[6:], rtol=0, atol=1e-15)
        np.testing.assert_allclose(
            q2[0:3], q[0:3] + base_rotation(q) @ (1e-3 * zeta[0:3]), rtol=0, atol=1e-14
        )


# --- energy -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", PACKAGED_VEHICLES)
def test_kinetic_energy_is_conserved_without_damping_and_restoring(rng, name):
    """Added mass on, damping and restoring off, τ = 0: 20 s of RK4 at 1 ms keep ½ζᵀMζ within 1e-6.

    The initial velocity is random_state's scaled by 1/2 (σ = 0.25): at σ = 0.5 this seed's free chain whips
    its short joint links up to 30 rad/s, where RK4 at 1 ms alone loses about 1e-6 of the energy."""
    model = load_vehicle(name, damping=False, restoring=False)
    q, zeta = random_state(model, rng)
    zeta *= 0.5
    E0 = dyn.kinetic_energy(model, q, zeta)
    q1, zeta1 = simulate_free(model, q, zeta, np.zeros(model.nv), 1e-3, 20_000)
    assert np.abs(zeta1 - zeta).max() > 0.05  # the state moved
    assert dyn.kinetic_energy(model, q1, zeta1) == pytest.approx(E0, rel=1e-6)


@pytest.mark.parametrize("name", PACKAGED_VEHICLES)
def test_energy_error_converges_at_fourth_order(rng, name):
    """Over 1 s the RK4 energy error falls by about 2⁴ per halving of the step: the vector field is exactly
    conservative, so what is left is the integrator's error."""
    model = load_vehicle(name, damping=False, restoring=False)
    q, zeta = random_state(model, rng)
    E0 = dyn.kinetic_energy(model, q, zeta)
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        q1, zeta1 = simulate_free(model, q, zeta, np.zeros(model.nv), dt, int(round(1.0 / dt)))
        errors.append(abs(dyn.kinetic_energy(model, q1, zeta1) / E0 - 1.0))
    assert errors[2] < 1e-8
    assert errors[0] / errors[1] > 8.0 and errors[1] / errors[2] > 8.0, errors


@pytest.mark.parametrize("name", PACKAGED_VEHICLES)
@pytest.mark.parametrize("quadratic", [False, True])
def test_damping_never_increases_kinetic_energy(rng, quadratic, name):
    model = load_vehicle(name, restoring=False, quadratic_drag=quadratic)
    q, zeta = random_state(model, rng)
    tau = np.zeros(model.nv)
    energies = [dyn.kinetic_energy(model, q, zeta)]
    for _ in range(2000):
        q, zeta = rk4_step(model, q, zeta, tau, 1e-3)
        energies.append(dyn.kinetic_energy(model, q, zeta))
    E = np.array(energies)
    assert np.all(np.diff(E) <= 1e-12 * E[:-1]), f"largest step increase {np.diff(E).max():.3e}"
    assert E[-1] < 0.9 * E[0]


# --- ocean current ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("direction", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1), (1, -2, 0.5)])
def test_vehicle_at_rest_is_pushed_along_the_current(direction):
    current = 0.2 * np.asarray(direction, float) / np.linalg.norm(direction)
    model = load_vehicle("aiauv", current_m_s=tuple(current))
    q = model.neutral_configuration()
    q[0:3] = (1.0, -2.0, 3.0)
    zeta_dot = dyn.forward_dynamics(model, q, np.zeros(model.nv), np.zeros(model.nv))
    still = load_vehicle("aiauv")
    assert np.abs(dyn.forward_dynamics(still, q, np.zeros(model.nv), np.zeros(model.nv))).max() == 0.0
    a_world = base_rotation(q) @ zeta_dot[0:3]
    cos = a_world @ current / (np.linalg.norm(a_world) * np.linalg.norm(current))
    assert cos > 0.5
    if np.count_nonzero(direction) == 1:
        assert cos > 0.99


def test_vehicle_drifts_with_the_current():
    current = np.array([0.2, 0.1, -0.05])
    current *= 0.2 / np.linalg.norm(current)
    model = load_vehicle("aiauv", restoring=False, current_m_s=tuple(current))
    q = model.neutral_configuration()
    q1, zeta1 = simulate_free(model, q, np.zeros(model.nv), np.zeros(model.nv), 5e-3, 16_000)  # 80 s
    v_world = base_rotation(q1) @ zeta1[0:3]
    assert np.linalg.norm(v_world - current) < 0.05 * np.linalg.norm(current)
    assert np.abs(zeta1[3:]).max() < 0.05 * np.linalg.norm(current)

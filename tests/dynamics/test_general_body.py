"""A general rigid-body link against Fossen's model of a rigid body (Fossen 2021, chs. 3 and 6), written out here:
M = M_RB + M_A, C(ν) = m2c(M, ν), damping D_L ν + diag(d)|ν|ν at the fluid-relative twist ν_r = ν − [R_bᵀ v_c; 0],
g(η) from the weight at the CG and the buoyancy at the CB; the per-DOF quadratic damping only with
``quadratic_drag``; and on the BlueROV2 with its arm, the quadratic part of the bias is Σ J_iᵀ diag(d_i)|ν_i|ν_i
over the links' own twists."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import assert_close, base_rotation, random_quaternion

from uvms import dynamics as dyn
from uvms import load_vehicle

RHO, G = 1026.0, 9.81
MASS, VOLUME = 12.0, 0.0118
COG, COB = np.array([0.01, -0.02, 0.03]), np.array([0.0, 0.0, -0.01])
INERTIA = np.array([[0.3, 0.01, 0.0], [0.01, 0.35, 0.02], [0.0, 0.02, 0.4]])
ADDED = np.diag([6.0, 7.0, 18.0, 0.2, 0.15, 0.22])
ADDED[1, 5] = ADDED[5, 1] = 0.3
LINEAR = np.diag([13.7, 2.0, 33.0, 0.5, 0.8, 0.3])
LINEAR[0, 4] = 0.4  # need not be symmetric, only dissipative
QUADRATIC = np.array([141.0, 217.0, 190.0, 1.192, 0.470, 1.5])


def _matrix(a) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in a) + "]"


BODY_TOML = f"""
name = "body"
fluid_density_kg_m3 = {RHO}
gravity_m_s2 = {G}
hull = "none"

[[links]]
name = "hull"
kind = "body"
mass_kg = {MASS}
cog_m = {COG.tolist()}
inertia_cog_kg_m2 = {_matrix(INERTIA)}
displaced_volume_m3 = {VOLUME}
cob_m = {COB.tolist()}
added_mass = {_matrix(ADDED)}
linear_damping = {_matrix(LINEAR)}
quadratic_damping = {QUADRATIC.tolist()}
"""


def S(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def m2c(M, nu):
    """Fossen's C(ν) of a 6×6 inertia (PythonVehicleSimulator's m2c)."""
    M = 0.5 * (M + M.T)
    p = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    h = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -S(p)
    C[3:, :3] = -S(p)
    C[3:, 3:] = -S(h)
    return C


def fossen_bias(q, nu, current, quadratic):
    M_RB = np.zeros((6, 6))
    M_RB[:3, :3] = MASS * np.eye(3)
    M_RB[:3, 3:] = -MASS * S(COG)
    M_RB[3:, :3] = MASS * S(COG)
    M_RB[3:, 3:] = INERTIA - MASS * S(COG) @ S(COG)
    M = M_RB + ADDED
    R = base_rotation(q)
    nu_r = nu.copy()
    nu_r[:3] -= R.T @ np.asarray(current)
    damping = LINEAR @ nu_r + (QUADRATIC * np.abs(nu_r) * nu_r if quadratic else 0.0)
    down = R.T @ np.array([0.0, 0.0, 1.0])
    weight, buoyancy = MASS * G * down, RHO * VOLUME * G * down
    g = -np.concatenate([weight - buoyancy, np.cross(COG, weight) - np.cross(COB, buoyancy)])
    # the current is constant: ν̇_r = ν̇ + [ω × R_bᵀ v_c; 0], so at ν̇ = 0 the inertia sees that acceleration
    a_r = np.concatenate([np.cross(nu[3:], nu[:3] - nu_r[:3]), np.zeros(3)])
    return M @ a_r + m2c(M, nu_r) @ nu_r + damping + g, M


@pytest.fixture(scope="module")
def body_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("body") / "body.toml"
    path.write_text(BODY_TOML)
    return path


@pytest.mark.parametrize("current", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.1)])
@pytest.mark.parametrize("quadratic", [False, True])
def test_general_body_is_fossens_rigid_body(body_file, quadratic, current):
    model = load_vehicle(body_file, quadratic_drag=quadratic, current_m_s=current)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = np.concatenate([rng.uniform(-3, 3, 3), random_quaternion(rng)])
        nu = rng.normal(0.0, 0.6, 6)
        expected, M = fossen_bias(q, nu, current, quadratic)
        assert_close(dyn.mass_matrix(model, q), M, 1e-13, what="M")
        assert_close(dyn.nonlinear_effects(model, q, nu), expected, 1e-12, what="h")
        tau = rng.normal(0.0, 30.0, 6)
        assert_close(dyn.forward_dynamics(model, q, nu, tau), np.linalg.solve(M, tau - expected), 1e-10,
                     what="ν̇")


def test_quadratic_damping_of_every_link_acts_at_its_own_twist():
    """BlueROV2 + arm: h(quadratic) − h(linear) = Σ_i J_iᵀ diag(d_i) |ν_i| ν_i, ν_i the link's fluid-relative twist."""
    current = (0.2, 0.1, 0.0)
    linear = load_vehicle("bluerov2-heavy-alpha5", current_m_s=current)
    quad = linear.with_options(quadratic_drag=True)
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = linear.neutral_configuration()
        q[3:7] = random_quaternion(rng)
        q[7:] = rng.uniform(0.0, 3.0, linear.n_joints)
        zeta = rng.normal(0.0, 0.5, linear.nv)
        zeta_r = dyn.relative_velocity(linear, q, zeta)
        expected = np.zeros(linear.nv)
        for link, nu in zip(linear.description.links, dyn.body_velocities(linear, q, zeta_r)):
            J = dyn.frame_jacobian(linear, q, link.name)
            expected += J.T @ (link.quadratic_damping * np.abs(nu) * nu)
        assert np.abs(expected).max() > 1.0
        assert_close(dyn.nonlinear_effects(quad, q, zeta) - dyn.nonlinear_effects(linear, q, zeta), expected, 1e-10,
                     what="quadratic damping")

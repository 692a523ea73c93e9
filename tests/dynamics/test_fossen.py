"""A single free cylinder against Fossen's 6-DOF equations of motion (Handbook 2021, eqs. 3.44, 6.43, 4.6).

The textbook model is written out here, independently of uvms: M = M_RB + M_A with M_RB = Hᵀ(r_g) M_CG H(r_g),
the strip-theory M_A and linear damping integrated over the length by Gauss quadrature, C(ν) = m2c(M, ν),
g(η) from the weight at the CG and the buoyancy at the CB, and ν̇ = M⁻¹(τ − C(ν)ν − Dν − g(η)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import assert_close, base_rotation, random_quaternion

from uvms import dynamics as dyn
from uvms import load_vehicle

L, R_HULL, RHO, G = 0.8, 0.09, 1026.0, 9.81
MASS = 21.5  # a little heavier than the 20.9 kg it displaces, so the net weight is not zero
COG = np.array([0.2, 0.01, 0.03])
C_A, ALPHA, C_L = 1.0, 0.2, 0.1

CYLINDER_TOML = f"""
name = "cylinder"
fluid_density_kg_m3 = {RHO}
gravity_m_s2 = {G}

[[links]]
name = "hull"
length_m = {L}
radius_m = {R_HULL}
mass_kg = {MASS}
cog_m = [{COG[0]}, {COG[1]}, {COG[2]}]
"""


# --- Fossen's kernels (PythonVehicleSimulator gnc.py, restated) ---------------------------------------------
def Smtrx(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def Hmtrx(r):
    H = np.eye(6)
    H[0:3, 3:6] = Smtrx(r).T
    return H


def m2c(M, nu):
    M = 0.5 * (M + M.T)
    M11, M12, M21, M22 = M[0:3, 0:3], M[0:3, 3:6], M[3:6, 0:3], M[3:6, 3:6]
    nu1, nu2 = nu[0:3], nu[3:6]
    dt_dnu1 = M11 @ nu1 + M12 @ nu2
    dt_dnu2 = M21 @ nu1 + M22 @ nu2
    C = np.zeros((6, 6))
    C[0:3, 3:6] = -Smtrx(dt_dnu1)
    C[3:6, 0:3] = -Smtrx(dt_dnu1)
    C[3:6, 3:6] = -Smtrx(dt_dnu2)
    return C


def strip_integral(per_length: float) -> np.ndarray:
    """∫₀ᴸ Bᵀ (per_length) B dx with B(x) ν = (v + x r, w − x q), the sectional velocity (sway, heave)."""
    xs, ws = np.polynomial.legendre.leggauss(4)
    out = np.zeros((6, 6))
    for xi, wi in zip(xs, ws, strict=True):
        x = 0.5 * L * (xi + 1.0)
        B = np.zeros((2, 6))
        B[0, 1], B[0, 5] = 1.0, x
        B[1, 2], B[1, 4] = 1.0, -x
        out += 0.5 * L * wi * per_length * B.T @ B
    return out


def fossen_model():
    """(M, D, W, B, r_g, r_b) of the cylinder about its origin (proximal end), by the textbook formulas."""
    I_cg = np.diag(
        [MASS * R_HULL**2 / 2, MASS * (3 * R_HULL**2 + L**2) / 12, MASS * (3 * R_HULL**2 + L**2) / 12]
    )
    M_cg = np.zeros((6, 6))
    M_cg[0:3, 0:3] = MASS * np.eye(3)
    M_cg[3:6, 3:6] = I_cg
    H = Hmtrx(COG)
    M_rb = H.T @ M_cg @ H
    m_a = C_A * RHO * math.pi * R_HULL**2  # sectional added mass [kg/m]
    M_a = strip_integral(m_a)
    M_a[0, 0] = ALPHA * m_a * L
    c = RHO * R_HULL * L * C_L  # docs/vehicle-model.md row 12
    D = strip_integral(c / L)
    D[0, 0] = 0.1 * c
    D[3, 3] = 0.1 * c * R_HULL**2
    volume = math.pi * R_HULL**2 * L
    return M_rb + M_a, D, MASS * G, RHO * volume * G, COG, np.array([L / 2, 0.0, 0.0])


def gvect(R, W, B, r_g, r_b):
    """Fossen eq. 4.6 (NED): g(η) = −[Rᵀ(f_g + f_b); r_g × Rᵀf_g + r_b × Rᵀf_b]."""
    f_g = R.T @ np.array([0.0, 0.0, W])
    f_b = R.T @ np.array([0.0, 0.0, -B])
    return -np.concatenate([f_g + f_b, np.cross(r_g, f_g) + np.cross(r_b, f_b)])


def fossen_nu_dot(q, nu, tau, current=(0.0, 0.0, 0.0)):
    """ν̇ in a constant irrotational current (Fossen §10.3): ν_r = ν − [Rᵀv_c; 0], ν̇ = ν̇_r − [ω × Rᵀv_c; 0]."""
    M, D, W, B, r_g, r_b = fossen_model()
    R = base_rotation(q)
    nu_c = R.T @ np.asarray(current, dtype=float)
    nu_r = nu - np.concatenate([nu_c, np.zeros(3)])
    nu_r_dot = np.linalg.solve(M, tau - m2c(M, nu_r) @ nu_r - D @ nu_r - gvect(R, W, B, r_g, r_b))
    return nu_r_dot - np.concatenate([np.cross(nu[3:6], nu_c), np.zeros(3)])


# --- tests --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cylinder_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("cylinder") / "cylinder.toml"
    path.write_text(CYLINDER_TOML)
    return path


@pytest.fixture(scope="module")
def cylinder(cylinder_path):
    return load_vehicle(cylinder_path)


def random_body_states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.concatenate([rng.uniform(-5, 5, 3), random_quaternion(rng)])
        yield q, rng.normal(0.0, 0.5, 6), rng.normal(0.0, 20.0, 6)


def test_cylinder_loads_as_one_free_body(cylinder):
    assert (cylinder.n_bodies, cylinder.nq, cylinder.nv, cylinder.n_thrusters) == (1, 7, 6, 0)
    assert cylinder.description.links[0].mass_kg == MASS


def test_terms_match_fossen(cylinder):
    M, D, W, B, r_g, r_b = fossen_model()
    for q, nu, _ in random_body_states(50, 11):
        M_u, C_u, D_u, g_u = dyn.dynamics_terms(cylinder, q, nu)
        assert_close(M_u, M, 1e-12, what="M = M_RB + M_A")
        assert_close(C_u, m2c(M, nu), 1e-10, what="C = m2c(M, ν)")
        assert_close(D_u, D, 1e-12, what="D")
        assert_close(g_u, gvect(base_rotation(q), W, B, r_g, r_b), 1e-10, what="g(η)")


def test_forward_dynamics_matches_fossen(cylinder):
    for q, nu, tau in random_body_states(50, 12):
        assert_close(dyn.forward_dynamics(cylinder, q, nu, tau), fossen_nu_dot(q, nu, tau), 1e-10, what="ν̇")


def test_forward_dynamics_in_a_current_matches_fossen(cylinder):
    current = np.array([0.3, -0.2, 0.1])
    flowing = cylinder.with_options(current_m_s=tuple(current))
    for q, nu, tau in random_body_states(50, 13):
        expected = fossen_nu_dot(q, nu, tau, current)
        assert_close(dyn.forward_dynamics(flowing, q, nu, tau), expected, 1e-10, what="ν̇ with current")


def test_single_body_coriolis_does_no_work(cylinder):
    """For one body C(ν) = m2c(M, ν) is skew-symmetric: νᵀC(ν)ν = 0 and C + Cᵀ = 0."""
    for q, nu, _ in random_body_states(20, 14):
        C = dyn.coriolis_matrix(cylinder, q, nu)
        assert np.abs(C + C.T).max() <= 1e-12 * np.abs(C).max()
        assert abs(nu @ C @ nu) <= 1e-12 * np.linalg.norm(C) * (nu @ nu)

"""Hydrostatics of the neutrally buoyant AIAUV: equilibrium at rest, passive righting in roll and pitch,
and the work the restoring forces do (none for horizontal translations and rotations about the vertical)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import base_rotation, random_configuration, random_state

from uvms import dynamics as dyn
from uvms.dynamics.integrator import simulate_free
from uvms.spatial import rotation_to_rpy, rpy_to_quat


def base_rpy_deg(model, q):
    return np.degrees(rotation_to_rpy(dyn.frame_pose(model, q, "base")[:3, :3]))


def test_masses_are_neutral_and_cg_below_cb(aiauv):
    for link in aiauv.description.links:
        assert link.mass_kg == pytest.approx(
            aiauv.description.fluid_density_kg_m3 * link.displaced_volume_m3, rel=1e-14
        )
        assert link.cog_m[2] - link.cob_m[2] in (
            pytest.approx(0.0, abs=1e-15),
            pytest.approx(0.02, abs=1e-15),
        )
    assert sum(link.cog_m[2] - link.cob_m[2] == pytest.approx(0.02) for link in aiauv.description.links) == 5


def test_level_straight_vehicle_at_rest_stays_at_rest(aiauv):
    q = aiauv.neutral_configuration()
    q[0:3] = (3.0, -1.0, 20.0)
    q[3:7] = rpy_to_quat(0.0, 0.0, 1.1)  # any heading
    zero = np.zeros(aiauv.nv)
    np.testing.assert_allclose(dyn.restoring_forces(aiauv, q), 0.0, rtol=0, atol=1e-12)
    assert np.abs(dyn.forward_dynamics(aiauv, q, zero, zero)).max() < 1e-12
    q1, zeta1 = simulate_free(aiauv, q, zero, zero, 1e-3, 10_000)  # 10 s
    assert np.abs(zeta1).max() < 1e-9
    assert np.abs(q1 - q).max() < 1e-9


def test_tilted_vehicle_feels_the_righting_moment(aiauv):
    """The counterpart of the test above: with the CG z_g below the CB and neutral links, a straight vehicle
    tilted by φ in roll (or pitch) feels the couple Σ m_i g z_g,i sin φ. g is on the left-hand side of the
    dynamics, so g[3] > 0 for a positive roll means a negative, righting, roll moment."""
    d = aiauv.description
    couple = [link.mass_kg * d.gravity_m_s2 * (link.cog_m[2] - link.cob_m[2]) for link in d.links]
    stiffness = sum(couple)
    assert stiffness == pytest.approx(0.02 * 9.81 * sum(link.mass_kg for link in d.links[::2]), rel=1e-12)
    for k, axis in ((0, 3), (1, 4)):
        for angle in (math.radians(20.0), math.radians(-7.0)):
            rpy = [0.0, 0.0, 0.3]
            rpy[k] = angle
            q = aiauv.neutral_configuration()
            q[3:7] = rpy_to_quat(*rpy)
            g = dyn.restoring_forces(aiauv, q)
            expected = np.zeros(aiauv.nv)
            expected[axis] = stiffness * math.sin(angle)
            if axis == 4:  # each pitch joint (axis y) carries the couples of the links beyond it
                for joint in d.joints:
                    if joint.axis[1] == 1.0:
                        expected[5 + joint.child] = sum(couple[joint.child :]) * math.sin(angle)
            np.testing.assert_allclose(g, expected, rtol=0, atol=1e-12 * stiffness)


@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_tilted_vehicle_rights_itself(aiauv, axis):
    """Released at 20° of roll (or pitch) with free joints, the damped vehicle returns to level: after 60 s
    the angle is below 2°, and the largest |angle| in each 10 s window decreases window after window."""
    k = {"roll": 0, "pitch": 1}[axis]
    angles = [0.0, 0.0, 0.0]
    angles[k] = math.radians(20.0)
    q = aiauv.neutral_configuration()
    q[3:7] = rpy_to_quat(*angles)
    zeta = np.zeros(aiauv.nv)
    tau = np.zeros(aiauv.nv)
    dt, per_sample = 5e-3, 10  # a sample every 0.05 s
    history = []
    for _ in range(1200):  # 60 s
        q, zeta = simulate_free(aiauv, q, zeta, tau, dt, per_sample)
        history.append(base_rpy_deg(aiauv, q)[k])
    history = np.abs(np.array(history))
    envelope = history.reshape(6, 200).max(axis=1)
    assert history[-1] < 2.0, f"{axis} after 60 s: {history[-1]:.2f}°"
    assert np.all(np.diff(envelope) < 0.0), f"{axis} envelope per 10 s: {envelope.round(2)}"
    assert envelope[0] > 15.0  # it did start tilted
    assert envelope[-1] < envelope[0] / 4


def test_restoring_zero_at_level_straight_configuration(aiauv):
    q = aiauv.neutral_configuration()
    np.testing.assert_array_equal(dyn.restoring_forces(aiauv, q), np.zeros(aiauv.nv))


@pytest.mark.parametrize("yaw", np.linspace(-math.pi, math.pi, 9))
def test_no_restoring_moment_about_the_vertical(aiauv, yaw):
    """g[5] == 0 for a level base at any yaw (and any joint angles): rotating about the vertical changes no
    potential energy."""
    rng = np.random.default_rng(int(1000 * (yaw + 4)))
    q = random_configuration(aiauv, rng)
    q[3:7] = rpy_to_quat(0.0, 0.0, yaw)
    g = dyn.restoring_forces(aiauv, q)
    assert np.abs(g).max() > 0.1  # the bent vehicle does feel restoring forces ...
    assert abs(g[5]) <= 1e-12 * np.abs(g).max()  # ... but none about the vertical


def test_restoring_does_no_work_on_rotations_about_the_vertical_or_horizontal_translations(aiauv):
    """For any attitude: ζ = [0; R_bᵀe_z; 0] (a rotation about the world vertical) and horizontal translations
    ζ = [R_bᵀe_x; 0; 0], [R_bᵀe_y; 0; 0] get gᵀζ = 0; a neutral vehicle also feels no net vertical force."""
    rng = np.random.default_rng(8)
    for _ in range(20):
        q, _ = random_state(aiauv, rng)
        g = dyn.restoring_forces(aiauv, q)
        R = base_rotation(q)
        scale = np.abs(g).max()
        assert scale > 0.1
        assert abs(g[3:6] @ (R.T @ np.array([0.0, 0.0, 1.0]))) <= 1e-12 * scale
        for e in np.eye(3):
            assert abs(g[0:3] @ (R.T @ e)) <= 1e-12 * scale

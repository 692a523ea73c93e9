"""The distance's Jacobian row and J̇ζ on the 14-DOF AIAUV, for each vehicle-shape kind on several links against
each environment kind: J ζ against the central difference of d(q ⊕ tζ), J̇ζ against that of J(q ⊕ tζ) ζ, J̇ as a
row against that of J(q ⊕ tζ) (and J̇ ζ = J̇ζ), and J and J̇ζ of two spheres against the body Jacobians of
uvms.dynamics (an independent path)."""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from geometry_reference import random_rotation
from helpers import fd_along, random_state

from uvms import dynamics as dyn
from uvms.errors import ConfigError
from uvms.geometry import DistanceQuery, shape_distance
from uvms.geometry import narrow as N
from uvms.geometry.api import _world_contact
from uvms.model.shapes import Box, Capsule, Cone, PlacedShape, Plane, Sphere, pack_shapes

LINKS = (0, 2, 5, 8)
N_STATES = 5
VEHICLE_SHAPES = {"sphere": Sphere(0.12), "capsule": Capsule(0.09, 0.25), "box": Box((0.2, 0.1, 0.08))}
ENVIRONMENT_KINDS = ("sphere", "capsule", "box", "plane", "cone")


@pytest.fixture(scope="module")
def states(aiauv):
    rng = np.random.default_rng(41)
    return [random_state(aiauv, rng) for _ in range(N_STATES)]


def vehicle_shape(kind, link, rng) -> PlacedShape:
    return PlacedShape(f"{kind}@{link}", VEHICLE_SHAPES[kind], link, random_rotation(rng),
                       (rng.uniform(0.0, 0.3), *rng.uniform(-0.05, 0.05, 2)))


def world_pose(model, q, placed: PlacedShape):
    T = dyn.link_poses(model, q)[placed.link]
    return T[:3, :3] @ placed.rotation, T[:3, :3] @ placed.position_m + T[:3, 3]


def environment_near(kind, model, q, placed, rng) -> PlacedShape:
    """An environment shape from a little overlapping to about 0.4 m away from the vehicle shape."""
    _, centre = world_pose(model, q, placed)
    R = random_rotation(rng)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    reach = placed.shape.bounding_radius_m()
    if kind == "plane":
        return PlacedShape("env", Plane(), None, R, centre - R[:, 2] * rng.uniform(-0.5 * reach, 1.5 * reach))
    if kind == "cone":
        cone = Cone(0.2, 0.9, 0.8, 0.02)
        # the vehicle shape's centre anywhere around the funnel, from its seat to beyond its mouth, but not on the
        # axis (the distance has a ridge there, where finite differences mean nothing)
        local = np.array([rng.uniform(-0.2, 1.0), rng.uniform(0.05, 1.1), 0.0])
        return PlacedShape("env", cone, None, R, centre - R @ local)
    shape = {"sphere": Sphere(0.3), "capsule": Capsule(0.15, 0.4), "box": Box((0.3, 0.2, 0.4))}[kind]
    distance = (reach + shape.bounding_radius_m()) * rng.uniform(0.3, 1.4)
    return PlacedShape("env", shape, None, R, centre + u * distance)


def features(model, q, placed, env):
    """(vehicle directions, environment directions, core witness and normal, ρ) of the pair at q (to spot feature
    switches)."""
    R, p = world_pose(model, q, placed)
    in_world = PlacedShape("v", placed.shape, None, R, p)
    *_, c = _world_contact(np.concatenate([pack_shapes([in_world]), pack_shapes([env])]))
    return int(c[N.COUNT_V]), int(c[N.COUNT_E]), np.concatenate([c[N.X_V:N.X_V + 3], c[N.N:N.N + 3]]), c[N.RHO]


def fd_richardson(fun, q, zeta, h=2e-5):
    """The central difference along q ⊕ tζ, Richardson-extrapolated ((4 D(h/2) − D(h)) / 3, error O(h⁴)): near a
    contact of small ρ the third derivative grows like 1/ρ², which the plain O(h²) difference does not resolve."""
    return (4.0 * fd_along(fun, q, zeta, h / 2) - fd_along(fun, q, zeta, h)) / 3.0


def same_features(model, q, zeta, placed, env, h=2e-5) -> bool:
    """False if the touching features change within ±h along ζ (the steps of fd_richardson), or a capsule's axis
    pierces a funnel's wall (ψ = 0: the distance saturates there, see uvms.geometry.narrow)."""
    from uvms.dynamics.integrator import integrate_configuration

    centre = features(model, q, placed, env)
    if isinstance(env.shape, Cone) and centre[3] < 1e-9:
        return False
    for step in (-h, -0.5 * h, 0.5 * h, h):
        moved = features(model, integrate_configuration(q, step * zeta), placed, env)
        if moved[:2] != centre[:2] or np.linalg.norm(moved[2] - centre[2]) > 1e-3:
            return False
    return True


# the feature classes (apart or overlapping, vehicle directions, environment directions) each pair must be checked
# in: a point (0), a line (1) or a face (2) on each side; "in" means the cores overlap (ρ < 0)
REQUIRED = {
    ("sphere", "sphere"): {("out", 0, 0)},
    ("sphere", "capsule"): {("out", 0, 0), ("out", 0, 1)},
    ("sphere", "box"): {("out", 0, 0), ("out", 0, 1), ("out", 0, 2), ("in", 0, 2)},
    ("sphere", "plane"): {("out", 0, 2), ("in", 0, 2)},
    ("sphere", "cone"): {("out", 0, 1), ("out", 0, 2)},
    ("capsule", "sphere"): {("out", 0, 0), ("out", 1, 0)},
    ("capsule", "capsule"): {("out", 0, 0), ("out", 0, 1), ("out", 1, 0), ("out", 1, 1)},
    ("capsule", "box"): {("out", 0, 1), ("out", 0, 2), ("out", 1, 0), ("out", 1, 1), ("in", 0, 2), ("in", 1, 1)},
    ("capsule", "plane"): {("out", 0, 2), ("in", 0, 2)},
    ("capsule", "cone"): {("out", 0, 1), ("out", 0, 2), ("out", 1, 1), ("out", 1, 2)},
    ("box", "sphere"): {("out", 0, 0), ("out", 1, 0), ("out", 2, 0)},
    ("box", "capsule"): {("out", 0, 1), ("out", 1, 0), ("out", 1, 1), ("out", 2, 0)},
    ("box", "box"): {("out", 0, 1), ("out", 0, 2), ("out", 1, 0), ("out", 1, 1), ("out", 2, 0), ("in", 0, 2),
                     ("in", 2, 0), ("in", 1, 1)},
    ("box", "plane"): {("out", 0, 2), ("in", 0, 2)},
}
ATTEMPTS = 800  # random placements per pair, at most (the loop ends when every class is checked)
PER_CLASS = 3  # checks per feature class
SEED = 0


@pytest.mark.parametrize("environment_kind", ENVIRONMENT_KINDS)
@pytest.mark.parametrize("vehicle_kind", sorted(VEHICLE_SHAPES))
def test_jacobian_and_jdot_zeta_against_finite_differences(aiauv, vehicle_kind, environment_kind):
    """J ζ against the central difference of d(q ⊕ tζ), J̇ζ against that of J(q ⊕ tζ) ζ, at random states, links
    (0, 2, 5, 8) and placements, until every feature class of REQUIRED has been checked PER_CLASS times."""
    if (vehicle_kind, environment_kind) == ("box", "cone"):
        pytest.skip("no box–funnel algorithm (DistanceQuery rejects the pair, see the test below)")
    required = REQUIRED[(vehicle_kind, environment_kind)]
    rng = np.random.default_rng(zlib.crc32(f"{vehicle_kind}-{environment_kind}".encode()) + SEED)
    seen = {}
    for attempt in range(ATTEMPTS):
        q, zeta = random_state(aiauv, rng)
        link = LINKS[attempt % len(LINKS)]
        placed = vehicle_shape(vehicle_kind, link, rng)
        env = environment_near(environment_kind, aiauv, q, placed, rng)
        count_v, count_e, _, rho = features(aiauv, q, placed, env)
        kind = ("in" if rho < 0.0 else "out", count_v, count_e)
        if seen.get(kind, 0) >= PER_CLASS or not same_features(aiauv, q, zeta, placed, env):
            continue  # enough of this class, or a feature switch within ±h (d not twice differentiable there)
        result = shape_distance(aiauv, placed, env, q, zeta)
        where = f"{placed.name} vs {environment_kind} {kind}, d = {result.distance_m:.4f}"

        def distance(qs, placed=placed, env=env):
            return shape_distance(aiauv, placed, env, qs).distance_m

        def rate_of_change(qs, placed=placed, env=env, zeta=zeta):
            return shape_distance(aiauv, placed, env, qs).jacobian @ zeta

        assert result.jacobian @ zeta == pytest.approx(fd_richardson(distance, q, zeta), rel=1e-6, abs=1e-9), \
            where + ": J ζ"
        assert result.jdot_zeta == pytest.approx(fd_richardson(rate_of_change, q, zeta), rel=1e-6, abs=1e-6), \
            where + ": J̇ζ"

        def row(qs, placed=placed, env=env):
            return shape_distance(aiauv, placed, env, qs).jacobian

        row_fd = fd_richardson(row, q, zeta)
        scale = np.linalg.norm(row_fd) + 1e-3
        assert np.linalg.norm(result.jdot_row - row_fd) <= 1e-6 * scale, where + ": J̇ row"
        assert result.jdot_row @ zeta == pytest.approx(result.jdot_zeta, rel=1e-9, abs=1e-9), where + ": J̇ row · ζ"
        assert np.all(result.jacobian[6 + link:] == 0.0), where + ": columns beyond the link's chain"
        seen[kind] = seen.get(kind, 0) + 1
        if all(seen.get(k, 0) >= PER_CLASS for k in required):
            break
    missing = sorted(k for k in required if k not in seen)
    assert not missing, f"feature classes never checked: {missing} (checked: {seen})"


def test_two_spheres_agree_with_the_body_jacobians(aiauv, states):
    """J = nᵀR_b(J_lin + J_ang × r) and J̇ζ = nᵀa + ‖(I − nnᵀ)v‖²/ρ, with the point's velocity and ζ̇ = 0
    acceleration built from dyn.frame_jacobian_derivative (body frame), for a sphere on each link."""
    rng = np.random.default_rng(5)
    for link in range(aiauv.n_bodies):
        q, zeta = states[link % len(states)]
        placed = PlacedShape("probe", Sphere(0.1), link, np.eye(3), (rng.uniform(0, 0.3), 0.02, -0.03))
        R_b, p_centre = world_pose(aiauv, q, placed)
        R_b = dyn.link_poses(aiauv, q)[link][:3, :3]
        env = PlacedShape("env", Sphere(0.2), None, np.eye(3), p_centre + np.array([0.3, -0.4, 0.5]))
        result = shape_distance(aiauv, placed, env, q, zeta)
        n = result.normal
        J_b, Jdz_b = dyn.frame_jacobian_derivative(aiauv, q, zeta, aiauv.link_names[link])
        r = np.asarray(placed.position_m)
        J_expected = n @ R_b @ (J_b[:3] + np.cross(J_b[3:].T, r).T)
        np.testing.assert_allclose(result.jacobian, J_expected, rtol=1e-12, atol=1e-12)
        nu = J_b @ zeta
        v_body = nu[:3] + np.cross(nu[3:], r)
        a_body = np.cross(nu[3:], v_body) + Jdz_b[:3] + np.cross(Jdz_b[3:], r)
        v = R_b @ v_body
        rho = np.linalg.norm(p_centre - env.position_m)
        expected = n @ (R_b @ a_body) + (v @ v - (n @ v) ** 2) / rho
        assert result.jdot_zeta == pytest.approx(expected, rel=1e-10, abs=1e-12)


def test_unsupported_and_misplaced_pairs_are_rejected(aiauv):
    box = PlacedShape("box", Box((0.1, 0.1, 0.1)), 2)
    funnel = PlacedShape("funnel", Cone(0.1, 0.3, 0.4))
    with pytest.raises(ConfigError, match="no distance algorithm"):
        DistanceQuery(aiauv, [box], [funnel])
    with pytest.raises(ConfigError, match="fixed in the world"):
        DistanceQuery(aiauv, [box], [PlacedShape("on-link", Sphere(0.1), 3)])
    with pytest.raises(ConfigError, match="body of the vehicle"):
        DistanceQuery(aiauv, [PlacedShape("far", Sphere(0.1), 9)], [funnel])
    with pytest.raises(ConfigError, match="cannot sit on a vehicle link"):
        PlacedShape("seabed", Plane(), 0)

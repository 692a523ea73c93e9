"""The funnel (Cone): a sphere's distance is exact; a capsule's is a sampled-and-refined 1-D minimum whose error
is bounded by h/2 = L / (2 (CONE_SAMPLES − 1)) and measured here against a dense brute force."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_reference import cone_wall_distance, local, random_rotation, random_shape, signed_distance

from uvms.geometry import world_distance
from uvms.geometry.narrow import CONE_SAMPLES
from uvms.model.shapes import Capsule, Cone, PlacedShape, Sphere


def funnel(rng) -> PlacedShape:
    return PlacedShape("funnel", random_shape("cone", rng), None, random_rotation(rng), rng.uniform(-0.2, 0.2, 3))


def near_funnel(cone: PlacedShape, rng) -> np.ndarray:
    """A point around the funnel: inside its mouth, across its wall or outside (world)."""
    s = cone.shape
    u = np.array([rng.uniform(-0.3, s.depth_m + 0.3), *rng.uniform(-1.3, 1.3, 2) * s.mouth_radius_m])
    return cone.position_m + cone.rotation @ u


def mid_surface_samples(cone: PlacedShape, n: int) -> np.ndarray:
    s = cone.shape
    t, phi = np.meshgrid(np.linspace(0.0, 1.0, n), np.linspace(0.0, 2 * np.pi, 4 * n, endpoint=False))
    x = t.ravel() * s.depth_m
    r = s.seat_radius_m + t.ravel() * (s.mouth_radius_m - s.seat_radius_m)
    u = np.stack([x, r * np.cos(phi.ravel()), r * np.sin(phi.ravel())], axis=1)
    return u @ cone.rotation.T + cone.position_m


def test_sphere_against_funnel_is_exact():
    """d = (distance of the centre to the mid-surface) − t/2 − R, against the 2-D reference and a dense sampling
    of the surface; the witnesses lie on both shapes and w_v − w_e = d n."""
    rng = np.random.default_rng(11)
    for _ in range(120):
        cone = funnel(rng)
        sphere = PlacedShape("probe", Sphere(rng.uniform(0.02, 0.2)), None, np.eye(3), near_funnel(cone, rng))
        d, w_v, w_e, n = world_distance(sphere, cone)
        expected = signed_distance(cone, sphere.position_m)[0] - sphere.shape.radius_m
        assert d == pytest.approx(expected, abs=1e-12)
        np.testing.assert_allclose(w_v - w_e, d * n, atol=1e-12)
        assert abs(signed_distance(sphere, w_v)[0]) < 1e-12
        assert abs(signed_distance(cone, w_e)[0]) < 1e-12
        sampled = np.linalg.norm(mid_surface_samples(cone, 160) - sphere.position_m, axis=1).min()
        brute = sampled - 0.5 * cone.shape.wall_thickness_m - sphere.shape.radius_m
        assert d <= brute + 1e-12 and brute - d < 5e-3


def test_capsule_against_funnel_error_is_bounded_and_small():
    """Against the minimum over 20001 points of the segment (exact point distances): never more than the
    guaranteed h/2 above it, and at rounding level in nearly every case (the module docstring's claim). The
    witnesses lie on both shapes, except when the capsule's axis pierces the wall's mid-surface (ψ = 0, the
    normal is then the wall's)."""
    rng = np.random.default_rng(12)
    errors, bounds = [], []
    for _ in range(300):
        cone = funnel(rng)
        shape = Capsule(rng.uniform(0.02, 0.15), rng.uniform(0.05, 0.5))
        capsule = PlacedShape("probe", shape, None, random_rotation(rng), near_funnel(cone, rng))
        d, w_v, w_e, n = world_distance(capsule, cone)
        np.testing.assert_allclose(w_v - w_e, d * n, atol=1e-12)
        pierced = d < -(shape.radius_m + 0.5 * cone.shape.wall_thickness_m) + 1e-9  # the axis crosses the wall
        if not pierced:
            assert abs(signed_distance(capsule, w_v)[0]) < 1e-9 and abs(signed_distance(cone, w_e)[0]) < 1e-9
        s = np.linspace(-shape.half_length_m, shape.half_length_m, 20001)
        axis_points = capsule.position_m + np.outer(s, capsule.rotation[:, 0])
        brute = (cone_wall_distance(cone.shape, local(cone, axis_points)).min()
                 - 0.5 * cone.shape.wall_thickness_m - shape.radius_m)
        spacing = s[1] - s[0]
        bound = shape.half_length_m / (CONE_SAMPLES - 1)  # h/2 with h = L / (CONE_SAMPLES − 1)
        assert brute - 0.5 * spacing - 1e-12 <= d <= brute + bound, (d, brute, bound)
        errors.append(d - brute)
        bounds.append(bound)
    errors = np.array(errors)
    print(f"capsule-funnel error: max {errors.max():.2e} m, 99th percentile {np.quantile(errors, 0.99):.2e} m, "
          f"bound h/2 up to {max(bounds):.3f} m")
    assert np.mean(errors <= 1e-9) >= 0.98, np.sort(errors)[-10:]


def test_funnel_inside_is_free_and_wall_thickness_counts():
    """A probe on the funnel's axis is free (positive distance) until the wall; thickness t shrinks d by t/2."""
    thin = PlacedShape("thin", Cone(0.1, 0.4, 0.6, 0.0))
    thick = PlacedShape("thick", Cone(0.1, 0.4, 0.6, 0.02))
    probe = PlacedShape("probe", Sphere(0.05), None, np.eye(3), (0.3, 0.0, 0.0))
    d_thin = world_distance(probe, thin)[0]
    d_thick = world_distance(probe, thick)[0]
    radius_at = 0.1 + 0.3 / 0.6 * 0.3
    wall_normal_distance = radius_at * 0.6 / np.hypot(0.6, 0.3)  # from the axis to the slanted wall
    assert d_thin == pytest.approx(wall_normal_distance - 0.05, abs=1e-12)
    assert d_thick == pytest.approx(d_thin - 0.01, abs=1e-12)

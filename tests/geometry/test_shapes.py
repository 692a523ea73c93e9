"""Shapes as data: validation, the packed rows the kernels read, the default capsule hull of the AIAUV."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_reference import random_rotation, signed_distance
from helpers import random_configuration

from uvms import dynamics as dyn
from uvms.errors import ConfigError
from uvms.model import layout as K
from uvms.model.shapes import (
    Box,
    Capsule,
    Cone,
    PlacedShape,
    Plane,
    Sphere,
    default_hull,
    pack_shapes,
    seabed,
)


@pytest.mark.parametrize("make", [lambda: Sphere(0.0), lambda: Sphere(math.nan), lambda: Capsule(0.1, -0.1),
                                  lambda: Box((0.1, 0.2)), lambda: Box((0.1, 0.2, 0.0)),
                                  lambda: Cone(0.1, 0.0, 0.3), lambda: Cone(0.1, 0.3, 0.3, -0.01)])
def test_bad_shape_parameters_are_rejected(make):
    with pytest.raises(ConfigError):
        make()


def test_bad_placements_are_rejected():
    with pytest.raises(ConfigError, match="not a rotation"):
        PlacedShape("a", Sphere(0.1), None, np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ConfigError, match="cannot sit on a vehicle link"):
        PlacedShape("a", Cone(0.1, 0.3, 0.3), 2)
    with pytest.raises(ConfigError, match="body index"):
        PlacedShape("a", Sphere(0.1), -1)
    with pytest.raises(ConfigError, match="used twice"):
        pack_shapes([PlacedShape("a", Sphere(0.1)), PlacedShape("a", Sphere(0.2))])
    with pytest.raises(ConfigError, match="does not exist"):
        pack_shapes([PlacedShape("a", Sphere(0.1), 9)], n_bodies=9)


def test_packed_rows_follow_the_layout():
    rng = np.random.default_rng(0)
    R = random_rotation(rng)
    shapes = [PlacedShape("s", Sphere(0.2), 3, R, (0.1, 0.2, 0.3)), PlacedShape("c", Capsule(0.1, 0.4)),
              PlacedShape("b", Box((0.1, 0.2, 0.3))), seabed(30.0), PlacedShape("f", Cone(0.1, 0.3, 0.4, 0.02))]
    rows = pack_shapes(shapes)
    assert rows.shape == (5, K.SHAPE_WIDTH) and not rows.flags.writeable
    assert list(rows[:, K.SHAPE_KIND]) == [K.KIND_SPHERE, K.KIND_CAPSULE, K.KIND_BOX, K.KIND_PLANE, K.KIND_CONE]
    assert list(rows[:, K.SHAPE_BODY]) == [3, K.WORLD, K.WORLD, K.WORLD, K.WORLD]
    np.testing.assert_array_equal(rows[0, K.SHAPE_R:K.SHAPE_R + 9].reshape(3, 3), R)
    np.testing.assert_array_equal(rows[0, K.SHAPE_P:K.SHAPE_P + 3], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(rows[:, K.SHAPE_PARAMS:K.SHAPE_PARAMS + K.SHAPE_N_PARAMS],
                                  [[0.2, 0, 0, 0], [0.1, 0.4, 0, 0], [0.1, 0.2, 0.3, 0], [0, 0, 0, 0],
                                   [0.1, 0.3, 0.4, 0.02]])
    assert list(rows[:3, K.SHAPE_BOUND]) == pytest.approx([0.2, 0.5, math.sqrt(0.14)])
    assert rows[3, K.SHAPE_BOUND] == math.inf
    # the seabed at 30 m (NED): solid below, its outward normal up
    assert signed_distance(shapes[3], np.array([[0.0, 0.0, 29.0]]))[0] == pytest.approx(1.0)
    assert signed_distance(shapes[3], np.array([[5.0, -3.0, 30.5]]))[0] == pytest.approx(-0.5)


def test_bounding_radius_holds_each_shape():
    rng = np.random.default_rng(1)
    for shape in (Sphere(0.3), Capsule(0.1, 0.5), Box((0.2, 0.3, 0.4)), Cone(0.1, 0.4, 0.5, 0.02)):
        placed = PlacedShape("x", shape)
        points = rng.uniform(-1.2, 1.2, (20000, 3))
        inside = points[signed_distance(placed, points) <= 0.0]
        assert inside.size and np.linalg.norm(inside, axis=1).max() <= shape.bounding_radius_m()


def test_default_hull_is_closed_at_the_joints_and_spans_the_vehicle(aiauv):
    """One capsule per link; neighbours share the cap sphere at their joint at any configuration; the free ends
    (base nose, last link's tip) are inset by the radius so the straight hull spans exactly the vehicle's length."""
    hull = default_hull(aiauv)
    links = aiauv.description.links
    assert [s.name for s in hull] == list(aiauv.link_names) and [s.link for s in hull] == list(range(len(links)))

    def ends(placed, T):  # the world ends of the capsule's segment
        h = placed.shape.half_length_m
        return [T[:3, :3] @ (placed.position_m + sign * np.array([h, 0.0, 0.0])) + T[:3, 3] for sign in (-1, 1)]

    rng = np.random.default_rng(2)
    for _ in range(5):
        q = random_configuration(aiauv, rng)
        T = dyn.link_poses(aiauv, q)
        for joint in aiauv.description.joints:
            parent_tip = ends(hull[joint.parent], T[joint.parent])[1]
            child_start = ends(hull[joint.child], T[joint.child])[0]
            np.testing.assert_allclose(parent_tip, child_start, atol=1e-12)
            assert hull[joint.child].shape.radius_m == links[joint.child].radius_m
    q = aiauv.neutral_configuration()
    T = dyn.link_poses(aiauv, q)
    x = [e[0] for placed in hull for e in ends(placed, T[placed.link])]
    r = links[0].radius_m
    assert min(x) - r == pytest.approx(0.0, abs=1e-12)
    assert max(x) + r == pytest.approx(sum(link.length_m for link in links), abs=1e-12)


def test_default_hull_covers_each_link_but_the_rims_of_its_free_ends(aiauv):
    """Points of every link's cylinder lie in its capsule, except within r of a free end face (the rounded rim)."""
    rng = np.random.default_rng(3)
    hull = default_hull(aiauv)
    for i, link in enumerate(aiauv.description.links):
        L, r = link.length_m, link.radius_m
        x = rng.uniform(0.0, L, 4000)
        phi = rng.uniform(0, 2 * np.pi, 4000)
        rad = r * np.sqrt(rng.uniform(0, 1, 4000))
        points = np.stack([x, rad * np.cos(phi), rad * np.sin(phi)], axis=1)
        free_start, free_end = i == 0, i == len(hull) - 1
        keep = ~((free_start & (x < r)) | (free_end & (x > L - r)))
        local = PlacedShape("c", hull[i].shape, None, hull[i].rotation, hull[i].position_m)
        assert np.all(signed_distance(local, points[keep]) <= 1e-12), link.name


def test_plane_on_a_link_and_unknown_shapes_are_rejected():
    with pytest.raises(ConfigError, match="cannot sit"):
        PlacedShape("p", Plane(), 1)
    with pytest.raises(ConfigError, match="unknown shape"):
        PlacedShape("p", "sphere")

"""Signed distances and witness points of every exact pair (vehicle sphere, capsule, box against environment
sphere, capsule, box, plane) against brute force, at random poses, apart and overlapping.

For a pair apart, the witnesses prove the distance from both sides: w_v lies on the vehicle shape, w_e on the
environment shape, w_v − w_e = d n, and the distance of w_v to the environment shape (and of w_e to the vehicle
shape) is d, so d is attained; no sampled point of either surface is closer to the other shape than d, so d is the
minimum (to the sampling). For a pair that overlaps, moving the vehicle shape by −d along n separates it (the
support functions say so exactly) and no sampled direction separates it with a shorter move, so −d is the
penetration depth.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from geometry_reference import (
    interior_samples,
    min_overlap,
    overlap,
    random_rotation,
    random_shape,
    signed_distance,
    surface_samples,
)

from uvms.geometry import world_distance
from uvms.model.shapes import Box, Capsule, PlacedShape, Plane

VEHICLE_KINDS = ("sphere", "capsule", "box")
ENVIRONMENT_KINDS = ("sphere", "capsule", "box", "plane")
TRIALS = 80
SAMPLES = 4000


def random_pair(vehicle_kind, environment_kind, rng):
    env = PlacedShape("env", random_shape(environment_kind, rng), None, random_rotation(rng),
                      rng.uniform(-0.3, 0.3, 3))
    veh_shape = random_shape(vehicle_kind, rng)
    if environment_kind == "plane":
        offset = env.rotation @ np.array([*rng.uniform(-1, 1, 2), rng.uniform(-0.4, 0.9)])
    else:
        direction = rng.normal(size=3)
        reach = env.shape.bounding_radius_m() + veh_shape.bounding_radius_m()
        offset = direction / np.linalg.norm(direction) * rng.uniform(0.0, 1.4 * reach)
    return PlacedShape("veh", veh_shape, None, random_rotation(rng), env.position_m + offset), env


@pytest.mark.parametrize("environment_kind", ENVIRONMENT_KINDS)
@pytest.mark.parametrize("vehicle_kind", VEHICLE_KINDS)
def test_distance_and_witnesses_against_brute_force(vehicle_kind, environment_kind):
    rng = np.random.default_rng(zlib.crc32(f"{vehicle_kind}-{environment_kind}".encode()))
    apart = overlapping = 0
    worst_sampling_gap = 0.0
    for _ in range(TRIALS):
        veh, env = random_pair(vehicle_kind, environment_kind, rng)
        d, w_v, w_e, n = world_distance(veh, env)
        where = f"{vehicle_kind}-{environment_kind}: d = {d:.6f}"
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12, where
        np.testing.assert_allclose(w_v - w_e, d * n, atol=1e-12, err_msg=where)
        assert abs(signed_distance(veh, w_v)[0]) < 1e-9, where + ": w_v is not on the vehicle shape"
        assert abs(signed_distance(env, w_e)[0]) < 1e-9, where + ": w_e is not on the environment shape"
        if d > 0.0:
            apart += 1
            assert signed_distance(env, w_v)[0] == pytest.approx(d, abs=1e-9), where
            assert signed_distance(veh, w_e)[0] == pytest.approx(d, abs=1e-9), where
            brute = min(signed_distance(env, surface_samples(veh, SAMPLES)).min(),
                        signed_distance(veh, surface_samples(env, SAMPLES, around=w_v)).min())
            assert d <= brute + 1e-9, where + f": a sampled pair is closer ({brute:.6f})"
            worst_sampling_gap = max(worst_sampling_gap, brute - d)
        else:
            overlapping += 1
            if environment_kind == "plane":
                assert np.allclose(n, env.rotation[:, 2], atol=1e-12), where
                deepest = signed_distance(env, np.concatenate([surface_samples(veh, SAMPLES),
                                                               interior_samples(veh, SAMPLES, rng)])).min()
                assert d <= deepest + 1e-9, where + f": a sampled point is deeper ({deepest:.6f})"
                assert deepest - d < 0.02, where
            else:
                assert overlap(veh, env, n[None, :])[0] == pytest.approx(-d, abs=1e-9), \
                    where + ": moving the vehicle shape by −d n does not separate the shapes"
                assert -d <= min_overlap(veh, env, rng) + 1e-9, where + ": a shorter separating move exists"
    assert apart >= 5 and overlapping >= 5, (apart, overlapping)
    assert worst_sampling_gap < 0.02, worst_sampling_gap


@pytest.mark.parametrize("vehicle_kind", VEHICLE_KINDS)
def test_touching_shapes_have_zero_distance(vehicle_kind):
    """A vehicle shape moved along the normal by d touches: the distance is 0 to rounding (apart or overlapping)."""
    rng = np.random.default_rng(7)
    for environment_kind in ENVIRONMENT_KINDS:
        for _ in range(10):
            veh, env = random_pair(vehicle_kind, environment_kind, rng)
            d, _, _, n = world_distance(veh, env)
            moved = PlacedShape("veh", veh.shape, None, veh.rotation, veh.position_m - d * n)
            assert abs(world_distance(moved, env)[0]) < 1e-9, (vehicle_kind, environment_kind, d)


@pytest.mark.parametrize("depth", [0.01, -0.02])
def test_resting_contact_takes_the_centroid_of_the_touching_region(depth):
    """Ties (a face on a plane or on a face, a capsule lying along a face): the witness is the centroid of the
    overlap, whether the shapes press into each other (depth > 0) or hover just apart (depth < 0)."""
    R = random_rotation(np.random.default_rng(8))  # the whole scene turned: nothing depends on world axes

    def placed(name, shape, centre):
        return PlacedShape(name, shape, None, R, R @ np.asarray(centre, dtype=float))

    floor = PlacedShape("floor", Plane(), None, R, np.zeros(3))
    table = placed("table", Box((0.5, 0.5, 0.5)), (0.0, 0.0, 0.0))
    cases = [
        # a box on the floor: its whole bottom face touches, the centroid is under its centre
        (placed("box", Box((0.2, 0.1, 0.3)), (0.3, -0.2, 0.3 - depth)), floor, (0.3, -0.2, 0.0)),
        # a box overhanging the table's edge: the overlap is x ∈ [0.3, 0.5], y ∈ [−0.2, 0.2]
        (placed("box", Box((0.2, 0.2, 0.2)), (0.5, 0.0, 0.7 - depth)), table, (0.4, 0.0, 0.5)),
        # a capsule lying along the table, overhanging: its axis over the table is x ∈ [0.3, 0.5]
        (placed("capsule", Capsule(0.05, 0.3), (0.6, 0.1, 0.55 - depth)), table, (0.4, 0.1, 0.5)),
        # a capsule lying on the floor: its middle
        (placed("capsule", Capsule(0.05, 0.3), (0.6, 0.1, 0.05 - depth)), floor, (0.6, 0.1, 0.0)),
    ]
    for veh, env, expected in cases:
        d, w_v, w_e, n = world_distance(veh, env)
        assert d == pytest.approx(-depth, abs=1e-12), veh.name
        np.testing.assert_allclose(n, R[:, 2], atol=1e-12)
        np.testing.assert_allclose(w_e, R @ np.array(expected), atol=1e-9, err_msg=f"{veh.name} on {env.name}")
        np.testing.assert_allclose(w_v, w_e + d * n, atol=1e-12)


def test_parallel_capsules_take_the_middle_of_their_overlap():
    R = random_rotation(np.random.default_rng(9))
    a = PlacedShape("a", Capsule(0.1, 0.5), None, R, np.zeros(3))
    b = PlacedShape("b", Capsule(0.1, 0.5), None, R, R @ np.array([0.6, 0.0, 0.3]))
    d, w_v, w_e, _ = world_distance(a, b)  # overlap of the axes: x ∈ [0.1, 0.5] on a's
    assert d == pytest.approx(0.1, abs=1e-12)
    np.testing.assert_allclose(R.T @ w_v, [0.3, 0.0, 0.1], atol=1e-9)
    np.testing.assert_allclose(R.T @ w_e, [0.3, 0.0, 0.2], atol=1e-9)

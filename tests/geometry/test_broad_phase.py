"""The broad phase of DistanceQuery: with a margin, every pair within it is bit for bit what the query without a
margin gives, every pair beyond it reads +inf, NaN witnesses and normal, a zero row and J̇ζ = 0."""

from __future__ import annotations

import math

import numpy as np
from geometry_reference import random_rotation
from helpers import random_quaternion

from uvms.geometry import DistanceQuery
from uvms.model.shapes import Box, Cone, PlacedShape, Sphere, default_hull, seabed

MARGIN_M = 0.3


def scene(rng):
    return [
        PlacedShape("obstacle", Sphere(0.3), None, np.eye(3), rng.uniform(-1.5, 1.5, 3)),
        PlacedShape("station", Box((0.4, 0.6, 0.5)), None, random_rotation(rng), rng.uniform(-1.5, 1.5, 3)),
        seabed(rng.uniform(0.5, 1.5)),
        PlacedShape("funnel", Cone(0.1, 0.4, 0.5, 0.02), None, random_rotation(rng), rng.uniform(-1.5, 1.5, 3)),
    ]


def state_in(model, rng):
    q = model.neutral_configuration()
    q[0:3] = rng.uniform(-1.5, 0.0, 3)
    q[3:7] = random_quaternion(rng)
    q[7:] = rng.uniform(-0.8, 0.8, model.n_joints)
    return q, rng.normal(0.0, 0.5, model.nv)


def test_pairs_within_the_margin_are_those_without_it(aiauv):
    rng = np.random.default_rng(3)
    within = beyond = 0
    for _ in range(20):
        environment = scene(rng)
        everything = DistanceQuery(aiauv, default_hull(aiauv), environment)
        near = DistanceQuery(aiauv, default_hull(aiauv), environment, margin_m=MARGIN_M)
        q, zeta = state_in(aiauv, rng)
        full, part = everything(q, zeta), near(q, zeta)
        assert full.n_in_range == full.distance_m.size and np.all(np.isfinite(full.distance_m))
        close = full.distance_m <= MARGIN_M
        assert part.n_in_range == int(close.sum())
        for name in ("distance_m", "witness_vehicle_m", "witness_environment_m", "normal", "jacobian", "jdot_zeta"):
            np.testing.assert_array_equal(getattr(part, name)[close], getattr(full, name)[close], err_msg=name)
        assert np.all(part.distance_m[~close] == math.inf)
        assert np.all(np.isnan(part.witness_vehicle_m[~close])) and np.all(np.isnan(part.normal[~close]))
        assert np.all(part.jacobian[~close] == 0.0) and np.all(part.jdot_zeta[~close] == 0.0)
        within += int(close.sum())
        beyond += int((~close).sum())
    assert within >= 20 and beyond >= 100, (within, beyond)


def test_a_pair_by_name_and_the_result_is_a_copy(aiauv):
    rng = np.random.default_rng(4)
    query = DistanceQuery(aiauv, default_hull(aiauv), scene(rng))
    q, zeta = state_in(aiauv, rng)
    first = query(q, zeta)
    pair = first.pair("link3", "seabed")
    i, j = first.vehicle_names.index("link3"), first.environment_names.index("seabed")
    assert pair.distance_m == first.distance_m[i, j]
    np.testing.assert_array_equal(pair.jacobian, first.jacobian[i, j])
    kept = first.distance_m.copy()
    query(*state_in(aiauv, rng))
    np.testing.assert_array_equal(first.distance_m, kept)

"""Interaction matrix (Eq. (19) of the paper, docs/controller.md §8): finite differences, stacking, depth modes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from uvms.errors import ConfigError
from uvms.spatial import skew
from uvms.vision import (
    DEPTH_MODES,
    depth_for_interaction,
    interaction_matrix,
    interaction_matrix_for_mode,
    point_interaction_matrix,
)


def twist_hat(nu: np.ndarray) -> np.ndarray:
    """4×4 matrix of the twist ν = (v, ω): [[S(ω), v], [0, 0]]."""
    H = np.zeros((4, 4))
    H[:3, :3] = skew(nu[3:6])
    H[:3, 3] = nu[0:3]
    return H


def features_after_motion(P_camera0: np.ndarray, nu: np.ndarray, eps: float) -> np.ndarray:
    """Features of world-static points after the camera moved by T ← T·exp(ε ν̂), ν in the camera frame."""
    T_c0_c = expm(eps * twist_hat(nu))
    P_h = np.c_[P_camera0, np.ones(len(P_camera0))]
    P_new = (np.linalg.inv(T_c0_c) @ P_h.T).T[:, :3]
    return (P_new[:, :2] / P_new[:, 2:3]).reshape(-1)


def test_interaction_matrix_matches_central_differences_of_the_projection():
    rng = np.random.default_rng(20240519)
    eps = 1e-5
    for _ in range(20):
        n = 4
        P = np.c_[rng.uniform(-0.6, 0.6, (n, 2)), rng.uniform(0.3, 3.0, n)]
        nu = rng.normal(size=6)
        E = interaction_matrix(P[:, :2] / P[:, 2:3], P[:, 2])
        p_dot_fd = (features_after_motion(P, nu, eps) - features_after_motion(P, nu, -eps)) / (2 * eps)
        p_dot = E @ nu
        assert np.linalg.norm(p_dot - p_dot_fd) <= 1e-6 * np.linalg.norm(p_dot_fd)


def test_each_column_matches_finite_differences():
    # unit twists, one at a time: catches a sign or a swapped column that a random twist might average out
    rng = np.random.default_rng(7)
    P = np.c_[rng.uniform(-0.5, 0.5, (4, 2)), rng.uniform(0.4, 2.0, 4)]
    E = interaction_matrix((P[:, :2] / P[:, 2:3]).reshape(-1), P[:, 2])
    eps = 1e-6
    for k in range(6):
        nu = np.zeros(6)
        nu[k] = 1.0
        column_fd = (features_after_motion(P, nu, eps) - features_after_motion(P, nu, -eps)) / (2 * eps)
        np.testing.assert_allclose(E[:, k], column_fd, rtol=1e-6, atol=1e-8)


def test_point_matrix_is_eq_19():
    x, y, Z = 0.2, -0.1, 1.5
    expected = np.array(
        [
            [-1 / Z, 0.0, x / Z, x * y, -(1 + x * x), y],
            [0.0, -1 / Z, y / Z, 1 + y * y, -x * y, -x],
        ]
    )
    np.testing.assert_array_equal(point_interaction_matrix(x, y, Z), expected)


def test_stacking_and_shapes():
    rng = np.random.default_rng(3)
    p = rng.uniform(-0.4, 0.4, (4, 2))
    Z = rng.uniform(0.5, 2.0, 4)
    E = interaction_matrix(p, Z)
    assert E.shape == (8, 6)
    np.testing.assert_array_equal(E, interaction_matrix(p.reshape(-1), Z))
    for i in range(4):
        np.testing.assert_array_equal(E[2 * i : 2 * i + 2], point_interaction_matrix(p[i, 0], p[i, 1], Z[i]))
    out = np.empty((8, 6))
    assert interaction_matrix(p, Z, out=out) is out
    assert np.linalg.matrix_rank(E) == 6  # four non-degenerate points: full column rank
    with pytest.raises(ValueError):
        interaction_matrix(p, Z[:3])
    with pytest.raises(ValueError):
        interaction_matrix(p, np.r_[Z[:3], -1.0])


def test_depth_modes():
    rng = np.random.default_rng(11)
    p, p_star = rng.uniform(-0.4, 0.4, 8), rng.uniform(-0.4, 0.4, 8)
    Z, Z_star = rng.uniform(0.5, 2.0, 4), np.full(4, 0.5)
    E = interaction_matrix(p, Z)
    E_star = interaction_matrix(p_star, Z_star)
    assert DEPTH_MODES == ("true", "desired", "mean")
    np.testing.assert_array_equal(interaction_matrix_for_mode("true", p, Z, p_star, Z_star), E)
    np.testing.assert_array_equal(interaction_matrix_for_mode("desired", p, Z, p_star, Z_star), E_star)
    np.testing.assert_allclose(
        interaction_matrix_for_mode("mean", p, Z, p_star, Z_star), 0.5 * (E + E_star), rtol=0, atol=1e-15
    )
    np.testing.assert_array_equal(depth_for_interaction("true", Z, Z_star), Z)
    np.testing.assert_array_equal(depth_for_interaction("desired", Z, Z_star), Z_star)
    np.testing.assert_allclose(depth_for_interaction("mean", Z, Z_star), 0.5 * (Z + Z_star))


def test_unknown_depth_mode_is_a_config_error():
    p, Z = np.zeros(8), np.ones(4)
    for call in (
        lambda: interaction_matrix_for_mode("estimated", p, Z, p, Z),
        lambda: depth_for_interaction("estimated", Z, Z),
    ):
        with pytest.raises(ConfigError) as info:
            call()
        assert info.value.field == "vision.depth"
        assert "'true'" in str(info.value) and "'estimated'" in str(info.value)

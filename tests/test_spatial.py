"""The rotation logarithm: the inverse of the exponential over the whole range of angles, near 0 and near π."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms.spatial import quat_to_rotation, rotation_log


def _rotation(axis, angle):
    """R = exp(S(angle · axis)), built from the unit quaternion [cos(θ/2), sin(θ/2) axis] (not from the log)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return quat_to_rotation(np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis]))


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-9, 1e-5, 0.3, 1.0, 2.5, math.pi - 1e-3, math.pi - 1e-7])
def test_log_inverts_the_exponential(angle):
    rng = np.random.default_rng(int(angle * 1e6) % 1000)
    for _ in range(50):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        phi = rotation_log(_rotation(axis, angle))
        # near π the axis is recovered from the symmetric part: accurate to about √ε in the angle's distance to π
        tol = 2e-7 if math.pi - angle < 1e-6 else 1e-12
        np.testing.assert_allclose(phi, angle * axis, atol=tol)


def test_log_at_pi_gives_a_rotation_vector_of_length_pi():
    for axis in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, -2.0, 0.5]):
        R = _rotation(axis, math.pi)
        phi = rotation_log(R)
        assert np.linalg.norm(phi) == pytest.approx(math.pi, abs=1e-12)
        np.testing.assert_allclose(_rotation(phi, np.linalg.norm(phi)), R, atol=1e-12)  # ±axis: the same rotation

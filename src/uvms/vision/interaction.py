"""Interaction matrix (image Jacobian) of point features, Eq. (19) of the paper (docs/controller.md §8).

For a normalized image point (x, y) = (X/Z, Y/Z) of a point static in the world, ṗ = L(x, y, Z) ν_c with
ν_c = (v_c, ω_c) the camera twist **expressed in the camera frame**, linear part first:

    L = [[−1/Z,    0, x/Z,     x y, −(1 + x²),  y],
         [   0, −1/Z, y/Z, 1 + y²,     −x y,  −x]]

(identical to Chaumette & Hutchinson 2006 and ViSP's ``vpFeaturePoint``). Stacking N points gives
E ∈ R^{2N×6} (Eq. (20); four non-degenerate points make E full column rank).

Depth modes (the Z_i used in E; docs/controller.md §8, docs/vehicle-model.md §4):
    * ``"true"``:    E(p, Z)   current features, current depths (measured, or estimated by PnP);
    * ``"desired"``: E(p*, Z*) the constant matrix at the goal (ViSP's ``DESIRED``);
    * ``"mean"``:    ½(E(p, Z) + E(p*, Z*)) (ViSP's ``MEAN``, Malis' choice).
"""

from __future__ import annotations

import numpy as np

from uvms.errors import ConfigError
from uvms.spatial import jit

DEPTH_MODES: tuple[str, ...] = ("true", "desired", "mean")
"""Allowed values of the depth mode (``vision.depth``)."""

_MODE_CODES = {name: code for code, name in enumerate(DEPTH_MODES)}


def depth_mode_code(mode: str) -> int:
    """Integer code of a depth mode (index in DEPTH_MODES); ConfigError ``vision.depth`` when unknown."""
    try:
        return _MODE_CODES[mode]
    except (KeyError, TypeError):
        raise ConfigError(
            "vision.depth", f"unknown depth mode {mode!r}", ", ".join(repr(m) for m in DEPTH_MODES)
        ) from None


@jit
def _fill_interaction(p, Z, out):
    """Write E(p, Z) (2N×6) into ``out``; ``p`` is the stacked (2N,) feature vector, ``Z`` (N,) depths."""
    n = Z.shape[0]
    for i in range(n):
        x = p[2 * i]
        y = p[2 * i + 1]
        if not Z[i] > 0.0:
            raise ValueError("interaction matrix: every depth Z must be positive")
        iz = 1.0 / Z[i]
        r = 2 * i
        out[r, 0] = -iz
        out[r, 1] = 0.0
        out[r, 2] = x * iz
        out[r, 3] = x * y
        out[r, 4] = -(1.0 + x * x)
        out[r, 5] = y
        out[r + 1, 0] = 0.0
        out[r + 1, 1] = -iz
        out[r + 1, 2] = y * iz
        out[r + 1, 3] = 1.0 + y * y
        out[r + 1, 4] = -x * y
        out[r + 1, 5] = -x
    return out


@jit
def _fill_interaction_for_mode(code, p, Z, p_star, Z_star, out):
    """E for the depth mode ``code`` (0 true, 1 desired, 2 mean) into ``out`` (2N×6)."""
    if code == 0:
        _fill_interaction(p, Z, out)
    elif code == 1:
        _fill_interaction(p_star, Z_star, out)
    else:
        _fill_interaction(p, Z, out)
        E_star = np.empty_like(out)
        _fill_interaction(p_star, Z_star, E_star)
        for r in range(out.shape[0]):
            for c in range(6):
                out[r, c] = 0.5 * (out[r, c] + E_star[r, c])
    return out


def _as_features(features: np.ndarray) -> np.ndarray:
    """A writable contiguous copy (2N,): read-only arrays would compile the kernels a second time."""
    p = np.array(features, dtype=float).reshape(-1)
    if p.shape[0] % 2:
        raise ValueError(f"features must have shape (2N,) or (N, 2), got {np.shape(features)}")
    return p


def _as_depths(depths_m: np.ndarray, n: int) -> np.ndarray:
    """A writable contiguous copy (n,), as :func:`_as_features`."""
    Z = np.array(depths_m, dtype=float).reshape(-1)
    if Z.shape[0] != n:
        raise ValueError(f"expected {n} depths (one per point), got {Z.shape[0]}")
    return Z


def _output(out: np.ndarray | None, n: int) -> np.ndarray:
    if out is None:
        return np.empty((2 * n, 6))
    if out.shape != (2 * n, 6) or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float64 array of shape {(2 * n, 6)}")
    return out


def point_interaction_matrix(x: float, y: float, Z: float) -> np.ndarray:
    """L (2×6) of one normalized point (x, y) at depth Z (m): Eq. (19) of the paper, docs/controller.md §8.

    ṗ = L ν_c with ν_c = (v_c, ω_c) the camera twist in the camera frame, points static in the world.
    """
    out = np.empty((2, 6))
    return _fill_interaction(np.array([x, y], dtype=float), np.array([Z], dtype=float), out)


def interaction_matrix(features: np.ndarray, depths: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Stacked interaction matrix E (2N×6) of N points, Eq. (20) of the paper (rows 2i, 2i+1 = L of point i).

    ``features``: (2N,) stacked [x1, y1, x2, y2, ...] or (N, 2) normalized coordinates; ``depths`` (N,)
    depths Z_i > 0 (m) in the camera frame. ``out`` (optional, C-contiguous float64 2N×6) receives the result
    without an allocation.
    """
    p = _as_features(features)
    n = p.shape[0] // 2
    Z = _as_depths(depths, n)
    return _fill_interaction(p, Z, _output(out, n))


def depth_for_interaction(mode: str, true_depth: np.ndarray, desired_depth: np.ndarray) -> np.ndarray:
    """The depths (N,) that go with the *current* features in a single-matrix E(p, Z) approximation.

    ``"true"`` → Z, ``"desired"`` → Z*, ``"mean"`` → ½(Z + Z*). Note that :func:`interaction_matrix_for_mode`,
    which the IBVS law uses, pairs Z* with p* in the ``"desired"`` mode and averages the two matrices (not the
    depths) in the ``"mean"`` mode, as in the literature (module docstring).
    """
    code = depth_mode_code(mode)
    Z = np.asarray(true_depth, dtype=float)
    Z_star = np.asarray(desired_depth, dtype=float)
    if code == 0:
        return Z.copy()
    if code == 1:
        return Z_star.copy()
    return 0.5 * (Z + Z_star)


def interaction_matrix_for_mode(
    mode: str,
    p: np.ndarray,
    Z: np.ndarray,
    p_star: np.ndarray,
    Z_star: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """E (2N×6) of a depth mode: "true" E(p, Z), "desired" E(p*, Z*), "mean" ½(E(p, Z) + E(p*, Z*)).

    ``p``, ``p_star``: current and desired features (2N,) or (N, 2); ``Z``, ``Z_star`` (N,) their depths (m).
    Raises ConfigError (field ``vision.depth``) for an unknown mode.
    """
    code = depth_mode_code(mode)
    p_now = _as_features(p)
    p_goal = _as_features(p_star)
    n = p_now.shape[0] // 2
    if p_goal.shape[0] != 2 * n:
        raise ValueError(f"p and p_star differ in size: {2 * n} and {p_goal.shape[0]}")
    return _fill_interaction_for_mode(
        code, p_now, _as_depths(Z, n), p_goal, _as_depths(Z_star, n), _output(out, n)
    )

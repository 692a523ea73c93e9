"""3-vectors as tuples of floats for the geometry kernels: no array is allocated, numba keeps them in registers."""

from __future__ import annotations

import math

from uvms.spatial import jit

TINY = 1e-300  # below this a length is treated as zero (a normal falls back to a documented choice)


@jit
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@jit
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@jit
def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@jit
def axpy(s, a, b):
    """b + s a."""
    return (b[0] + s * a[0], b[1] + s * a[1], b[2] + s * a[2])


@jit
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@jit
def perpendicular(e):
    """A unit vector perpendicular to the unit vector e (the axis least aligned with e, made orthogonal)."""
    ax, ay, az = abs(e[0]), abs(e[1]), abs(e[2])
    if ax <= ay and ax <= az:
        t = (1.0, 0.0, 0.0)
    elif ay <= az:
        t = (0.0, 1.0, 0.0)
    else:
        t = (0.0, 0.0, 1.0)
    p = axpy(-dot(t, e), e, t)
    return scale(p, 1.0 / norm(p))


@jit
def combine(o, axes, u):
    """o + Σ_k u_k axes_k: a point given by its coordinates u in the frame (o, axes)."""
    return (o[0] + u[0] * axes[0][0] + u[1] * axes[1][0] + u[2] * axes[2][0],
            o[1] + u[0] * axes[0][1] + u[1] * axes[1][1] + u[2] * axes[2][1],
            o[2] + u[0] * axes[0][2] + u[1] * axes[1][2] + u[2] * axes[2][2])


@jit
def coordinates(x, o, axes):
    """u_k = axes_k · (x − o): the coordinates of the point x in the frame (o, axes)."""
    d = sub(x, o)
    return (dot(d, axes[0]), dot(d, axes[1]), dot(d, axes[2]))


@jit
def clamp(x, lo, hi):
    return min(max(x, lo), hi)

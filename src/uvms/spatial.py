"""Small, pure spatial-algebra helpers: skew matrices, adjoints, SO(3)/SE(3), quaternions.

Twists and wrenches are (linear, angular). ``Ad(R, p)`` maps a twist expressed in frame B to frame A for
``T_A_B = (R, p)``; ``ad(nu)`` is the twist cross product. Quaternions are ``[w, x, y, z]``. Everything here is
``numba``-compiled (``cache=True``) so the dynamics kernels can call it, and callable from Python as well.
"""

from __future__ import annotations

import functools
import math
import types

import numba as nb
import numpy as np

from uvms import _linkonly  # noqa: F401 - machine code only for the compiles that Python calls
from uvms._numba_cache import configure_cache, load_without_refresh

configure_cache()  # before the first kernel is defined: every module's kernels share this cache
load_without_refresh()  # a warm run imports none of numba's compiler registries

# fastmath: FMA contraction only. A fused multiply-add rounds once, inside one expression, so it does not depend
# on where a kernel is inlined. Reassociation (reordering sums to vectorize them), reciprocals and signed zeros stay
# strict: they made a kernel round differently in each module it was optimized in, so a first run (compiling) and
# a later one (loading the cache) differed in the last bits (tests/test_numba_cache.py checks a run bit for bit).
_OPTIONS = dict(cache=True, fastmath={"contract"}, error_model="numpy")
INTERNAL_OPTIONS = dict(no_cpython_wrapper=True, no_cfunc_wrapper=True, **_OPTIONS)
"""The options of a compile that only compiled code calls (:class:`Kernel`, :func:`uvms.records.by_type`)."""


class Kernel:
    """A jitted kernel compiled twice over, each compile for one kind of caller.

    Jitted code calls a compile without Python's wrappers (the code that unboxes the arguments from Python objects
    and boxes the result, and a C-callable twin): they are never run there, yet numba generates, optimizes and
    links them into every caller's module, at every level of the tree above the kernel. Python calls a second
    dispatcher of the same function, with the wrappers, compiled (and cached, under its own name) only when Python
    calls it."""

    def __init__(self, py_func):
        functools.update_wrapper(self, py_func)
        self.py_func = py_func
        self._inner = nb.njit(**INTERNAL_OPTIONS)(py_func)
        self._outer = None

    @property
    def _numba_type_(self):  # what jitted code sees: the compile without wrappers
        return self._inner._numba_type_

    @property
    def dispatcher(self):
        """The dispatcher Python calls (its signatures, its cache statistics)."""
        if self._outer is None:
            f = self.py_func
            twin = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__, f.__closure__)
            twin.__qualname__ = f.__qualname__ + "_py"  # its own cache index: its entries carry the wrappers
            twin.__module__, twin.__doc__ = f.__module__, f.__doc__
            self._outer = nb.njit(**_OPTIONS)(twin)
        return self._outer

    def __call__(self, *args):
        return self.dispatcher(*args)

    def __getattr__(self, name):
        return getattr(self.dispatcher, name)

    def __repr__(self):
        return f"<kernel {self.py_func.__module__}.{self.py_func.__qualname__}>"


def jit(py_func):
    """The decorator of a kernel (:class:`Kernel`)."""
    return Kernel(py_func)


# A kernel that numba inlines into each jitted caller (its IR, before typing) instead of compiling it on its own:
# for the loop's orchestration (a period, its stages' sequence), which would otherwise be one more library that
# links, optimizes and generates machine code for the whole tree below it (numba does that at every level, so the
# compile time of a tree grows with its depth). Still callable from Python, where it compiles as a kernel.
inlined = nb.njit(inline="always", **_OPTIONS)

# Booleans to pass between kernels as values: a literal True or False passed from jitted code is a type of its own,
# so the callee would compile once per literal (and a large callee costs seconds each time)
TRUE = np.array([True])[0]
FALSE = np.array([False])[0]


@jit
def skew(a):
    """S(a) with S(a) b = a × b."""
    S = np.zeros((3, 3))
    S[0, 1] = -a[2]
    S[0, 2] = a[1]
    S[1, 0] = a[2]
    S[1, 2] = -a[0]
    S[2, 0] = -a[1]
    S[2, 1] = a[0]
    return S


@jit
def ad(nu):
    """Twist cross product ad_ν = [[S(ω), S(v)], [0, S(ω)]] (linear first)."""
    A = np.zeros((6, 6))
    Sw = skew(nu[3:6])
    Sv = skew(nu[0:3])
    A[0:3, 0:3] = Sw
    A[0:3, 3:6] = Sv
    A[3:6, 3:6] = Sw
    return A


@jit
def Ad(R, p):
    """Adjoint of T = (R, p): Ad_T = [[R, S(p) R], [0, R]], mapping twists from the child to the parent frame."""
    A = np.zeros((6, 6))
    A[0:3, 0:3] = R
    A[0:3, 3:6] = skew(p) @ R
    A[3:6, 3:6] = R
    return A


@jit
def Ad_inv(R, p):
    """Adjoint of T⁻¹ for T = (R, p): [[Rᵀ, −Rᵀ S(p)], [0, Rᵀ]], mapping twists from the parent to the child."""
    A = np.zeros((6, 6))
    Rt = R.T.copy()
    A[0:3, 0:3] = Rt
    A[0:3, 3:6] = -Rt @ skew(p)
    A[3:6, 3:6] = Rt
    return A


@jit
def rotation_about_axis(axis, angle):
    """Rodrigues: rotation by ``angle`` (rad) about the unit vector ``axis``."""
    c = math.cos(angle)
    s = math.sin(angle)
    x, y, z = axis[0], axis[1], axis[2]
    C = 1.0 - c
    R = np.empty((3, 3))
    R[0, 0] = c + x * x * C
    R[0, 1] = x * y * C - z * s
    R[0, 2] = x * z * C + y * s
    R[1, 0] = y * x * C + z * s
    R[1, 1] = c + y * y * C
    R[1, 2] = y * z * C - x * s
    R[2, 0] = z * x * C - y * s
    R[2, 1] = z * y * C + x * s
    R[2, 2] = c + z * z * C
    return R


@jit
def quat_to_rotation(quat):
    """Rotation matrix of the unit quaternion [w, x, y, z] (normalised here)."""
    n = math.sqrt(quat[0] ** 2 + quat[1] ** 2 + quat[2] ** 2 + quat[3] ** 2)
    w, x, y, z = quat[0] / n, quat[1] / n, quat[2] / n, quat[3] / n
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@jit
def quat_multiply(a, b):
    """Hamilton product a ⊗ b of quaternions [w, x, y, z]."""
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


@jit
def quat_exp(phi):
    """Quaternion of the rotation vector ``phi`` (rad): exp(φ/2)."""
    angle = math.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    out = np.empty(4)
    half = 0.5 * angle
    out[0] = math.cos(half)
    # sin(θ/2)/θ, with its Taylor series near zero
    k = 0.5 - angle * angle / 48.0 if angle < 1e-6 else math.sin(half) / angle
    out[1] = k * phi[0]
    out[2] = k * phi[1]
    out[3] = k * phi[2]
    return out


@jit
def rotation_log(R):
    """Rotation vector φ (rad) with exp(S(φ)) = R."""
    cos_angle = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    angle = math.acos(cos_angle)
    w0, w1, w2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    phi = np.empty(3)
    if math.pi - angle < 1e-6:
        # near π: the axis from the column i of B = (R + I)/2 with the largest diagonal entry
        i = 0
        for j in range(1, 3):
            if R[j, j] > R[i, i]:
                i = j
        column_scale = 1.0 / math.sqrt(max(0.5 * (R[i, i] + 1.0), 1e-300))
        for r in range(3):
            phi[r] = 0.5 * (R[r, i] + (1.0 if r == i else 0.0)) * column_scale
        sign = -1.0 if phi[0] * w0 + phi[1] * w1 + phi[2] * w2 < 0.0 else 1.0  # the axis along w
        scale = sign * angle / math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    else:
        scale = 0.5 if angle < 1e-8 else angle / (2.0 * math.sin(angle))
        phi[0], phi[1], phi[2] = w0, w1, w2
    for r in range(3):
        phi[r] *= scale
    return phi


def rpy_to_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion [w, x, y, z] of ZYX Euler angles (rad): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


@jit
def rotation_to_rpy(R: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) in rad of a rotation matrix (for reporting only)."""
    pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


def transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """4×4 homogeneous transform of (R, p)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T

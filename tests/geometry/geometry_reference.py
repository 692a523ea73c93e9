"""Independent numpy references for the geometry tests: point-to-shape signed distances, support functions,
surface and interior samples, random shapes and poses. Nothing here calls uvms.geometry."""

from __future__ import annotations

import math

import numpy as np

from uvms.model.shapes import Box, Capsule, Cone, PlacedShape, Plane, Sphere


def random_rotation(rng) -> np.ndarray:
    quat = rng.normal(size=4)
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def random_shape(kind: str, rng):
    if kind == "sphere":
        return Sphere(rng.uniform(0.1, 0.5))
    if kind == "capsule":
        return Capsule(rng.uniform(0.05, 0.3), rng.uniform(0.1, 0.6))
    if kind == "box":
        return Box(tuple(rng.uniform(0.1, 0.6, 3)))
    if kind == "plane":
        return Plane()
    if kind == "cone":
        return Cone(rng.uniform(0.05, 0.2), rng.uniform(0.3, 0.6), rng.uniform(0.2, 0.6), rng.uniform(0.0, 0.03))
    raise ValueError(kind)


def fibonacci_directions(n: int) -> np.ndarray:
    """n unit vectors spread evenly over the sphere."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (1.0 + 5**0.5) * k
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


# --- signed distance of points to a placed shape (world) ---------------------------------------------------------
def local(placed: PlacedShape, P: np.ndarray) -> np.ndarray:
    return (np.atleast_2d(P) - placed.position_m) @ placed.rotation


def signed_distance(placed: PlacedShape, P: np.ndarray) -> np.ndarray:
    """Signed distance (negative inside) of points P (m, 3) to a shape in the world."""
    u = local(placed, P)
    s = placed.shape
    if isinstance(s, Sphere):
        return np.linalg.norm(u, axis=1) - s.radius_m
    if isinstance(s, Capsule):
        x = np.clip(u[:, 0], -s.half_length_m, s.half_length_m)
        return np.linalg.norm(u - np.stack([x, 0 * x, 0 * x], axis=1), axis=1) - s.radius_m
    if isinstance(s, Box):
        q = np.abs(u) - np.asarray(s.half_extents_m)
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    if isinstance(s, Plane):
        return u[:, 2]
    if isinstance(s, Cone):
        return cone_wall_distance(s, u) - 0.5 * s.wall_thickness_m
    raise TypeError(s)


def cone_wall_distance(cone: Cone, u: np.ndarray) -> np.ndarray:
    """Distance of local points to the funnel's mid-surface: 2-D point-to-segment in (axial, radial)."""
    P = np.stack([u[:, 0], np.hypot(u[:, 1], u[:, 2])], axis=1)
    S0 = np.array([0.0, cone.seat_radius_m])
    g = np.array([cone.depth_m, cone.mouth_radius_m - cone.seat_radius_m])
    t = np.clip((P - S0) @ g / (g @ g), 0.0, 1.0)
    return np.linalg.norm(P - (S0 + t[:, None] * g), axis=1)


def support(placed: PlacedShape, U: np.ndarray) -> np.ndarray:
    """h(u) = max over the shape of u·x, for unit directions U (m, 3) (a plane: +inf except along its normal)."""
    s = placed.shape
    p, R = placed.position_m, placed.rotation
    base = U @ p
    if isinstance(s, Sphere):
        return base + s.radius_m
    if isinstance(s, Capsule):
        ex = U @ R[:, 0]
        return base + s.half_length_m * np.abs(ex) + s.radius_m
    if isinstance(s, Box):
        return base + np.abs(U @ R) @ np.asarray(s.half_extents_m)
    if isinstance(s, Plane):
        along = U @ R[:, 2]
        return np.where(along > 1.0 - 1e-12, base, np.inf)
    raise TypeError(s)


def overlap(vehicle: PlacedShape, environment: PlacedShape, U: np.ndarray) -> np.ndarray:
    """The translation along each u that separates the vehicle shape from the environment shape:
    h_env(u) + h_vehicle(−u) (the penetration depth is its minimum over u)."""
    return support(environment, U) + support(vehicle, -U)


# --- samples -----------------------------------------------------------------------------------------------------
def surface_samples(placed: PlacedShape, n: int, around=None, rng=None) -> np.ndarray:
    """About n points on the shape's surface (a plane: a 6 m square patch under ``around``)."""
    s = placed.shape
    if isinstance(s, Sphere):
        u = s.radius_m * fibonacci_directions(n)
    elif isinstance(s, Capsule):
        r, h = s.radius_m, s.half_length_m
        n_caps = n // 3
        d = fibonacci_directions(n_caps)
        caps = r * d + np.where(d[:, :1] >= 0.0, h, -h) * np.array([1.0, 0.0, 0.0])
        m = int(math.sqrt(n - n_caps))
        x, phi = np.meshgrid(np.linspace(-h, h, m), np.linspace(0, 2 * math.pi, m, endpoint=False))
        tube = np.stack([x.ravel(), r * np.cos(phi.ravel()), r * np.sin(phi.ravel())], axis=1)
        u = np.concatenate([caps, tube])
    elif isinstance(s, Box):
        h = np.asarray(s.half_extents_m)
        m = int(math.sqrt(n / 6))
        g = np.linspace(-1.0, 1.0, m)
        a, b = (x.ravel() for x in np.meshgrid(g, g))
        faces = []
        for k in range(3):
            i, j = (k + 1) % 3, (k + 2) % 3
            for sign in (-1.0, 1.0):
                f = np.zeros((a.size, 3))
                f[:, k] = sign * h[k]
                f[:, i] = a * h[i]
                f[:, j] = b * h[j]
                faces.append(f)
        u = np.concatenate(faces)
    elif isinstance(s, Plane):
        centre = local(placed, np.asarray(around))[0] if around is not None else np.zeros(3)
        m = int(math.sqrt(n))
        a, b = (x.ravel() for x in np.meshgrid(np.linspace(-3, 3, m), np.linspace(-3, 3, m)))
        u = np.stack([a + centre[0], b + centre[1], 0 * a], axis=1)
    else:
        raise TypeError(s)
    return u @ placed.rotation.T + placed.position_m


def interior_samples(placed: PlacedShape, n: int, rng) -> np.ndarray:
    """n random points inside a sphere, capsule or box."""
    s = placed.shape
    if isinstance(s, Box):
        u = rng.uniform(-1, 1, (n, 3)) * np.asarray(s.half_extents_m)
    else:
        r = s.radius_m
        h = s.half_length_m if isinstance(s, Capsule) else 0.0
        d = rng.normal(size=(n, 3))
        d *= (r * rng.uniform(0, 1, n) ** (1 / 3) / np.linalg.norm(d, axis=1))[:, None]
        u = d + np.outer(rng.uniform(-h, h, n), [1.0, 0.0, 0.0])
    return u @ placed.rotation.T + placed.position_m


def min_overlap(vehicle: PlacedShape, environment: PlacedShape, rng, n: int = 20000) -> float:
    """The smallest separating translation over sampled directions, refined by a shrinking random search
    around the best one (an upper bound of the penetration depth that converges to it)."""
    U = fibonacci_directions(n)
    values = overlap(vehicle, environment, U)
    best_u, best = U[np.argmin(values)], values.min()
    step = 0.05
    for _ in range(60):
        trial = best_u + step * rng.normal(size=(200, 3))
        trial /= np.linalg.norm(trial, axis=1, keepdims=True)
        values = overlap(vehicle, environment, trial)
        if values.min() < best:
            best, best_u = values.min(), trial[np.argmin(values)]
        else:
            step *= 0.6
    return float(best)

"""Obstacle placements in the volume the whole vehicle sweeps (the safety study of issue 14).

The study puts its obstacle anywhere the hull passes, not only on the base's path: the obstacle-free run of a
docking scenario gives the hull's capsules at every sampled period; a point is *swept* when some capsule covers it
at some time. Centres are drawn uniformly in the bounding box of the sweep and kept when swept, and when they are
clear of the hull at the start and at the end of the run (an obstacle the vehicle starts next to gives no
guarantee, σ(0) < d_min; one in the docked pose leaves nothing to avoid it for: the study is about the obstacles
the vehicle must pass).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvms import dynamics
from uvms.model import layout as K


@dataclass(frozen=True)
class Sweep:
    """The capsules of the hull over a run: segment ends (n_times, n_capsules, 2, 3) and radii (n_capsules,)."""

    ends: np.ndarray
    radii: np.ndarray
    times_s: np.ndarray

    def clearance(self, points: np.ndarray, times: slice | None = None) -> np.ndarray:
        """The smallest distance of each point (n, 3) to the hull's surface over the chosen times (negative: the
        point is inside a capsule)."""
        ends = self.ends if times is None else self.ends[times]
        a = ends[:, :, 0].reshape(-1, 3)
        b = ends[:, :, 1].reshape(-1, 3)
        r = np.tile(self.radii, ends.shape[0])
        ab = b - a
        length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
        out = np.empty(len(points))
        for k, p in enumerate(np.asarray(points, dtype=float)):
            u = np.clip(np.einsum("ij,ij->i", p - a, ab) / length2, 0.0, 1.0)
            d = np.linalg.norm(a + u[:, None] * ab - p, axis=1) - r
            out[k] = d.min()
        return out


def hull_sweep(model, trajectory, every: int = 10) -> Sweep:
    """The hull's capsules (the model's capsule shapes) at every ``every``-th row of a trajectory."""
    shapes = [s for s in model.description.shapes if s.shape.kind == K.KIND_CAPSULE]
    nj = model.n_joints
    cols = (["base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz"]
            + [f"theta_{i + 1}_rad" for i in range(nj)])
    Q = np.column_stack([trajectory[c] for c in cols])[::every]
    times = np.asarray(trajectory["t_s"])[::every]
    ends = np.empty((len(Q), len(shapes), 2, 3))
    for k, q in enumerate(Q):
        T = dynamics.link_poses(model, q)
        for i, s in enumerate(shapes):
            R, p = T[s.link, :3, :3], T[s.link, :3, 3]
            axis = R @ s.rotation[:, 0] * s.shape.half_length_m
            centre = R @ s.position_m + p
            ends[k, i, 0], ends[k, i, 1] = centre - axis, centre + axis
    return Sweep(ends, np.array([s.shape.radius_m for s in shapes]), times)


def swept_placements(sweep: Sweep, count: int, seed: int = 0, clear_start_m: float = 0.6,
                     clear_end_m: float = 0.6, batch: int = 2000) -> tuple[np.ndarray, dict]:
    """``count`` centres uniformly in the swept volume, each at least ``clear_start_m`` from the hull at the start
    and ``clear_end_m`` from it at the end (module docstring); returns (centres (count, 3), how many draws each
    rule rejected)."""
    rng = np.random.default_rng(seed)
    lo = (sweep.ends.min(axis=(0, 1, 2)) - sweep.radii.max())
    hi = (sweep.ends.max(axis=(0, 1, 2)) + sweep.radii.max())
    kept: list[np.ndarray] = []
    rejected = {"not swept": 0, "near the start": 0, "near the end": 0}
    draws = 0
    while sum(len(k) for k in kept) < count:
        p = rng.uniform(lo, hi, size=(batch, 3))
        draws += batch
        swept = sweep.clearance(p) <= 0.0
        rejected["not swept"] += int((~swept).sum())
        p = p[swept]
        start_ok = sweep.clearance(p, slice(0, 1)) >= clear_start_m
        rejected["near the start"] += int((~start_ok).sum())
        p = p[start_ok]
        end_ok = sweep.clearance(p, slice(-1, None)) >= clear_end_m
        rejected["near the end"] += int((~end_ok).sum())
        kept.append(p[end_ok])
    centres = np.concatenate(kept)[:count]
    return centres, {"draws": draws, **rejected}


def placements_toml(centres: np.ndarray, comment: str = "") -> str:
    """``values = [[x, y, z], ...]`` for ``uvms sweep --vary 'obstacle.center_m=@FILE'``."""
    lines = [f"# {line}" for line in comment.splitlines()] + ["values = ["]
    lines += [f"  [{c[0]!r}, {c[1]!r}, {c[2]!r}]," for c in np.round(centres, 4).tolist()]
    return "\n".join(lines + ["]", ""])

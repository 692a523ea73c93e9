"""The 3-D scene of a run (inertial NED frame): the vehicle's outline, paths, docking station, obstacle.

Drawn with ``mpl_toolkits.mplot3d``. NED has z down, so the z axis is inverted ("down" is down in the plot);
the y axis is inverted as well, which makes the displayed frame (x, −y, −z) a proper rotation of NED
instead of a mirror image. The box aspect follows the data ranges, so lengths are true in every direction.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the "3d" projection)
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from uvms.viz import style as S
from uvms.viz.context import FigureContext, Log, evenly_spaced_rows, resolve
from uvms.viz.style import new_figure, no_data, status_note, style

MODULE_LENGTH_M = 0.2
"""Links shorter than this are drawn as joint modules (darker, thinner)."""


# --- geometry ---------------------------------------------------------------------------------------------
BOX_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if (a ^ b).bit_count() == 1]  # corners a, b
"""The 12 edges of a box as pairs of its corners, corner i at the signs (bit 0: x, bit 1: y, bit 2: z)."""


def box_corners(R: np.ndarray, p: np.ndarray, half_extents_m) -> np.ndarray:
    """(8, 3): the corners of a box of ``half_extents_m`` at the pose (R, p), corner i as in BOX_EDGES."""
    signs = np.array([[(c >> a) & 1 for a in range(3)] for c in range(8)]) * 2.0 - 1.0
    return p + (signs * np.asarray(half_extents_m, float)) @ np.asarray(R, float).T


def vehicle_outline(ctx: FigureContext) -> tuple[np.ndarray, np.ndarray, list[str], list[float]]:
    """What the figures draw of the vehicle, in link frames: (link index (m,), segment ends (m, 2, 3), colours,
    widths [pt]). A cylinder link is its axis from the frame origin along x for its length (a joint module, shorter
    than MODULE_LENGTH_M, darker and thinner); a general body is its collision shapes: a capsule its axis (width
    by its radius), a box its 12 edges, a sphere three diameters."""
    description = ctx.plant.description
    links, ends, colors, widths = [], [], [], []

    def add(link, p0, p1, color, width):
        links.append(link)
        ends.append((p0, p1))
        colors.append(color)
        widths.append(width)

    for i, link in enumerate(description.links):
        if link.kind == "cylinder":
            module = link.length_m < MODULE_LENGTH_M
            add(i, np.zeros(3), np.array([link.length_m, 0.0, 0.0]), S.JOINT_DOT if module else S.VEHICLE,
                4.5 if module else 5.0)
    for placed in description.shapes:
        if placed.link is None or description.links[placed.link].kind == "cylinder":
            continue
        R, p, shape = np.asarray(placed.rotation, float), np.asarray(placed.position_m, float), placed.shape
        kind = type(shape).__name__.lower()
        if kind == "capsule":
            h = shape.half_length_m * R[:, 0]
            add(placed.link, p - h, p + h, S.VEHICLE, float(np.clip(60.0 * shape.radius_m, 1.5, 6.0)))
        elif kind == "box":
            corners = box_corners(R, p, shape.half_extents_m)
            for a, b in BOX_EDGES:
                add(placed.link, corners[a], corners[b], S.VEHICLE, 1.2)
        elif kind == "sphere":
            for a in range(3):
                add(placed.link, p - shape.radius_m * R[:, a], p + shape.radius_m * R[:, a], S.VEHICLE, 1.2)
    return np.array(links, dtype=int), np.array(ends, dtype=float).reshape(-1, 2, 3), colors, widths


def link_segments(ctx: FigureContext, q: np.ndarray) -> np.ndarray:
    """(m, 2, 3): the vehicle's outline (:func:`vehicle_outline`) at q, world NED [m]."""
    from uvms.dynamics import link_poses

    T = link_poses(ctx.plant, q)
    links, ends, _, _ = vehicle_outline(ctx)
    R, p = T[links, :3, :3], T[links, :3, 3]
    return np.einsum("mij,mkj->mki", R, ends) + p[:, None, :]


def vehicle_segments(log: Log, ctx: FigureContext, rows) -> np.ndarray | None:
    """The outline's segments (len(rows), m, 2, 3) at the given samples; None without a plant model."""
    if ctx.plant is None or len(log) == 0:
        return None
    q = log.configurations()
    if q.shape[1] != ctx.plant.nq:
        return None
    out = []
    for k in rows:
        qk = q[k].copy()
        norm = np.linalg.norm(qk[3:7])
        if not np.all(np.isfinite(qk)) or norm == 0.0:
            out.append(np.full((len(vehicle_outline(ctx)[0]), 2, 3), np.nan))
            continue
        qk[3:7] /= norm
        out.append(link_segments(ctx, qk))
    return np.array(out)


def snapshot_rows(log: Log, n_snapshots: int) -> np.ndarray:
    """Sample indices of ``n_snapshots`` instants evenly spaced along the travelled path (base + camera arc
    length), first and last included, so a vehicle that waits (docked, or stopped) is not drawn on top of
    itself; evenly spaced in time when nothing moves."""
    n = len(log)
    if n == 0:
        return np.zeros(0, dtype=int)
    count = max(1, min(int(n_snapshots), n))
    travel = np.zeros(n)
    for prefix in ("base", "camera"):
        xyz = np.column_stack([log.get(f"{prefix}_{a}_m") for a in "xyz"])
        step = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
        travel[1:] += np.cumsum(np.nan_to_num(step))
    if travel[-1] <= 1e-9:
        return evenly_spaced_rows(n, count)
    levels = np.linspace(0.0, travel[-1], count)
    rows = np.searchsorted(travel, levels, side="left").clip(0, n - 1)
    rows[-1] = n - 1
    return np.unique(rows)


def sphere_mesh(center: np.ndarray, radius: float, n_u: int = 24, n_v: int = 12):
    """(X, Y, Z) grids of a sphere, for plot_wireframe / plot_surface."""
    u = np.linspace(0.0, 2.0 * np.pi, n_u + 1)
    v = np.linspace(0.0, np.pi, n_v + 1)
    X = center[0] + radius * np.outer(np.cos(u), np.sin(v))
    Y = center[1] + radius * np.outer(np.sin(u), np.sin(v))
    Z = center[2] + radius * np.outer(np.ones_like(u), np.cos(v))
    return X, Y, Z


def station_face(ctx: FigureContext, scale: float = 2.0) -> np.ndarray | None:
    """(4, 3) corners of the station face plate: a square of ``scale`` × the marker side in the face plane."""
    if ctx.station_position_m is None or ctx.station_rotation is None:
        return None
    side = ctx.marker_side_m if ctx.marker_side_m is not None else 0.3
    h = 0.5 * scale * side
    y, z = ctx.station_rotation[:, 1], ctx.station_rotation[:, 2]
    c = ctx.station_position_m
    return np.array([c + h * y - h * z, c - h * y - h * z, c - h * y + h * z, c + h * y + h * z])


def segment_colors(ctx: FigureContext) -> list[str]:
    return vehicle_outline(ctx)[2] if ctx.plant is not None else []


def segment_widths(ctx: FigureContext, scale: float = 1.0) -> list[float]:
    return [scale * w for w in vehicle_outline(ctx)[3]] if ctx.plant is not None else []


# --- drawing ----------------------------------------------------------------------------------------------
def draw_static(ax, ctx: FigureContext, *, wire_stride: int = 1) -> list[np.ndarray]:
    """Station face with markers, obstacle sphere (d_r, wireframe) and the translucent d_min sphere.

    Returns the points drawn (for the axis limits).
    """
    points: list[np.ndarray] = []
    face = station_face(ctx)
    if face is not None:
        ax.add_collection3d(Poly3DCollection([face], facecolor=S.STATION, edgecolor="0.25", alpha=0.35,
                                             linewidth=0.8))
        points.append(face)
    if ctx.markers_world_m is not None:
        m = ctx.markers_world_m
        loop = np.vstack([m, m[:1]])
        ax.plot(loop[:, 0], loop[:, 1], loop[:, 2], color="0.2", linewidth=0.8)
        ax.plot(m[:, 0], m[:, 1], m[:, 2], "o", color="gold", markeredgecolor="black", markersize=4)
        points.append(m)
    if ctx.docked_camera_position_m is not None:
        d = ctx.docked_camera_position_m
        ax.plot([d[0]], [d[1]], [d[2]], "*", color=S.CAMERA_PATH, markersize=9, markeredgecolor="black",
                markeredgewidth=0.5)
        points.append(d[None, :])
    for body in ctx.bodies:  # the environment's boxes (the station is its face, drawn above)
        if body.get("shape") == "box" and body.get("name") != "station":
            R, p = np.asarray(body["rotation"], float), np.asarray(body["position_m"], float)
            h = np.asarray(body["half_extents_m"], float)
            corners = box_corners(R, p, h)
            edges = [(corners[a], corners[b]) for a, b in BOX_EDGES]
            ax.add_collection3d(Line3DCollection(edges, colors="0.35", linewidths=0.9, gid=f"body_{body['name']}"))
            points.append(corners)
    if ctx.obstacle_enabled:
        c = ctx.obstacle_center_m
        X, Y, Z = sphere_mesh(c, ctx.obstacle_radius_m)
        ax.plot_wireframe(X, Y, Z, color=S.OBSTACLE, linewidth=0.5, alpha=0.75, rstride=wire_stride,
                          cstride=wire_stride)
        r = ctx.obstacle_radius_m
        if ctx.d_min_m is not None:
            X, Y, Z = sphere_mesh(c, ctx.d_min_m, 32, 16)
            ax.plot_surface(X, Y, Z, color=S.OBSTACLE, alpha=0.08, linewidth=0, shade=False)
            r = ctx.d_min_m
        points.append(np.array([c - r, c + r]))
    return points


def set_ned_limits(ax, points: list[np.ndarray], *, min_range_m: float = 0.8, pad_m: float = 0.15,
                   zoom: float = 0.95) -> None:
    """Limits around the points, equal scale on every axis (box aspect = data ranges), y and z inverted."""
    chunks = [p.reshape(-1, 3) for p in points if p is not None and p.size]
    pts = np.vstack(chunks) if chunks else np.zeros((1, 3))
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        pts = np.zeros((1, 3))
    lo, hi = pts.min(axis=0) - pad_m, pts.max(axis=0) + pad_m
    mid, half = 0.5 * (lo + hi), 0.5 * np.maximum(hi - lo, min_range_m)
    lo, hi = mid - half, mid + half
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(hi[1], lo[1])  # inverted: with z inverted too, the view is a rotation of NED, not a mirror
    ax.set_zlim(hi[2], lo[2])  # NED z down: down is down
    ax.set_box_aspect(tuple(hi - lo), zoom=zoom)


def label_ned_axes(ax) -> None:
    ax.set_xlabel("$x$ north [m]", labelpad=2)
    ax.set_ylabel("$y$ east [m]", labelpad=2)
    ax.set_zlabel("$z$ down [m]", labelpad=2)
    ax.tick_params(labelsize=7.0, pad=0)


def trajectory_3d(data, ctx: FigureContext | None = None, *, n_snapshots: int = 6, title: bool = True,
                  elev_deg: float = 28.0, azim_deg: float = -125.0) -> Figure:
    """3-D view of the docking manoeuvre (the scene behind the paper's Figs. 3-7; the paper has none).

    The vehicle's links at ``n_snapshots`` instants (evenly spaced along the travelled path, labelled with
    their times) with increasing opacity (the last one opaque), the base and camera paths, the docking station
    face with its markers and the docked camera position (star), the obstacle sphere of radius d_r (wireframe)
    and the translucent d_min sphere. Inertial NED, z down. One 3-D axes.
    """
    log, ctx = resolve(data, ctx)
    with style():
        fig = new_figure(7.0, 5.0, (0.02, 0.02, 0.04, 0.27))
        ax = fig.add_subplot(projection="3d")
        ax.view_init(elev=elev_deg, azim=azim_deg, vertical_axis="z")
        points = draw_static(ax, ctx)
        handles = []
        n = len(log)
        if n:
            base = np.column_stack([log.get("base_x_m"), log.get("base_y_m"), log.get("base_z_m")])
            target = "camera" if "camera_x_m" in log or "tool_x_m" not in log else "tool"  # the frame logged
            cam = np.column_stack([log.get(f"{target}_{a}_m") for a in "xyz"])
            ax.plot(base[:, 0], base[:, 1], base[:, 2], color=S.BASE_PATH, linewidth=1.3)
            ax.plot(cam[:, 0], cam[:, 1], cam[:, 2], color=S.CAMERA_PATH, linewidth=1.3, linestyle="--")
            ax.plot(*base[0], "o", color=S.BASE_PATH, markersize=4)
            ax.plot(*cam[0], "o", color=S.CAMERA_PATH, markersize=4)
            handles += [Line2D([], [], color=S.BASE_PATH, label="base path"),
                        Line2D([], [], color=S.CAMERA_PATH, linestyle="--", label=f"{target} path")]
            points += [base, cam]
            rows = snapshot_rows(log, n_snapshots)
            segs = vehicle_segments(log, ctx, rows)
            if segs is not None:
                alphas = np.linspace(0.25, 1.0, len(rows)) if len(rows) > 1 else np.ones(1)
                colors, widths = segment_colors(ctx), segment_widths(ctx)
                t = log.t
                for k, (row, seg, alpha) in enumerate(zip(rows, segs, alphas)):
                    ax.add_collection3d(Line3DCollection(seg, colors=colors, linewidths=widths, alpha=alpha,
                                                         capstyle="round", zorder=5, gid=f"vehicle_{row}"))
                    tail = seg[0, 0]  # label at the base's aft end
                    if np.all(np.isfinite(tail)):
                        ax.text(tail[0], tail[1], tail[2] - 0.1, f"{t[row]:.0f} s", fontsize=7, color="0.15",
                                alpha=min(1.0, alpha + 0.2), ha="center", va="bottom")
                    points.append(seg.reshape(-1, 3))
                handles.append(Line2D([], [], color=S.VEHICLE, linewidth=4.0,
                                      label=f"vehicle at {len(rows)} instants"))
        else:
            no_data(ax)
        if ctx.docked_camera_position_m is not None:
            handles.append(Line2D([], [], marker="*", color=S.CAMERA_PATH, linestyle="none",
                                  markeredgecolor="black", markersize=9, label=ctx.camera_target_label))
        if ctx.station_position_m is not None or ctx.markers_world_m is not None:
            handles.append(Patch(facecolor=S.STATION, edgecolor="0.25", alpha=0.5,
                                 label="station face, markers"))
        if ctx.obstacle_enabled:
            handles.append(Line2D([], [], color=S.OBSTACLE, linewidth=0.8, label=f"obstacle $d_r$ = "
                                  f"{ctx.obstacle_radius_m:.2f} m"))
            if ctx.d_min_m is not None:
                handles.append(Patch(facecolor=S.OBSTACLE, alpha=0.2,
                                     label=f"$d_\\min$ = {ctx.d_min_m:.2f} m"))
        set_ned_limits(ax, points, zoom=1.15)
        label_ned_axes(ax)
        ax.legend(handles=handles, loc="upper left", fontsize=7.5, framealpha=0.9)
        if title:
            fig.suptitle(f"{ctx.title} in 3-D (inertial NED frame, z down)", fontsize=10.0)
        if ctx.status != "ok":
            status_note(fig, ctx)
        return fig

"""The paper's Figures 3-7 (Section VI) from a run's log.

Each function takes a :class:`~uvms.sim.engine.Run`, or a
:class:`~uvms.sim.trajectory.Trajectory` with its :class:`~uvms.viz.context.FigureContext`, and returns a
:class:`matplotlib.figure.Figure` (never shown, never registered with pyplot). Columns are those of
``trajectory.csv`` (:func:`uvms.scenarios.docking.trajectory_columns`).
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from uvms.viz import style as S
from uvms.viz.context import FigureContext, resolve
from uvms.viz.style import make_room_below, new_figure, no_data, status_note, style, style_axes

TIME_LABEL = "time $t$ [s]"


def _title(fig: Figure, text: str, show: bool) -> None:
    if show:
        fig.suptitle(text, fontsize=10.0)


def _finish(fig: Figure, ctx: FigureContext) -> Figure:
    if ctx.status != "ok":
        make_room_below(fig)
        status_note(fig, ctx)
    return fig


def _time_limits(ax, t: np.ndarray) -> None:
    if len(t) > 1 and np.isfinite(t).all() and t[-1] > t[0]:
        ax.set_xlim(t[0], t[-1])


def _shade(ax, t: np.ndarray, on: np.ndarray, *, label: str | None, color: str = S.ACTIVE,
           alpha: float = 0.18) -> None:
    """Shade the time intervals where ``on`` holds (sample and hold: sample k holds until t[k+1]), as one
    artist however often the flag toggles."""
    on = np.nan_to_num(on) > 0.5
    if len(t) < 2 or not on.any():
        return
    edges = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    t_next = np.append(t[1:], t[-1] + (t[-1] - t[-2]))  # end of each sample's hold
    spans = [(t[a], t_next[b - 1] - t[a]) for a, b in zip(starts, stops)]
    ax.broken_barh(spans, (0.0, 1.0), transform=ax.get_xaxis_transform(), facecolor=color, alpha=alpha,
                   linewidth=0.0, label=label)


def fig3_feature_error(data, ctx: FigureContext | None = None, *, log_scale: bool = True, title: bool = True,
                       shade_activation: bool = True) -> Figure:
    """Paper Fig. 3: the Euclidean norm of the feature-point errors ‖p − p*‖ over time.

    ``feature_error_norm`` (normalized image coordinates, dimensionless) with the docking criterion dashed; on
    a log scale by default; with filtered features (``feature_error_filtered``, pixel noise) their error too, which
    the docking criterion then reads. With ``shade_activation`` the intervals where the obstacle task is active are
    shaded, so the ripples that the paper compares with Fig. 5 can be read off. One axes.
    """
    log, ctx = resolve(data, ctx)
    with style():
        fig = new_figure(6.4, 3.3, (0.62, 0.08, 0.42, 0.30 if title else 0.08))
        ax = fig.add_subplot()
        style_axes(ax)
        t, err = log.t, log.get("feature_error_norm")
        if shade_activation and ctx.obstacle_enabled:
            _shade(ax, t, log.get("obstacle_task_active"), label="obstacle task active")
        ax.plot(t, err, color=S.FEATURE, label=r"$\|\mathbf{p}-\mathbf{p}^*\|$", zorder=3)
        if "feature_error_filtered" in log:  # the features low-passed for the docking criterion (pixel noise)
            ax.plot(t, log["feature_error_filtered"], color="black", linewidth=1.0, zorder=4,
                    label=r"filtered, $\|\mathbf{p}_f-\mathbf{p}^*\|$ (criterion)")
        if ctx.docking_feature_error is not None:
            ax.axhline(ctx.docking_feature_error, color="black", linestyle="--", linewidth=1.0,
                       label=f"docking criterion ({ctx.docking_feature_error:g})")
        if log_scale and np.any(err[np.isfinite(err)] > 0):
            ax.set_yscale("log")
        if len(log) == 0:
            no_data(ax)
        _time_limits(ax, t)
        ax.set_xlabel(TIME_LABEL)
        ax.set_ylabel(r"$\|\mathbf{p}-\mathbf{p}^*\|$ [normalized]")
        ax.legend(loc="upper right")
        _title(fig, "Fig. 3: norm of the feature-point errors", title)
        return _finish(fig, ctx)


def fig4_image_features(data, ctx: FigureContext | None = None, *, title: bool = True) -> Figure:
    """Paper Fig. 4: the feature points in the image frame over time.

    The marker trajectories p (blue, start marked by an open circle, end by a dot) converge to the desired p*
    (red crosses). Plotted in pixels with the camera intrinsics; the axes are the image frame
    (width × height), v pointing down as in an image. One axes.
    """
    log, ctx = resolve(data, ctx)
    with style():
        aspect = ctx.height_px / ctx.width_px
        fig = new_figure(5.6, 5.6 * aspect + 0.35, (0.52, 0.16, 0.42, 0.44 if title else 0.2))
        ax = fig.add_subplot()
        style_axes(ax)
        px = log.features_px(ctx)  # (n, N, 2)
        for i in range(px.shape[1]):
            ax.plot(px[:, i, 0], px[:, i, 1], color=S.FEATURE, linewidth=1.3,
                    label=r"$\mathbf{p}$ (features)" if i == 0 else None)
        if len(log):
            ax.plot(px[0, :, 0], px[0, :, 1], "o", markersize=6, markerfacecolor="white",
                    markeredgecolor=S.FEATURE, markeredgewidth=1.4, label="start", zorder=4)
            ax.plot(px[-1, :, 0], px[-1, :, 1], "o", markersize=3.5, color=S.FEATURE, label="end", zorder=4)
        else:
            no_data(ax)
        star = ctx.p_star_px
        ax.plot(star[:, 0], star[:, 1], "x", color=S.DESIRED, markersize=9, markeredgewidth=2.0,
                label=r"$\mathbf{p}^*$ (desired)", zorder=5)
        for i, (u, v) in enumerate(star):
            ax.annotate(str(i + 1), (u, v), xytext=(6, 6), textcoords="offset points", color=S.DESIRED,
                        fontsize=8)
        ax.add_patch(Rectangle((0, 0), ctx.width_px, ctx.height_px, fill=False, edgecolor="black",
                               linewidth=1.2, zorder=6))
        ax.set_xlim(0, ctx.width_px)
        ax.set_ylim(ctx.height_px, 0)  # image v axis points down
        ax.set_aspect("equal")
        ax.set_xticks(np.linspace(0, ctx.width_px, 5))
        ax.set_yticks(np.linspace(0, ctx.height_px, 5))
        ax.set_xlabel("image $u$ [px]")
        ax.set_ylabel("image $v$ [px]")
        ax.legend(loc="lower right", ncol=2)
        size = f"{ctx.width_px}×{ctx.height_px} px"
        _title(fig, f"Fig. 4: feature points in the image frame ({size}) over time", title)
        return _finish(fig, ctx)


def fig5_obstacle(data, ctx: FigureContext | None = None, *, title: bool = True) -> Figure:
    """Paper Fig. 5: the obstacle-avoidance task, three stacked axes sharing time.

    Top: σ_obs, the distance between the base and the obstacle centre, with d_r (green, the actual safety
    limit) and d_min (red, the set-based constraint). Middle: the index k of the excluded (inactive) joint
    task (eqs. 26-28, 0 = none). Bottom: the obstacle-avoidance task activation. With the obstacle disabled
    the top axes says so. With set tasks on hull distances (``ctx.hull_tasks``) the top axes draws each task's σ
    (the hull's smooth-minimum clearance to its body) with its own d_min, against contact (0 m), and the bottom
    one the number of set tasks active, which is the number of joints the joint task gives up.
    """
    log, ctx = resolve(data, ctx)
    with style():
        legend_rows = -(-(len(ctx.hull_tasks) + 2) // 3) if ctx.hull_tasks else 1
        top = (0.25 if title else 0.03) + (0.27 * legend_rows if ctx.obstacle_enabled or ctx.hull_tasks else 0.05)
        fig = new_figure(6.4, 5.6, (0.72, 0.06, 0.42, top), gap_in=0.15, n_rows=3)
        axes = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [2.0, 1.2, 0.8]})
        for ax in axes:
            style_axes(ax)
        t = log.t
        ax = axes[0]
        sigma = log.get("obstacle_distance_m")
        hull = ctx.hull_tasks
        if hull:
            _hull_distances(ax, log, hull)
        elif ctx.obstacle_enabled:
            if np.isfinite(sigma).any():
                ax.plot(t, sigma, color=S.DISTANCE, label=r"$\sigma_\mathrm{obs}$")
            ax.axhline(ctx.obstacle_radius_m, color=S.SAFETY_LIMIT, linewidth=1.4,
                       label=f"$d_r$ = {ctx.obstacle_radius_m:.2f} m (actual safety limit)")
            if ctx.d_min_m is not None:
                ax.axhline(ctx.d_min_m, color=S.SET_BOUND, linewidth=1.4,
                           label=f"$d_\\min$ = {ctx.d_min_m:.2f} m (set-based constraint)")
            ax.set_ylim(bottom=0.0)
            ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, frameon=False, borderaxespad=0.2,
                      handlelength=1.5, columnspacing=1.2)
            if not np.isfinite(sigma).any():
                no_data(ax)
        else:
            no_data(ax, "obstacle disabled")
            ax.set_yticks([])
        ax.set_ylabel(r"hull clearance $\sigma_i$ [m]" if hull else r"$\sigma_\mathrm{obs}$ [m]")

        ax = axes[1]
        k = log.get("excluded_joint")
        ax.step(t, k, where="post", color="tab:blue", linewidth=1.0)
        n_joints = len(ctx.theta_C_rad) if ctx.theta_C_rad is not None else max(int(np.nanmax(k, initial=0)),
                                                                                 1)
        ax.set_ylim(-0.5, n_joints + 0.5)
        ax.set_yticks(range(0, n_joints + 1, 2 if n_joints > 4 else 1))
        ax.set_ylabel("excluded\njoint $k$ (0: none)")

        ax = axes[2]
        if hull:
            active = sum(np.nan_to_num(log.get(f"{task['name']}_task_active")) for task in hull)
            ax.step(t, active, where="post", color=S.ACTIVE, linewidth=1.0)
            ax.set_ylim(-0.15, len(hull) + 0.15)
            ax.set_yticks(range(len(hull) + 1))
            ax.set_ylabel("set tasks\nactive")
        else:
            active = log.get("obstacle_task_active")
            ax.step(t, active, where="post", color=S.ACTIVE, linewidth=1.0)
            ax.set_ylim(-0.15, 1.15)
            ax.set_yticks([0, 1], ["off", "on"])
            ax.set_ylabel("obstacle\ntask")
        ax.set_xlabel(TIME_LABEL)
        _time_limits(ax, t)
        if len(log) == 0:
            for a in axes[1:]:
                no_data(a)
        fig.align_ylabels(axes)
        _title(fig, "Fig. 5: hull clearances, excluded joint task and set-task activation" if hull else
               "Fig. 5: base-obstacle distance, excluded joint task and obstacle-task activation", title)
        return _finish(fig, ctx)


def _hull_distances(ax, log, tasks) -> None:
    """Each hull set task's σ (one colour per task) with its d_min (dashed, same colour) and contact (0 m)."""
    contact = matplotlib.colors.to_hex(S.SAFETY_LIMIT)
    colors = [c for c in matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
              if matplotlib.colors.to_hex(c) != contact]  # (the contact line keeps the safety limit's green)
    for i, task in enumerate(tasks):
        color = colors[i % len(colors)]
        ax.plot(log.t, log.get(f"{task['name']}_distance_m"), color=color, linewidth=1.0,
                label=f"{task['name']}")
        ax.axhline(task["d_min_m"], color=color, linestyle="--", linewidth=1.0)
    ax.axhline(0.0, color=S.SAFETY_LIMIT, linewidth=1.4, label="contact (0 m)")
    ax.plot([], [], color="gray", linestyle="--", linewidth=1.0, label="$d_\\min$ of each")
    ax.set_ylim(bottom=-0.02)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, frameon=False, borderaxespad=0.2,
              handlelength=1.5, columnspacing=1.2)


def _limit_lines(ax, limits: np.ndarray, unit: str, reverse: np.ndarray | None = None) -> None:
    """The actuators' limits dashed: +``limits`` and −``reverse`` (the magnitudes of the reverse limits; None:
    symmetric), one black pair when every actuator has the same, else one pair per actuator in its colour."""
    limits = np.asarray(limits, dtype=float)
    reverse = limits if reverse is None else np.asarray(reverse, dtype=float)
    if len(limits) and np.allclose(limits, limits[0]) and np.allclose(reverse, reverse[0]):
        hi, lo = float(limits[0]), float(reverse[0])
        label = f"±{hi:g} {unit} limit" if hi == lo else f"+{hi:g}/−{lo:g} {unit}"
        ax.axhline(hi, color="black", linestyle="--", linewidth=1.0, label=label)
        ax.axhline(-lo, color="black", linestyle="--", linewidth=1.0)
    else:
        for i, (hi, lo) in enumerate(zip(limits, reverse)):
            for value in (hi, -lo):
                ax.axhline(value, color=S.indexed_color(i), linestyle="--", linewidth=0.8)
    if len(limits):
        ax.set_ylim(-1.15 * float(np.max(reverse)), 1.15 * float(np.max(limits)))


def _vehicle_label(ctx: FigureContext) -> str:
    """The vehicle the figures name: the AIAUV (the paper's), else the vehicle's own name."""
    name = ctx.plant.description.name if ctx.plant is not None else "aiauv"
    return "the AIAUV" if name == "aiauv" else name


def fig6_actuators(data, ctx: FigureContext | None = None, *, title: bool = True) -> Figure:
    """Paper Fig. 6: the forces and torques produced by the AIAUV.

    Top: thruster forces T1…T7 [N]; bottom: joint torques τ1…τ8 [N m]; the actuator limits (±60 N, ±20 N m
    by default) dashed. The applied (saturated, lagged) commands are plotted, so saturation shows as flat
    tops. Two axes.
    """
    log, ctx = resolve(data, ctx)
    with style():
        fig = new_figure(6.8, 5.4, (0.54, 1.30, 0.42, 0.30 if title else 0.08), gap_in=0.10, n_rows=2)
        axes = fig.subplots(2, 1, sharex=True)
        t = log.t
        reverse = ctx.plant.reverse_thrust_limits_N if ctx.plant is not None and len(
            ctx.plant.reverse_thrust_limits_N) == len(ctx.thrust_limits_N) else None
        for ax, prefix, limits, back, sym, unit, ylabel in (
                (axes[0], "thrust", ctx.thrust_limits_N, reverse, "T", "N", "thruster force [N]"),
                (axes[1], "joint_torque", ctx.joint_torque_limits_Nm, None, r"\tau", "N m", "joint torque [N m]")):
            style_axes(ax)
            values = log.group(prefix)
            for i in range(values.shape[1]):
                ax.plot(t, values[:, i], color=S.indexed_color(i), linewidth=0.9,
                        label=f"${sym}_{{{i + 1}}}$")
            _limit_lines(ax, limits, unit, back)
            ax.set_ylabel(ylabel)
            ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), borderaxespad=0.0, handlelength=1.5)
            if len(log) == 0:
                no_data(ax)
        axes[1].set_xlabel(TIME_LABEL)
        _time_limits(axes[1], t)
        fig.align_ylabels(axes)
        _title(fig, f"Fig. 6: forces and torques produced by {_vehicle_label(ctx)}", title)
        return _finish(fig, ctx)


def fig7_joint_angles(data, ctx: FigureContext | None = None, *, title: bool = True) -> Figure:
    """Paper Fig. 7: the joint angles θ1…θ8 [deg], with the C-shape reference θ_C dashed in their colours.

    One axes.
    """
    log, ctx = resolve(data, ctx)
    with style():
        fig = new_figure(6.8, 3.6, (0.46, 1.12, 0.42, 0.30 if title else 0.08))
        ax = fig.add_subplot()
        style_axes(ax)
        t = log.t
        theta_deg = np.degrees(log.group("theta"))
        for i in range(theta_deg.shape[1]):
            ax.plot(t, theta_deg[:, i], color=S.indexed_color(i), linewidth=1.2,
                    label=f"$\\theta_{{{i + 1}}}$")
        if ctx.theta_C_rad is not None:
            for i, ref in enumerate(np.degrees(ctx.theta_C_rad)):
                ax.axhline(ref, color=S.indexed_color(i), linestyle="--", linewidth=0.9, alpha=0.9)
            ax.plot([], [], color="0.3", linestyle="--", linewidth=0.9, label=r"$\theta_C$ (dashed)")
        if len(log) == 0:
            no_data(ax)
        _time_limits(ax, t)
        ax.set_xlabel(TIME_LABEL)
        ax.set_ylabel(r"joint angle $\theta_i$ [deg]")
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), borderaxespad=0.0, handlelength=1.5)
        shape = "C-shape" if _vehicle_label(ctx) == "the AIAUV" else "posture"
        _title(fig, f"Fig. 7: joint angles and the {shape} reference", title)
        return _finish(fig, ctx)


__all__ = ["fig3_feature_error", "fig4_image_features", "fig5_obstacle", "fig6_actuators",
           "fig7_joint_angles"]

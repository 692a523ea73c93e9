"""The figures of an insertion (uvms.scenarios.insertion): the contact forces over time, the probe's path in the
funnel, and the compliance check of the seated hold. They read the log's contact and probe columns and the
scene's ``insertion`` entry (the funnel, the probe, K_c δ, the phase times)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from uvms.viz.context import FigureContext, resolve
from uvms.viz.style import new_figure, no_data, status_note, style, style_axes

TIME_LABEL = "time $t$ [s]"


def _insertion(ctx: FigureContext) -> dict:
    return ctx.insertion or {}


def _phase_lines(ax, ins: dict) -> None:
    for key, label, color in (("insertion_start_s", "insertion starts", "0.4"), ("latch_time_s", "latched",
                                                                                   "tab:green")):
        t = ins.get(key)
        if t is not None and np.isfinite(t):
            ax.axvline(t, color=color, linestyle=":", linewidth=1.2, label=label)


def _finish(fig: Figure, ctx: FigureContext) -> Figure:
    if ctx.status != "ok":
        status_note(fig, ctx)
    return fig


def fig_contact_forces(data, ctx: FigureContext | None = None, *, title: bool = True) -> Figure:
    """The magnitude of each body's total contact force on the vehicle over time, from the insertion's start,
    with K_c δ dashed."""
    log, ctx = resolve(data, ctx)
    ins = _insertion(ctx)
    with style():
        fig = new_figure(6.4, 3.3)
        ax = fig.add_subplot()
        style_axes(ax)
        t = log.t
        start = ins.get("insertion_start_s")
        keep = t >= start - 1.0 if start is not None and np.isfinite(start) else np.ones(len(t), bool)
        drawn = False
        for column in log.columns:
            if column.endswith("_contact_force_N"):
                values = log.get(column)
                if np.nanmax(values, initial=0.0) > 0.0:
                    ax.plot(t[keep], values[keep], label=column.removesuffix("_contact_force_N"))
                    drawn = True
        if ins.get("target_force_N") is not None:
            ax.axhline(ins["target_force_N"], color="black", linestyle="--", linewidth=1.0,
                       label=r"$K_c\,\delta$" + f" = {ins['target_force_N']:g} N")
        _phase_lines(ax, ins)
        if not drawn:
            no_data(ax, "no contact")
        ax.set_xlabel(TIME_LABEL)
        ax.set_ylabel("contact force [N]")
        ax.legend(loc="upper right", fontsize=8)
        if title:
            fig.suptitle("Contact forces during the insertion", fontsize=10.0)
        return _finish(fig, ctx)


def _funnel_outline(ax, ins: dict, side: bool) -> None:
    r0, r1, depth = ins.get("seat_radius_m"), ins.get("mouth_radius_m"), ins.get("depth_m")
    if r0 is None:
        return
    if side:  # the wall in the (y, axial) half planes, and the face
        for sign in (1.0, -1.0):
            ax.plot([sign * r0, sign * r1], [0.0, depth], color="0.35", linewidth=2.5)
        ax.axhline(0.0, color="0.35", linewidth=1.0)
    else:  # the seat and mouth circles
        a = np.linspace(0.0, 2.0 * np.pi, 200)
        for r, style_ in ((r0, "-"), (r1, "--")):
            ax.plot(r * np.cos(a), r * np.sin(a), color="0.35", linestyle=style_, linewidth=1.2)


def fig_probe_path(data, ctx: FigureContext | None = None, *, title: bool = True) -> Figure:
    """The probe's tip in the funnel frame from the insertion's start: side view (y across the axis against
    the axial distance from the seat) and front view (y, z as seen down the axis), with the funnel's outline."""
    log, ctx = resolve(data, ctx)
    ins = _insertion(ctx)
    with style():
        fig = new_figure(8.0, 3.8)
        side, front = fig.subplots(1, 2)
        for ax in (side, front):
            style_axes(ax)
        if "probe_axial_m" not in log.columns or len(log) == 0:
            no_data(side)
            no_data(front)
            return _finish(fig, ctx)
        t = log.t
        start = ins.get("insertion_start_s")
        keep = t >= start if start is not None and np.isfinite(start) else np.ones(len(t), bool)
        x, y, z = (log.get(c)[keep] for c in ("probe_axial_m", "probe_y_m", "probe_z_m"))
        _funnel_outline(side, ins, True)
        side.plot(y, x, color="tab:purple", label="probe tip")
        side.set_xlabel("across the axis, $y_f$ [m]")
        side.set_ylabel("from the seat along the axis [m]")
        side.set_aspect("equal", adjustable="datalim")
        _funnel_outline(front, ins, False)
        front.plot(y, z, color="tab:purple")
        if len(y):
            front.plot(y[-1], z[-1], "o", color="tab:purple", markersize=4)
        front.set_xlabel("$y_f$ [m]")
        front.set_ylabel("$z_f$ [m]")
        front.set_aspect("equal", adjustable="datalim")
        side.legend(loc="upper right", fontsize=8)
        if title:
            fig.suptitle("The probe in the funnel: side and front views", fontsize=10.0)
        return _finish(fig, ctx)


def fig_compliance(data, ctx: FigureContext | None = None, *, title: bool = True) -> Figure:
    """The compliance check: the seat's contact force against K_c δ with the ±5 % band, over the insertion."""
    log, ctx = resolve(data, ctx)
    ins = _insertion(ctx)
    with style():
        fig = new_figure(6.4, 3.3)
        ax = fig.add_subplot()
        style_axes(ax)
        target = ins.get("target_force_N")
        if "station_contact_force_N" not in log.columns or target is None or len(log) == 0:
            no_data(ax)
            return _finish(fig, ctx)
        t = log.t
        start = ins.get("insertion_start_s", np.nan)
        keep = t >= start if np.isfinite(start) else np.ones(len(t), bool)
        ax.axhspan(0.95 * target, 1.05 * target, color="tab:green", alpha=0.15, label=r"$K_c\,\delta$ ± 5 %")
        ax.axhline(target, color="black", linestyle="--", linewidth=1.0, label=r"$K_c\,\delta$")
        ax.plot(t[keep], log.get("station_contact_force_N")[keep], color="tab:blue", label="seat force")
        _phase_lines(ax, ins)
        ax.set_xlabel(TIME_LABEL)
        ax.set_ylabel("force [N]")
        ax.legend(loc="lower right", fontsize=8)
        if title:
            fig.suptitle(f"Compliance: K_c = {ins.get('axial_stiffness_N_m', float('nan')):g} N/m, "
                         f"δ = {ins.get('preload_m', float('nan')):g} m", fontsize=10.0)
        return _finish(fig, ctx)

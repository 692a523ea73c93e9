"""Every figure of a run, rendered in memory one by one (:func:`figure_files`, which the run folder writer
:func:`uvms.scenarios.write_run_folder` uses) or written into a folder (:func:`write_figures`)."""

from __future__ import annotations

import io
from collections.abc import Callable
from functools import partial
from pathlib import Path

from uvms.atomic import write_bytes_atomic
from uvms.viz.animation import animation_gif
from uvms.viz.context import FigureContext, resolve
from uvms.viz.figures import (
    fig3_feature_error,
    fig4_image_features,
    fig5_obstacle,
    fig6_actuators,
    fig7_joint_angles,
)
from uvms.viz.insertion import fig_compliance, fig_contact_forces, fig_probe_path
from uvms.viz.scene import trajectory_3d
from uvms.viz.style import style

FIGURES = {
    "fig3_feature_error": fig3_feature_error,
    "fig4_image_features": fig4_image_features,
    "fig5_obstacle": fig5_obstacle,
    "fig6_actuators": fig6_actuators,
    "fig7_joint_angles": fig7_joint_angles,
    "trajectory_3d": trajectory_3d,
}
"""File stem → figure function of the paper's figures, in the order they are written."""
MORE_FIGURES = {
    "fig_contact_forces": fig_contact_forces,
    "fig_probe_path": fig_probe_path,
    "fig_compliance": fig_compliance,
}
"""The figures of an insertion (:mod:`uvms.viz.insertion`), written when a scenario names them."""

ANIMATION_NAME = "animation"


def figure_files(run, *, animation: bool = False, ctx: FigureContext | None = None,
                 formats: tuple[str, ...] = ("png",), dpi: float = 120.0, fps: float = 12.0,
                 max_frames: int = 150, names: tuple[str, ...] | None = None
                 ) -> dict[str, Callable[[], dict[str, bytes]]]:
    """The figures ``names`` of :data:`FIGURES` (default: all, the paper's) of a run, not drawn yet: {name:
    render}, in the order they are written. ``render()`` draws
    that figure and returns its files, {file name: content}: ``<name>.<fmt>`` for each format of ``formats``
    (``fig3_feature_error.png``; with ``formats=("png", "pdf")`` also ``.pdf``, whose TrueType fonts take most of
    the time), ``animation.gif`` for the animation (planned with ``animation`` and a log that is not empty).

    ``run``: a :class:`~uvms.sim.engine.Run`, or a Trajectory with ``ctx`` (e.g. from :func:`uvms.viz.load_run_folder`). Works for
    a run without an obstacle and for a failed, short run. Figures are detached from pyplot and dropped once
    rendered. The run folder writer (:func:`uvms.sim.runfolder.write_run`) writes each figure's files as soon as
    it is drawn, so an interrupt costs only the figures not drawn yet.
    """
    known = FIGURES | MORE_FIGURES
    unknown = set(names or ()) - set(known)
    if unknown:
        raise ValueError(f"unknown figures {sorted(unknown)}; known: {list(known)}")
    log, ctx = resolve(run, ctx)
    plan = {name: partial(_render_figure, make, name, log, ctx, formats, dpi) for name, make in known.items()
            if (name in FIGURES if names is None else name in names)}
    if animation and len(log) > 0:
        plan[ANIMATION_NAME] = lambda: {f"{ANIMATION_NAME}.gif": animation_gif(log, ctx, fps=fps,
                                                                              max_frames=max_frames)}
    return plan


def write_figures(run, out_dir: str | Path, *, animation: bool = False, ctx: FigureContext | None = None,
                  formats: tuple[str, ...] = ("png",), dpi: float = 120.0, fps: float = 12.0,
                  max_frames: int = 150, names: tuple[str, ...] | None = None) -> dict[str, list[str]]:
    """Write the figures ``names`` (default: all) of :func:`figure_files` (and, with ``animation``,
    ``animation.gif``) into ``out_dir``; return {name: [paths]}. Each file is written whole (temporary file and
    rename).

    Paths are strings (JSON-ready for ``summary.json``): ``out_dir`` joined with the file name.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[str]] = {}
    plan = figure_files(run, animation=animation, ctx=ctx, formats=formats, dpi=dpi, fps=fps, max_frames=max_frames,
                        names=names)
    for name, render in plan.items():
        written[name] = []
        for file_name, data in render().items():
            write_bytes_atomic(out / file_name, data)
            written[name].append(str(out / file_name))
    return written


def _render_figure(make, name: str, log, ctx: FigureContext, formats: tuple[str, ...],
                   dpi: float) -> dict[str, bytes]:
    """Draw one figure and save it in each format, in memory: {file name: content}."""
    fig = make(log, ctx)
    files = {}
    with style():  # savefig-time settings (TrueType fonts in PDFs)
        for fmt in formats:
            buffer = io.BytesIO()
            fig.savefig(buffer, dpi=dpi, format=fmt, metadata=_metadata(fmt, name))
            files[f"{name}.{fmt}"] = buffer.getvalue()
    fig.clear()
    return files


def _metadata(fmt: str, name: str) -> dict | None:
    if fmt == "pdf":
        return {"Title": name, "Creator": "uvms.viz", "CreationDate": None}  # reproducible PDFs
    if fmt == "png":
        return {"Software": "uvms.viz"}
    return None

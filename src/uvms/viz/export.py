"""Write the figures of a run into its folder (called by :func:`uvms.scenarios.write_run_folder`)."""

from __future__ import annotations

from pathlib import Path

from uvms.viz.animation import write_animation
from uvms.viz.context import FigureContext, resolve
from uvms.viz.figures import (
    fig3_feature_error,
    fig4_image_features,
    fig5_obstacle,
    fig6_actuators,
    fig7_joint_angles,
)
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
"""File stem → figure function, in the order they are written."""

ANIMATION_NAME = "animation"


def write_figures(run, out_dir: str | Path, *, animation: bool = True, ctx: FigureContext | None = None,
                  formats: tuple[str, ...] = ("png", "pdf"), dpi: float = 120.0, fps: float = 12.0,
                  max_frames: int = 150, names: tuple[str, ...] | None = None) -> dict[str, list[str]]:
    """Write the figures ``names`` of :data:`FIGURES` (default: all, the paper's) and ``animation.gif`` into
    ``out_dir``; return {name: [paths]}.

    ``run``: a :class:`~uvms.sim.engine.Run`, or a Trajectory with ``ctx`` (e.g. from :func:`uvms.viz.load_run_folder`). Each
    figure goes out in every format of ``formats`` (``fig3_feature_error.png``, ``.pdf``, ...). Works for a
    run without an obstacle and for a failed, short run. Figures are detached from pyplot and dropped once
    written.
    Paths are strings (JSON-ready for ``summary.json``): ``out_dir`` joined with the file name.
    """
    log, ctx = resolve(run, ctx)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[str]] = {}
    unknown = set(names or ()) - set(FIGURES)
    if unknown:
        raise ValueError(f"unknown figures {sorted(unknown)}; known: {list(FIGURES)}")
    for name, make in FIGURES.items():
        if names is not None and name not in names:
            continue
        fig = make(log, ctx)
        paths = []
        with style():  # savefig-time settings (TrueType fonts in PDFs)
            for fmt in formats:
                p = out / f"{name}.{fmt}"
                fig.savefig(p, dpi=dpi, format=fmt, metadata=_metadata(fmt, name))
                paths.append(str(p))
        fig.clear()
        written[name] = paths
    if animation and len(log) > 0:
        p = write_animation(log, out / f"{ANIMATION_NAME}.gif", ctx, fps=fps, max_frames=max_frames)
        written[ANIMATION_NAME] = [str(p)]
    return written


def _metadata(fmt: str, name: str) -> dict | None:
    if fmt == "pdf":
        return {"Title": name, "Creator": "uvms.viz", "CreationDate": None}  # reproducible PDFs
    if fmt == "png":
        return {"Software": "uvms.viz"}
    return None

"""One look for every figure: colours (from :mod:`uvms.viz.colors`), fonts, the figure factory (no pyplot, so no
backend is chosen here)."""

from __future__ import annotations

from contextlib import contextmanager

import matplotlib as mpl
from matplotlib.figure import Figure

from uvms.viz.colors import (  # noqa: F401  (the colours, re-exported: figures use style.FEATURE, ...)
    ACTIVE,
    BASE_PATH,
    CAMERA_PATH,
    DESIRED,
    DISTANCE,
    FEATURE,
    INDEXED,
    JOINT_DOT,
    OBSTACLE,
    SAFETY_LIMIT,
    SET_BOUND,
    STATION,
    VEHICLE,
    indexed_color,
)

RC = {
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "legend.framealpha": 0.9,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "lines.linewidth": 1.2,
    "axes.linewidth": 0.8,
    "grid.linewidth": 0.5,
    "grid.alpha": 0.5,
    "mathtext.fontset": "dejavusans",
    "pdf.fonttype": 42,  # TrueType in PDFs (editable text, accepted by IEEE)
    "svg.fonttype": "none",
}

TICK_LABEL_SIZE = 8.0


@contextmanager
def style():
    """Apply the uvms figure style while figures are built."""
    with mpl.rc_context(RC):
        yield


def new_figure(width_in: float, height_in: float, margins_in: tuple[float, float, float, float] | None = None,
               gap_in: float = 0.0, n_rows: int = 1) -> Figure:
    """A figure detached from pyplot (the caller's backend and figure manager are untouched).

    ``margins_in`` = (left, right, bottom, top) [in] fixes where the axes go (``gap_in`` between the ``n_rows``
    rows of a column of axes); without, the layout is constrained (computed at every draw from the extents of every
    text: a third of the time a figure takes to draw). The paper's figures have fixed margins, measured from their
    constrained layout with room to spare, as their tick labels do not change width with the data.

    Save it with ``fig.savefig(...)``; in a notebook with the inline backend ``display(fig)`` shows it.
    """
    if margins_in is None:
        return Figure(figsize=(width_in, height_in), layout="constrained")
    left, right, bottom, top = margins_in
    mean_height = (height_in - bottom - top - (n_rows - 1) * gap_in) / n_rows
    fig = Figure(figsize=(width_in, height_in))
    fig.subplots_adjust(left=left / width_in, right=1.0 - right / width_in, bottom=bottom / height_in,
                        top=1.0 - top / height_in, hspace=gap_in / mean_height)
    return fig


def make_room_below(fig: Figure, height_in: float = 0.12) -> None:
    """Raise the axes of a figure by ``height_in`` (for a note at its foot), whatever its layout."""
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.set(rect=(0.0, height_in / fig.get_figheight(), 1.0, 1.0 - height_in / fig.get_figheight()))
        return
    params = fig.subplotpars
    fig.subplots_adjust(bottom=params.bottom + height_in / fig.get_figheight())


def style_axes(ax, *, grid: bool = True) -> None:
    """Grid and tick sizes (ticks are created lazily at draw time, so set them explicitly)."""
    if grid:
        ax.grid(True, which="major", linewidth=0.5, alpha=0.5)
    ax.tick_params(labelsize=TICK_LABEL_SIZE, direction="in", top=False, right=False)


def status_note(fig: Figure, ctx) -> None:
    """A red note on the figure of a failed run (why it ended)."""
    if ctx.status != "ok":
        reason = ctx.reason if len(ctx.reason) <= 110 else ctx.reason[:107] + "..."
        fig.text(0.995, 0.003, f"run {ctx.status}: {reason}", ha="right", va="bottom", fontsize=7.0,
                 color="tab:red")


def no_data(ax, message: str = "no data") -> None:
    text = ax.text2D if hasattr(ax, "text2D") else ax.text  # 3-D axes place 2-D text with text2D
    text(0.5, 0.5, message, transform=ax.transAxes, ha="center", va="center", fontsize=10.0, color="0.4")

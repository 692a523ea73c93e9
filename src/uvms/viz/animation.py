"""An animated GIF replay of a run from its log: the 3-D scene (left) and the image plane (right).

Frames are subsampled to at most ``max_frames``. Speed: the static scene (axes, ticks, station, obstacle) is
rendered once into a cached background; each frame restores it and draws only the moving artists (vehicle,
trails, markers, clock) — a full 3-D redraw costs about 40 ms a frame, the blitted one a few ms. The writer
is a :class:`~matplotlib.animation.PillowWriter` that takes the canvas buffer as drawn instead of rendering
the figure a second time.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from mpl_toolkits.mplot3d.art3d import Line3DCollection
from PIL import Image

from uvms.atomic import write_bytes_atomic
from uvms.viz import style as S
from uvms.viz.context import FigureContext, evenly_spaced_rows, resolve
from uvms.viz.scene import (
    draw_static,
    label_ned_axes,
    segment_colors,
    segment_widths,
    set_ned_limits,
    vehicle_segments,
)
from uvms.viz.style import style


def frame_rows(n_samples: int, max_frames: int) -> np.ndarray:
    """Sample indices of the frames: evenly spaced, first and last included, at most ``max_frames``."""
    return evenly_spaced_rows(n_samples, max_frames)


class _BlitCanvas(FigureCanvasAgg):
    """An Agg canvas whose ``draw_idle`` redraws only the moving artists over a cached background."""

    def __init__(self, figure):
        super().__init__(figure)
        self._background = None
        self._moving: list = []

    def cache_background(self, moving: list) -> None:
        """Render everything but ``moving`` once and keep it; :meth:`draw_idle` draws ``moving`` on top."""
        for artist in moving:
            artist.set_animated(True)
        self.draw()
        self._background = self.copy_from_bbox(self.figure.bbox)
        self._moving = list(moving)

    def draw_idle(self, *args, **kwargs):
        if self._background is None:
            return super().draw_idle(*args, **kwargs)
        self.restore_region(self._background)
        renderer = self.get_renderer()
        for artist in self._moving:
            if hasattr(artist, "do_3d_projection"):  # 3-D collections project their segments before drawing
                artist.do_3d_projection()
            artist.draw(renderer)


PALETTE_COLORS = (S.FEATURE, S.DESIRED, S.ACTIVE, S.BASE_PATH, S.CAMERA_PATH, S.VEHICLE, S.JOINT_DOT,
                  S.OBSTACLE, S.STATION, "gold", "black", "white")
"""Colours kept exact in the GIF palette (the rest of the palette is fitted to sample frames)."""


def shared_palette(frames: list[Image.Image], fixed=PALETTE_COLORS, n_samples: int = 4) -> Image.Image:
    """One 256-colour palette for every frame: the style colours exactly, the rest by median cut of a few
    frames. Mapping a frame onto a given palette costs under a millisecond; an adaptive palette per frame
    (Pillow's default for RGB frames) costs about 20 ms."""
    rgb = [tuple(int(round(255 * c)) for c in to_rgb(color)) for color in fixed]
    picks = [frames[int(i)] for i in np.unique(np.linspace(0, len(frames) - 1, min(n_samples, len(frames))))]
    w, h = picks[0].size
    mosaic = Image.new("RGB", (w, h * len(picks)))
    for i, frame in enumerate(picks):
        mosaic.paste(frame, (0, h * i))
    fitted = mosaic.quantize(256 - len(rgb), method=Image.Quantize.MEDIANCUT).getpalette()
    fitted = fitted[: 3 * (256 - len(rgb))]
    palette = Image.new("P", (1, 1))
    palette.putpalette(fitted + [v for color in rgb for v in color])
    return palette


class _CanvasPillowWriter(PillowWriter):
    """PillowWriter that grabs the canvas as drawn by the animation (no second render per frame), writes every
    frame on one shared palette, and writes into a binary file object as well as to a path."""

    def setup(self, fig, outfile, dpi=None):
        # PillowWriter's setup checks that outfile is a path in an existing folder; the GIF is written by finish
        self.outfile, self.fig, self.dpi, self._frames = outfile, fig, fig.dpi if dpi is None else dpi, []

    def grab_frame(self, **savefig_kwargs):
        canvas = self.fig.canvas
        w, h = canvas.get_width_height(physical=True)
        self._frames.append(Image.frombuffer("RGBA", (w, h), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
                            .convert("RGB"))

    def finish(self):
        palette = shared_palette(self._frames)
        frames = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in self._frames]
        frames[0].save(self.outfile, format="GIF", save_all=True, append_images=frames[1:],
                       duration=int(1000 / self.fps), loop=0)


def write_animation(data, path: str | Path, ctx: FigureContext | None = None, **options) -> Path:
    """Write the animated GIF of :func:`animation_gif` to ``path`` (whole: temporary file and rename); return
    the path. ``options``: those of :func:`animation_gif`."""
    gif = animation_gif(data, ctx, **options)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, gif)
    return path


def animation_gif(data, ctx: FigureContext | None = None, *, fps: float = 12.0, max_frames: int = 150,
                  dpi: float = 80.0, elev_deg: float = 28.0, azim_deg: float = -125.0) -> bytes:
    """An animated GIF of the run (3-D scene left, image plane with p and p* right), as the bytes of the file.

    ``data``: a :class:`~uvms.sim.engine.Run`, or a Trajectory with ``ctx``. At most ``max_frames`` frames, evenly subsampled,
    played at ``fps`` frames per second. Uses FuncAnimation and PillowWriter on a figure detached from pyplot.
    """
    log, ctx = resolve(data, ctx)
    if len(log) == 0:
        raise ValueError("cannot animate an empty trajectory")
    rows = frame_rows(len(log), max_frames)
    t = log.t
    base = np.column_stack([log.get("base_x_m"), log.get("base_y_m"), log.get("base_z_m")])
    cam = np.column_stack([log.get("camera_x_m"), log.get("camera_y_m"), log.get("camera_z_m")])
    px = log.features_px(ctx)
    err = log.get("feature_error_norm")
    active = np.nan_to_num(log.get("obstacle_task_active")) > 0.5
    segs = vehicle_segments(log, ctx, rows)

    with style():
        fig = Figure(figsize=(10.0, 4.4), dpi=dpi)
        canvas = _BlitCanvas(fig)
        ax3 = fig.add_axes((0.02, 0.0, 0.57, 0.93), projection="3d")
        ax3.view_init(elev=elev_deg, azim=azim_deg, vertical_axis="z")
        axi = fig.add_axes((0.62, 0.13, 0.36, 0.72))

        points = draw_static(ax3, ctx, wire_stride=2)
        ax3.plot(base[:, 0], base[:, 1], base[:, 2], color="0.6", linewidth=0.8, linestyle=":")
        trail_base, = ax3.plot([], [], [], color=S.BASE_PATH, linewidth=1.3)
        trail_cam, = ax3.plot([], [], [], color=S.CAMERA_PATH, linewidth=1.1, linestyle="--")
        body = None
        if segs is not None:
            body = Line3DCollection(segs[0], colors=segment_colors(ctx), linewidths=segment_widths(ctx, 0.8),
                                    capstyle="round")
            ax3.add_collection3d(body)
            points.append(segs.reshape(-1, 3))
        points += [base, cam]
        set_ned_limits(ax3, points, zoom=1.2)
        label_ned_axes(ax3)

        S.style_axes(axi)
        axi.add_patch(Rectangle((0, 0), ctx.width_px, ctx.height_px, fill=False, edgecolor="black",
                                linewidth=1.2))
        star = ctx.p_star_px
        axi.plot(star[:, 0], star[:, 1], "x", color=S.DESIRED, markersize=9, markeredgewidth=2.0,
                 label=r"$\mathbf{p}^*$")
        trails = [axi.plot([], [], color=S.FEATURE, linewidth=1.0, alpha=0.6)[0] for _ in range(px.shape[1])]
        now, = axi.plot([], [], "o", color=S.FEATURE, markersize=6, label=r"$\mathbf{p}$")
        axi.set_xlim(0, ctx.width_px)
        axi.set_ylim(ctx.height_px, 0)
        axi.set_aspect("equal")
        axi.set_xlabel("image $u$ [px]")
        axi.set_ylabel("image $v$ [px]")
        axi.legend(loc="lower right")
        axi.set_title("camera image", fontsize=9)
        clock = fig.text(0.5, 0.955, "", ha="center", va="center", fontsize=10)
        status = axi.text(0.02, 0.97, "", transform=axi.transAxes, ha="left", va="top", fontsize=8.5,
                          color=S.ACTIVE, fontweight="bold")
        moving = [trail_base, trail_cam, *trails, now, clock, status] + ([body] if body is not None else [])
        canvas.cache_background(moving)

        def update(frame: int):
            k = int(rows[frame])
            sl = slice(0, k + 1)
            trail_base.set_data_3d(base[sl, 0], base[sl, 1], base[sl, 2])
            trail_cam.set_data_3d(cam[sl, 0], cam[sl, 1], cam[sl, 2])
            if body is not None:
                body.set_segments(segs[frame])
            for i, line in enumerate(trails):
                line.set_data(px[sl, i, 0], px[sl, i, 1])
            now.set_data(px[k, :, 0], px[k, :, 1])
            clock.set_text(f"{ctx.name}: t = {t[k]:5.1f} s    ‖p − p*‖ = {err[k]:.2e}")
            status.set_text("obstacle task active" if active[k] else "")
            return []

        anim = FuncAnimation(fig, update, frames=len(rows), interval=1000.0 / fps, blit=False, repeat=False)
        gif = io.BytesIO()
        anim.save(gif, writer=_CanvasPillowWriter(fps=fps), dpi=dpi)
    return gif.getvalue()

"""Benchmark of the rendered camera: one 640×480 frame rendered and its markers detected (not a test; always
exits 0).

The default station's board (four AprilTag 36h11 markers of 0.15 m on the 0.30 m square), the default camera
(640×480 px, f = 500 px), a mono sensor with noise and auto-exposure, two lamps 0.25 m beside the camera; the
camera faces the board at 0.5 m (docked: the board fills the frame), 1, 2 and 4 m, turned 10°. "render" is
``RenderedCamera.frame`` (board view, image model, supersampled raster, sensor), "detect" is
``RenderedCamera.detect`` (``cv2.aruco.ArucoDetector``, contour corner refinement, centres matched by id). The
baseline, timed in the same run, is the ideal camera of today: ``PinholeCamera.observe`` of the four marker
points. Figures are medians of single calls, the candidates timed in turn (interleaved), OpenCV on one thread
(``--threads``), as in a batch worker.

``--accuracy`` adds the centre error of the detected markers against the ideal projection, over random views
at 1.5–4 m in clear water, for each corner refinement (the bias quoted in docs/camera.md); ``--turbidity``
adds the detection rate against the beam attenuation c and the range in units of the visibility 4.6/c (coastal
water scaled, ample daylight).

    /work/venv/bin/python bench/camera.py [--quick] [--accuracy] [--turbidity] [--threads N]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

try:
    from _common import call_samples_us, environment, fmt, interleaved_medians, print_table, run_main
except ImportError:  # imported as bench.camera
    from bench._common import call_samples_us, environment, fmt, interleaved_medians, print_table, run_main

TARGET_FRAME_MS = 10.0
DISTANCES_M = (0.5, 1.0, 2.0, 4.0)
NEAREST_M = 0.75
"""Nearer than this, a view tilted by 8° loses markers off the image's edge: the field of view, not the water,
limits it (the turbidity table leaves those cells out)."""


def timing(camera, station, calls: int, passes: int) -> list[tuple]:
    from uvms.vision.views import facing_pose

    rows = []
    rng = np.random.default_rng(0)
    points = station.markers_world()
    for d in DISTANCES_M:
        T = facing_pose(station, d, 0.0 if d < 1.0 else 10.0, (1.0, 1.0, 0.0))
        image = camera.frame(T, rng)
        n_found = camera.detect(image).n_found
        render, detect, ideal = interleaved_medians(
            [
                lambda T=T: call_samples_us(camera.frame, [(T, rng)], calls),
                lambda image=image: call_samples_us(camera.detect, [(image,)], calls),
                lambda T=T: call_samples_us(camera.camera.observe, [(T, points)], calls),
            ],
            passes,
        )
        total_ms = (render + detect) * 1e-3
        rows.append((d, render * 1e-3, detect * 1e-3, total_ms, ideal, total_ms * 1e3 / ideal, n_found))
    return rows


def accuracy(station, n_views: int, refinements) -> list[tuple]:
    from uvms.vision import PinholeCamera, RenderedCamera
    from uvms.vision.views import random_view

    camera = PinholeCamera()
    rows = []
    for refinement in refinements:
        rendered = RenderedCamera.for_station(station, camera, refinement=refinement)
        rng = np.random.default_rng(2025)  # the same views for every refinement
        errors, radial, missed, seconds = [], [], 0, []
        for _ in range(n_views):
            T = random_view(station, camera, rng, (1.5, 4.0))
            image = rendered.frame(T, rng)
            t0 = time.perf_counter()
            detection = rendered.detect(image)
            seconds.append(time.perf_counter() - t0)
            ideal = camera.to_pixels(rendered.ideal_features(T).reshape(-1, 2))
            found = detection.found
            missed += int(np.count_nonzero(~found))
            errors.append((detection.centers_px - ideal)[found])
            P = (rendered.board.corners_world() - T[:3, 3]) @ T[:3, :3]
            corners = camera.to_pixels(camera.project(P))
            outward = corners - ideal[:, None, :]
            outward /= np.linalg.norm(outward, axis=-1, keepdims=True)
            radial.append(np.sum((detection.corners_px - corners) * outward, axis=-1)[found].ravel())
        e, r = np.concatenate(errors), np.concatenate(radial)
        rms = math.sqrt(np.mean(np.sum(e**2, axis=1)))
        sd = e.std(axis=0, ddof=1)
        rows.append(
            (
                refinement,
                len(e),
                missed,
                rms,
                e[:, 0].mean(),
                e[:, 1].mean(),
                sd,
                np.abs(e).max(),
                r.mean(),
                float(np.median(seconds)) * 1e3,
            )
        )
    return rows


def turbidity(station, views: int) -> tuple[list, list]:
    from uvms.vision import Daylight, PinholeCamera, RenderedCamera, water_preset
    from uvms.vision.views import facing_pose

    fractions = (0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.2)
    base = water_preset("coastal")
    rows = []
    for c in (0.8, 1.2, 1.6, 2.2, 3.0):
        water = base.scaled(c / base.beam_attenuation_per_m[1])
        camera = RenderedCamera.for_station(
            station, PinholeCamera(), water=water, daylight=Daylight(depth_m=1.0)
        )
        rng = np.random.default_rng(7)
        rates = []
        for f in fractions:
            d = f * water.visibility_m()
            if d < NEAREST_M:
                rates.append(None)
                continue
            found = 0
            for _ in range(views):
                T = facing_pose(station, d, 8.0, rng.normal(size=3))
                found += camera.observe(T, rng).n_found
            rates.append(found / (4 * views))
        rows.append((c, water.visibility_m(), rates))
    return list(fractions), rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls (a rough figure in seconds)")
    parser.add_argument("--accuracy", action="store_true", help="centre errors against the ideal projection")
    parser.add_argument("--turbidity", action="store_true", help="detection rate against c and range")
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1)")
    args = parser.parse_args(argv)
    calls, passes = (20, 2) if args.quick else (60, 5)

    import cv2

    from uvms.vision import DockingStation, Lamp, PinholeCamera, RenderedCamera

    cv2.setNumThreads(args.threads)
    station = DockingStation.facing(np.zeros(3), 0.0)
    lamps = [Lamp((0.25, 0.0, 0.0)), Lamp((-0.25, 0.0, 0.0))]
    t0 = time.perf_counter()
    camera = RenderedCamera.for_station(station, PinholeCamera(), water="coastal", lamps=lamps)
    t_build = time.perf_counter() - t0

    rows = timing(camera, station, calls, passes)
    print(f"# uvms rendered camera ({'quick' if args.quick else 'full'}: medians of {calls * passes} calls)")
    print()
    print(environment(opencv=cv2.__version__) + f" OpenCV threads: {cv2.getNumThreads()}.")
    print(
        f"{camera!r}, coastal water, 640×480 mono frames; built in {t_build * 1e3:.0f} ms (board textures, "
        f"lamp backscatter table)."
    )
    print()
    print_table(
        (
            "distance [m]",
            "render [ms]",
            "detect [ms]",
            "render + detect [ms]",
            "ideal observe [µs]",
            "ratio",
            "markers found",
        ),
        [(fmt(d, 1), fmt(r), fmt(dt), fmt(t), fmt(i, 1), f"{q:,.0f}", n) for d, r, dt, t, i, q, n in rows],
    )
    worst = max(rows, key=lambda r: r[3])
    print()
    verdict = "met" if worst[3] <= TARGET_FRAME_MS else "NOT met"
    print(
        f"Target: render + detect of a 640×480 frame ≤ {TARGET_FRAME_MS:g} ms: {verdict} "
        f"(worst {worst[3]:.2f} ms, at {worst[0]:g} m)."
    )

    if args.accuracy:
        n_views = 30 if args.quick else 200
        refinements = (
            ("contour", "subpix", "none") if args.quick else ("contour", "subpix", "none", "apriltag")
        )
        print()
        print(
            f"## Centre error against the ideal projection ({n_views} random views, 1.5–4 m, up to 25° off "
            f"the axis, clear water)"
        )
        print()
        print_table(
            (
                "refinement",
                "markers",
                "missed",
                "RMS [px]",
                "bias u [px]",
                "bias v [px]",
                "σ u, v [px]",
                "max [px]",
                "corner radial bias [px]",
                "detect [ms]",
            ),
            [
                (
                    name,
                    n,
                    m,
                    fmt(rms, 3),
                    fmt(bu, 3),
                    fmt(bv, 3),
                    f"{sd[0]:.3f}, {sd[1]:.3f}",
                    fmt(mx, 2),
                    fmt(rb, 3),
                    fmt(ms),
                )
                for name, n, m, rms, bu, bv, sd, mx, rb, ms in accuracy(station, n_views, refinements)
            ],
        )
    if args.turbidity:
        fractions, rows = turbidity(station, 2 if args.quick else 6)
        print()
        print(
            "## Detection rate against turbidity (coastal water scaled to c, daylight at 1 m depth; — nearer "
            f"than {NEAREST_M:g} m)"
        )
        print()
        print_table(
            ("c (green) [1/m]", "4.6/c [m]") + tuple(f"{f:g}·4.6/c" for f in fractions),
            [(fmt(c, 1), fmt(v, 2)) + tuple(fmt(r, 2) for r in rates) for c, v, rates in rows],
        )
    return 0


if __name__ == "__main__":
    run_main(main)

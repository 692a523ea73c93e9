"""Study: docking through water with the rendered camera (issue #25).

The default docking scenario with ``camera.model = "rendered"`` (10 Hz, AprilTag 36h11 markers of 0.15 m, the
obstacle off so that only the camera decides), over a grid:

* the water preset: ``clear_ocean``, ``coastal``, ``turbid_harbor``;
* the start distance: the camera starts 1.9, 2.6, 3.4 (the default) or 4.4 m from the station's connector, the
  station moved along the camera's line of sight at the start (the markers then start at the same place in the
  image, smaller or larger); in the turbid harbour, whose 4.6/c is 2.1 m, 0.8, 1.0, 1.2, 1.4, 1.6 and 1.9 m;
* the lamp power: no lamps (daylight at 10 m only), the two default lamps, and ten times them;
* two seeds (the sensor's noise).

Then two rows in which the detector, not the water, limits the result, in clear water: a start 5.5 m away, and
the default start with markers printed at 0.06 m instead of 0.15 m. Both leave the decoder too few pixels a cell
of the markers at the start (AprilTag 36h11: 8 cells across).

Each run ends docked (the criteria held for the settling time), failed (markers lost: not detected for longer than
``camera.dropout_hold_s``), or undocked at the end of its 120 s. The report: a Markdown table on standard output
(docking rate, docking time, detection rate, detected-centre error per cell, against the visibility 4.6/c) and a
figure (``docs/images/camera_water.png``).

    python studies/camera_water.py [--workers 2] [--out runs/camera-water] [--figure docs/images/camera_water.png]

Runs are cached as JSON rows under ``--out`` (the same command again does only the missing ones). On the 2-core
development machine the grid takes about 6 minutes once the kernels are compiled.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

WATERS = ("clear_ocean", "coastal", "turbid_harbor")
STARTS_M = (1.9, 2.6, 3.4, 4.4)  # the camera's distance to the connector at the start
TURBID_STARTS_M = (0.8, 1.0, 1.2, 1.4, 1.6, 1.9)
DECODER_LIMITED_START_M = 5.5  # clear water: the decoder's limit, not the water's
DOCK_M = np.array([-3.0, 1.876, 0.0])  # the default station's connector
LAMP_FACTORS = (0.0, 1.0, 10.0)
SEEDS = (1, 2)
BASE = ('camera.model="rendered"', "obstacle.enabled=false", "simulation.duration_s=120",
        "simulation.stop_when_docked=true")
FIGURE = Path(__file__).resolve().parents[1] / "docs" / "images" / "camera_water.png"
FIELDS = ("status", "reason", "docked", "docking_time_s", "detection_rate", "marker_detection_rate",
          "detected_feature_error_rms_px", "camera_frames", "final_feature_error", "final_measured_feature_error",
          "visibility_4_6_over_c_m", "sim_time_s", "real_time_factor")


def lamps(factor: float) -> str:
    """The ``camera.lamps`` override: the two default lamps at ``factor`` times their intensity (0: none)."""
    if factor == 0.0:
        return "camera.lamps=[]"
    i = 0.03 * factor
    lamp = "{{position_m = [{x}, 0.0, 0.0], intensity = [{i}, {i}, {i}]}}"
    return f"camera.lamps=[{lamp.format(x=0.25, i=i)}, {lamp.format(x=-0.25, i=i)}]"


def camera_start_m() -> np.ndarray:
    """The camera's position at the default start (world NED)."""
    from uvms import dynamics
    from uvms.scenarios import load_scenario
    from uvms.scenarios.base import build

    s = build(load_scenario(None, list(BASE)))
    return dynamics.frame_pose(s.plant, s.q0, "camera")[:3, 3]


CAMERA_START_M = None


def dock_override(start_m: float) -> str:
    """The station on the camera's line of sight at the start, its connector ``start_m`` from the camera."""
    global CAMERA_START_M
    if CAMERA_START_M is None:
        CAMERA_START_M = camera_start_m()
    ray = DOCK_M - CAMERA_START_M
    x, y, z = CAMERA_START_M + ray * (start_m / np.linalg.norm(ray))
    return f"dock.position_m=[{x:.4f}, {y:.4f}, {z:.4f}]"


def cases() -> list[dict]:
    out = [{"water": w, "start_m": d, "lamps": f, "seed": s, "marker_size_m": 0.15}
           for w in WATERS for d in (TURBID_STARTS_M if w == "turbid_harbor" else STARTS_M)
           for f in LAMP_FACTORS for s in SEEDS]
    out += [{"water": "clear_ocean", "start_m": start, "lamps": 1.0, "seed": s, "marker_size_m": size}
            for start, size in ((DECODER_LIMITED_START_M, 0.15), (3.4, 0.06)) for s in SEEDS]
    return out


def overrides(case: dict) -> list[str]:
    return [*BASE, f'water.preset="{case["water"]}"', dock_override(case["start_m"]), lamps(case["lamps"]),
            f"simulation.seed={case['seed']}", f"dock.marker_size_m={case['marker_size_m']}"]


def name_of(case: dict) -> str:
    return (f"{case['water']}_{case['start_m']:g}m_lamps{case['lamps']:g}_markers{case['marker_size_m']:g}_"
            f"seed{case['seed']}")


def run_case(case: dict) -> dict:
    import cv2

    from uvms.scenarios import load_scenario
    from uvms.scenarios.run import simulate, summarize

    cv2.setNumThreads(1)
    summary = summarize(simulate(load_scenario(None, overrides(case))))
    return {**case, **{k: summary.get(k) for k in FIELDS}}


def run_all(out: Path, workers: int) -> list[dict]:
    out.mkdir(parents=True, exist_ok=True)
    todo = [c for c in cases() if not (out / f"{name_of(c)}.json").is_file()]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for case, row in zip(todo, pool.map(run_case, todo)):
            (out / f"{name_of(case)}.json").write_text(json.dumps(row, indent=1) + "\n")
            print(f"{name_of(case)}: {row['status']}, docked {row['docked']}, detection {row['detection_rate']}",
                  flush=True)
    return [json.loads((out / f"{name_of(c)}.json").read_text()) for c in cases()]


def _num(x) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else math.nan


def groups(rows):
    """((water, start [m], lamps, marker size), the rows of that cell) for every cell, the seeds together."""
    keys = sorted({(r["water"], r["start_m"], r["lamps"], r["marker_size_m"]) for r in rows},
                  key=lambda k: (-k[3], WATERS.index(k[0]), k[1], k[2]))
    for key in keys:
        yield key, [r for r in rows if (r["water"], r["start_m"], r["lamps"], r["marker_size_m"]) == key]


def markdown(rows) -> str:
    lines = ["| water | 4.6/c [m] | start [m] | lamps | markers [m] | docked | docking time [s] | detection rate | "
             "centre error RMS [px] | how the others ended |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for (water, start, lamp, size), group in groups(rows):
        docked = [r for r in group if r["docked"]]
        times = [_num(r["docking_time_s"]) for r in docked]
        rate = np.nanmean([_num(r["detection_rate"]) for r in group])
        errors = [_num(r["detected_feature_error_rms_px"]) for r in group]
        err = np.nanmean(errors) if np.isfinite(errors).any() else math.nan
        others = sorted({("markers lost" if "markers lost" in str(r["reason"]) else str(r["reason"]).split(":")[0])
                         for r in group if not r["docked"]})
        visibility = _num(group[0]["visibility_4_6_over_c_m"])
        lines.append(f"| {water} | {visibility:.1f} | {start:.1f} | {lamp:g}× | {size:g} | {len(docked)}/{len(group)} "
                     f"| {np.mean(times) if times else math.nan:.1f} | {rate:.2f} | {err:.2f} | "
                     f"{', '.join(others) or '—'} |")
    return "\n".join(lines)


def figure(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    markers = {0.0: "s", 1.0: "o", 10.0: "^"}
    colors = {"clear_ocean": "tab:blue", "coastal": "tab:green", "turbid_harbor": "tab:brown"}
    for (water, start, lamp, size), group in groups(rows):
        if size != 0.15:
            continue
        visibility = _num(group[0]["visibility_4_6_over_c_m"])
        x = start / visibility
        docked = np.mean([bool(r["docked"]) for r in group])
        rate = np.nanmean([_num(r["detection_rate"]) for r in group])
        style = dict(color=colors[water], marker=markers[lamp], linestyle="none", markersize=8, alpha=0.8)
        axes[0].plot(x, 100.0 * docked, **style)
        axes[1].plot(x, rate if np.isfinite(rate) else 0.0, **style)
        if start == DECODER_LIMITED_START_M:
            axes[0].annotate(f"{start:.1f} m: too few pixels\na cell for the decoder", (x, 100.0 * docked),
                             xytext=(x * 1.3, 25.0), fontsize=8, arrowprops={"arrowstyle": "->", "lw": 0.8})
    for ax, label in ((axes[0], "docked [% of seeds]"), (axes[1], "frames with all 4 markers detected")):
        ax.axvline(1.0, color="k", linestyle="--", linewidth=1)
        ax.set_xscale("log")
        ax.set_xlabel("start distance / visibility 4.6/c")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    handles = [plt.Line2D([], [], color=c, marker="o", linestyle="none", label=w) for w, c in colors.items()]
    handles += [plt.Line2D([], [], color="grey", marker=m, linestyle="none", label=f"lamps {f:g}×")
                for f, m in markers.items()]
    axes[0].legend(handles=handles, fontsize=8)
    axes[0].set_title("docking with the rendered camera")
    axes[1].set_title("detection over the run")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/camera-water"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--figure", type=Path, default=FIGURE)
    args = parser.parse_args(argv)
    rows = run_all(args.out, args.workers)
    print()
    print(markdown(rows))
    figure(rows, args.figure)
    print(f"\nfigure: {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

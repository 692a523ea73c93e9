"""Study: docking in a current, with and without the momentum observer (issue #18).

Two ``uvms sweep`` grids over the default docking scenario (no pixel noise; the runs stop once docked, the hull's
clearance to the obstacle reported):

* ``main``: current speed 0, 0.1, …, 0.5 m/s × 8 horizontal headings (0°, 45°, …, 315°; 0° is +x, towards the
  vehicle from the station's face, 90° is +y, across the docking axis) × observer off / on: 96 runs;
* ``limit``: with the observer, 0.6 … 1.2 m/s × the 8 headings: 56 runs, up to where the thrusters cannot hold.

Then the report: docking rate, docking time, saturated fraction and minimum hull clearance per speed (with and
without the observer), the highest current each heading docks in, as a figure (``docs/images/docking_current.png``)
and as Markdown tables on standard output.

    python studies/docking_current.py --out runs/current-study [--workers 2]     # runs both sweeps, then reports
    python studies/docking_current.py --out runs/current-study --report-only

The sweeps are resumable (the same command again does only the runs without a row). On the 2-core development
machine both take about 3 minutes of wall time once the kernels are compiled (a first run compiles them in each
worker, about a minute more).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

HEADINGS_DEG = tuple(range(0, 360, 45))
MAIN_SPEEDS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
LIMIT_SPEEDS = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)
BASE = ("simulation.stop_when_docked=true",)
FIGURE = Path(__file__).resolve().parents[1] / "docs" / "images" / "docking_current.png"


def currents(speeds) -> list[list[float]]:
    """[vx, vy, 0] of every (speed, heading), speed slowest (the grid's order)."""
    return [[round(s * math.cos(math.radians(h)), 6) + 0.0, round(s * math.sin(math.radians(h)), 6) + 0.0, 0.0]
            for s in speeds for h in HEADINGS_DEG]


def sweep_command(out: Path, speeds, observer: list[bool], workers: int | None) -> list[str]:
    grid_current = json.dumps(currents(speeds)).replace(" ", "")
    grid_observer = json.dumps(observer)
    runs = len(speeds) * len(HEADINGS_DEG) * len(observer)
    cmd = [sys.executable, "-m", "uvms.cli", "sweep", "--runs", str(runs), "--out", str(out), "--seed", "18",
           "--vary", f"vehicle.current_m_s=grid({grid_current})",
           "--vary", f"controller.disturbance_observer=grid({grid_observer})"]
    for item in BASE:
        cmd += ["--set", item]
    if workers:
        cmd += ["--workers", str(workers)]
    return cmd


def read_rows(folder: Path) -> list[dict]:
    rows = []
    for path in sorted((folder / "rows").glob("*.json")):
        row = json.loads(path.read_text())
        v = row["vehicle.current_m_s"]
        v = json.loads(v) if isinstance(v, str) else v
        row["speed"] = round(math.hypot(v[0], v[1]), 3)
        row["heading"] = round(math.degrees(math.atan2(v[1], v[0])) % 360.0) if row["speed"] > 0 else None
        row["observer"] = bool(row["controller.disturbance_observer"])
        rows.append(row)
    return rows


def _number(x) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else math.nan


def per_speed(rows, observer: bool) -> list[dict]:
    """Per speed: docking rate over the headings, docking time (mean, max), saturated fraction (mean, max),
    minimum hull clearance (min), failed runs."""
    out = []
    for speed in sorted({r["speed"] for r in rows if r["observer"] == observer}):
        group = [r for r in rows if r["observer"] == observer and r["speed"] == speed]
        docked = [r for r in group if r.get("docked") is True]
        times = np.array([_number(r["docking_time_s"]) for r in docked])
        sat = np.array([_number(r.get("saturated_fraction")) for r in group])
        hull = np.array([_number(r.get("min_hull_clearance_m")) for r in group])
        some_sat, some_hull = np.isfinite(sat).any(), np.isfinite(hull).any()
        out.append({"speed": speed, "runs": len(group), "docked": len(docked),
                    "time_mean": float(np.nanmean(times)) if len(times) else math.nan,
                    "time_max": float(np.nanmax(times)) if len(times) else math.nan,
                    "sat_mean": float(np.nanmean(sat)) if some_sat else math.nan,
                    "sat_max": float(np.nanmax(sat)) if some_sat else math.nan,
                    "hull_min": float(np.nanmin(hull)) if some_hull else math.nan,
                    "failed": sum(1 for r in group if r.get("status") != "ok")})
    return out


def per_heading(rows) -> list[dict]:
    """Per heading, with the observer: the highest speed up to which every run docked, the first that did not,
    and at 0.3 m/s the docking time, saturated fraction and hull clearance."""
    out = []
    for h in HEADINGS_DEG:
        group = sorted((r for r in rows if r["observer"] and (r["heading"] == h or r["speed"] == 0.0)),
                       key=lambda r: r["speed"])
        up_to, first_fail = 0.0, None
        for r in group:
            if r.get("docked") is True and first_fail is None:
                up_to = r["speed"]
            elif r.get("docked") is not True and first_fail is None:
                first_fail = r
        at = next((r for r in group if r["speed"] == 0.3), None)
        out.append({"heading": h, "up_to": up_to, "first_fail": first_fail, "at_03": at})
    return out


def holding_limits_m_s() -> dict[int, float]:
    """Per heading, the current [m/s] above which the actuators cannot hold the vehicle at rest at its docked
    configuration: the allocation (weighted pseudo-inverse, no saturation) of the force that balances the current
    (the plant's drag at ζ = 0, from the plant model) asks some actuator for more than its limit. By bisection."""
    from uvms import dynamics, load_vehicle
    from uvms.actuators import ThrusterAllocator
    from uvms.scenarios import load_scenario, simulate

    q = simulate(load_scenario()).q  # the docked configuration of the default run
    zero = np.zeros(len(q) - 1)
    limits = {}
    for h in HEADINGS_DEG:
        def over(speed, h=h):
            d = [speed * math.cos(math.radians(h)), speed * math.sin(math.radians(h)), 0.0]
            plant = load_vehicle("aiauv", quadratic_drag=True, current_m_s=d)
            alloc = ThrusterAllocator(plant).allocate(q, dynamics.inverse_dynamics(plant, q, zero, zero))
            return bool(np.any(np.abs(alloc.u_requested) > ThrusterAllocator(plant).limits))
        lo, hi = 0.0, 3.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if over(mid) else (mid, hi)
        limits[h] = lo
    return limits


def markdown(rows, holding=None) -> str:
    lines = [("| current [m/s] | docked, observer off | docked, observer on | docking time on [s] (mean, max) | "
              "saturated fraction on (mean, max) | min hull clearance on / off [m] |"),
             "|---:|---:|---:|---|---|---|"]
    off = {s["speed"]: s for s in per_speed(rows, False)}
    for s in per_speed(rows, True):
        o = off.get(s["speed"])
        off_text = f"{o['docked']}/{o['runs']}" if o else "—"
        off_hull = f"{o['hull_min']:.3f}" if o else "—"
        lines.append(f"| {s['speed']:.1f} | {off_text} | {s['docked']}/{s['runs']} | "
                     f"{s['time_mean']:.1f}, {s['time_max']:.1f} | {s['sat_mean']:.4f}, {s['sat_max']:.4f} | "
                     f"{s['hull_min']:.3f} / {off_hull} |")
    lines += ["", ("| heading | current direction | docks up to [m/s] | first failure | at 0.3 m/s: docking time, "
                   "saturated fraction, hull clearance | actuators hold the docked vehicle up to [m/s] |"),
              "|---:|---|---:|---|---|---:|"]
    names = {0: "+x (from the station towards the vehicle)", 45: "", 90: "+y (across the docking axis)", 135: "",
             180: "−x (towards the station)", 225: "", 270: "−y (across)", 315: ""}
    for h in per_heading(rows):
        f = h["first_fail"]
        if f is None:
            fail = "none up to 1.2 m/s"
        else:
            why = "not docked in 60 s" if f.get("status") == "ok" else str(f.get("reason", "")).split(":")[0]
            fail = f"{f['speed']:.1f} m/s: {why}, saturated {_number(f.get('saturated_fraction')):.0%}"
        a = h["at_03"]
        at = (f"{_number(a['docking_time_s']):.1f} s, {_number(a['saturated_fraction']):.4f}, "
              f"{_number(a['min_hull_clearance_m']):.3f} m" if a else "—")
        hold = f"{holding[h['heading']]:.2f}" if holding else "—"
        lines.append(f"| {h['heading']}° | {names[h['heading']]} | {h['up_to']:.1f} | {fail} | {at} | {hold} |")
    return "\n".join(lines)


def figure(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(13, 7.5))
    panels = [fig.add_subplot(2, 3, k) for k in (1, 2, 4, 5)]
    polar = fig.add_subplot(1, 3, 3, projection="polar")
    for observer, style in ((False, {"color": "tab:red", "marker": "s", "label": "observer off"}),
                            (True, {"color": "tab:blue", "marker": "o", "label": "observer on"})):
        stats = per_speed(rows, observer)
        v = [s["speed"] for s in stats]
        panels[0].plot(v, [100.0 * s["docked"] / s["runs"] for s in stats], **style)
        if observer:
            panels[1].plot(v, [s["time_mean"] for s in stats], **style)
            panels[1].fill_between(v, [s["time_mean"] for s in stats], [s["time_max"] for s in stats],
                                   color="tab:blue", alpha=0.2, label="up to the slowest heading")
        panels[2].plot(v, [100.0 * s["sat_mean"] for s in stats], **style)
        panels[3].plot(v, [s["hull_min"] for s in stats], **style)
    panels[0].set(ylabel="docked [% of 8 headings]", title="docking rate", ylim=(-5, 105))
    panels[1].set(ylabel="docking time [s]", title="docking time (observer on)")
    panels[2].set(ylabel="saturated control periods [%]", title="saturation (mean over headings)")
    panels[3].set(ylabel="min hull clearance [m]", title="hull–obstacle clearance (worst heading)")
    for ax in panels:
        ax.set_xlabel("current speed [m/s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    panels[3].axhline(0.0, color="k", lw=0.8)
    headings = per_heading(rows)
    theta = np.radians([h["heading"] for h in headings] + [headings[0]["heading"]])
    up_to = [h["up_to"] for h in headings] + [headings[0]["up_to"]]
    polar.plot(theta, up_to, "o-", color="tab:blue", label="docks up to (observer on)")
    polar.fill(theta, up_to, color="tab:blue", alpha=0.15)
    polar.plot(np.linspace(0, 2 * np.pi, 100), np.full(100, 0.3), "--", color="k", lw=0.8, label="0.3 m/s")
    polar.set_theta_zero_location("N")  # +x (north in NED) up, +y (east) right
    polar.set_theta_direction(-1)
    polar.set_rmax(max(1.25, max(up_to) + 0.05))
    polar.set_title("highest current docked, per heading [m/s]\n(0°: +x, 90°: +y, NED seen from above)", fontsize=10)
    polar.legend(loc="lower center", bbox_to_anchor=(0.5, -0.25), fontsize=8)
    fig.suptitle("Docking in a current the controller's model does not know (default scenario, uvms sweep)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path, help="study folder (holds the two sweep folders)")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--figure", type=Path, default=FIGURE)
    args = parser.parse_args(argv)
    sweeps = {"main": (MAIN_SPEEDS, [False, True]), "limit": (LIMIT_SPEEDS, [True])}
    if not args.report_only:
        for name, (speeds, observer) in sweeps.items():
            cmd = sweep_command(args.out / name, speeds, observer, args.workers)
            print("+", " ".join(f"'{c}'" if "(" in c else c for c in cmd[1:]), flush=True)
            status = subprocess.call(cmd)
            if status != 0:
                print(f"the {name} sweep ended with exit status {status}; run the same command again to resume",
                      file=sys.stderr)
                return status
    rows = read_rows(args.out / "main") + read_rows(args.out / "limit")
    figure(rows, args.figure)
    print(markdown(rows, holding_limits_m_s()))
    print(f"\nfigure: {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What a sweep writes: ``runs.csv`` (one row per run), ``summary.json`` and histogram figures."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from uvms.atomic import write_bytes_atomic, write_text_atomic


def write_runs_csv(rows: list[dict], path: Path) -> None:
    """One row per run, sorted by index; columns: index, seed, the varied keys, the summary fields (written
    atomically: a reader never sees half a table)."""
    rows = sorted(rows, key=lambda r: r["index"])
    columns: list[str] = []
    for row in rows:
        for k in row:
            if k not in columns:
                columns.append(k)
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row.get(c) is None else _cell(row.get(c)) for c in columns])
    write_text_atomic(path, text.getvalue())


def _cell(v):
    return repr(v) if isinstance(v, float) else v


def _values(rows, key) -> np.ndarray:
    out = [r.get(key) for r in rows]
    return np.array([float(v) for v in out if isinstance(v, (int, float)) and not isinstance(v, bool)
                     and math.isfinite(float(v))])


def summarize_sweep(rows: list[dict], spec) -> dict:
    """Completed and failed runs, saturation statistics, and what the scenario kind reports: for docking the
    success rate, collisions (the hull's, and the paper's base-origin measure) and minimum-distance quantiles, for station keeping the runs that held the pose;
    ``undone``: the runs of the sweep without a row yet (the infrastructure did not finish them: a resume does
    them)."""
    n = len(rows)
    ok = [r for r in rows if r.get("status") == "ok"]
    failed = [r for r in rows if r.get("status") != "ok"]
    docked = sum(1 for r in rows if r.get("docked") is True)
    collisions = sum(1 for r in rows if r.get("collision") is True)
    base_collisions = sum(1 for r in rows if r.get("collision_base_origin") is True)
    hull = _values(rows, "min_hull_clearance_m")
    dist = _values(rows, "min_obstacle_distance_m")
    clearance = _values([{"c": (r["min_obstacle_distance_m"] - r["obstacle_radius_m"])}
                         for r in rows if isinstance(r.get("min_obstacle_distance_m"), (int, float))
                         and isinstance(r.get("obstacle_radius_m"), (int, float))], "c")
    sat = _values(rows, "saturated_fraction")
    q = lambda a, p: float(np.quantile(a, p)) if a.size else None
    reasons: dict[str, int] = {}
    for r in failed:
        kind = str(r.get("reason", "")).split(":")[0] or "unknown"
        reasons[kind] = reasons.get(kind, 0) + 1
    summary = {
        "runs": n,
        "undone": spec.runs - n,
        "seed": spec.seed,
        "variations": list(spec.variations),
        "overrides": list(spec.overrides),
        "completed": len(ok),
        "failed": len(failed),
        "failure_reasons": reasons,
        "saturated_fraction": {"mean": float(sat.mean()) if sat.size else None, "max": q(sat, 1.0),
                               "runs_with_saturation": int((sat > 0).sum())},
        "wall_time_s_total": float(_values(rows, "wall_time_s").sum()),
    }
    if any("held" in r for r in rows):  # station keeping
        summary["held"] = sum(1 for r in rows if r.get("held") is True)
        summary["max_position_error_after_m"] = q(_values(rows, "max_position_error_after_m"), 1.0)
    if not any("docked" in r for r in rows) and rows:
        return summary
    return summary | {
        "docked": docked,
        "docking_success_rate": docked / n if n else None,
        "collisions": collisions,
        "collisions_base_origin": base_collisions,
        "min_hull_clearance_m": {p: q(hull, v) for p, v in (("min", 0.0), ("q05", 0.05), ("median", 0.5))},
        "min_obstacle_distance_m": {p: q(dist, v) for p, v in (("min", 0.0), ("q05", 0.05), ("median", 0.5),
                                                                ("q95", 0.95), ("max", 1.0))},
        "min_clearance_m": {p: q(clearance, v) for p, v in (("min", 0.0), ("q05", 0.05), ("median", 0.5))},
        "docking_time_s": {p: q(_values(rows, "docking_time_s"), v) for p, v in (("median", 0.5), ("q95", 0.95))},
    }


def write_histograms(rows: list[dict], out: Path) -> list[str]:
    """Histograms of the minimum obstacle distance (with the radii), docking time and saturation."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.4), dpi=120)
    axes = fig.subplots(1, 3)
    clearance = _values([{"c": r["min_obstacle_distance_m"] - r["obstacle_radius_m"]} for r in rows
                         if isinstance(r.get("min_obstacle_distance_m"), (int, float))
                         and isinstance(r.get("obstacle_radius_m"), (int, float))], "c")
    for ax, data, label in ((axes[0], clearance, "min distance − d_r [m]"),
                            (axes[1], _values(rows, "docking_time_s"), "docking time [s]"),
                            (axes[2], _values(rows, "saturated_fraction"), "saturated fraction [-]")):
        if data.size:
            ax.hist(data, bins=min(40, max(5, data.size // 10)), color="tab:blue", alpha=0.8)
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
    axes[0].axvline(0.0, color="tab:red", lw=1.5, label="collision")
    axes[0].legend()
    fig.suptitle(f"Monte Carlo sweep: {len(rows)} runs")
    fig.tight_layout()
    paths = []
    for ext in ("png", "pdf"):
        p = out / f"histograms.{ext}"
        data = io.BytesIO()
        fig.savefig(data, format=ext)
        write_bytes_atomic(p, data.getvalue())
        paths.append(str(p))
    return paths

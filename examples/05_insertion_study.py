"""Insertion under misalignment: the latch rate, the peak force and the preload force of the docking-insertion
scenario over the lateral offset of the final approach, a current across the station axis and the axial
stiffness K_c.

Each run is the packaged ``docking-insertion`` scenario (obstacle off, the disturbance observer on, its
compensation frozen as the insertion starts) with the offset drawn from U(0, 5 cm), the current across the axis
from U(0, 0.2 m/s) and K_c from a log-uniform over a decade (300-3000 N/m), planned as ``uvms sweep --seed 1``
plans them. The figure (``--figure PATH``) shows the latches over (offset, K_c), the peak contact force against
K_c, and the seated push against K_c δ.

Run:  python examples/05_insertion_study.py [--runs N] [--figure PATH]   (default 8 runs; docs/results.md's: 60)
"""

from __future__ import annotations

import argparse

import numpy as np

from uvms.batch.sweep import SweepSpec, plan_sweep
from uvms.scenarios import packaged_path, scenario_from_dict, simulate, summarize

VARY = ("insertion.lateral_offset_m=uniform(0.0,0.05)", "vehicle.current_m_s[1]=uniform(0.0,0.2)",
        "insertion.axial_stiffness_N_m=loguniform(300,3000)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--figure", help="write the study's figure here (PNG)")
    args = parser.parse_args()
    spec = SweepSpec(runs=args.runs, seed=1, variations=VARY, overrides=("obstacle.enabled=false", "controller.disturbance_observer=true"),
                     config_path=str(packaged_path("docking-insertion.toml")))
    rows = []
    for task in plan_sweep(spec).tasks:
        config = scenario_from_dict(task.base, list(task.overrides))
        s = summarize(simulate(config))
        ins = config.insertion
        rows.append((ins.lateral_offset_m, ins.axial_stiffness_N_m, s["latched"], s["peak_contact_force_N"],
                     s["preload_force_N"], ins.axial_stiffness_N_m * ins.preload_m))
        print(f"run {task.index:2d}: offset {100 * ins.lateral_offset_m:4.1f} cm, current "
              f"{config.vehicle.current_m_s[1]:.2f} m/s, K_c {ins.axial_stiffness_N_m:6.0f} "
              f"N/m: {'latched' if s['latched'] else 'not latched (' + s['insertion_failure'] + ')'}, peak "
              f"{s['peak_contact_force_N']:5.1f} N, preload {s['preload_force_N']:5.1f} N "
              f"(K_c δ = {ins.axial_stiffness_N_m * ins.preload_m:.1f} N)")
    a = np.array(rows, dtype=float)
    latched = a[:, 2] > 0.5
    error = np.abs(a[latched, 4] - a[latched, 5]) / a[latched, 5]
    print(f"{args.runs} runs: {int(latched.sum())} latched; peak force {a[:, 3].min():.1f}-{a[:, 3].max():.1f} N; "
          f"preload within {100 * (error.max() if error.size else float('nan')):.1f} % of K_c δ")
    if args.figure:
        write_figure(a, args.figure)


def write_figure(a: np.ndarray, path: str) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.4), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    latched = a[:, 2] > 0.5
    ax1.scatter(100 * a[latched, 0], a[latched, 1], c="tab:green", label="latched", s=18)
    ax1.scatter(100 * a[~latched, 0], a[~latched, 1], c="tab:red", marker="x", label="not latched", s=22)
    ax1.set_yscale("log")
    ax1.set_xlabel("lateral offset of the final approach [cm]")
    ax1.set_ylabel("$K_c$ along the axis [N/m]")
    ax1.legend(fontsize=8)
    ax2.scatter(a[:, 1], a[:, 3], c=100 * a[:, 0], cmap="viridis", s=18)
    ax2.set_xscale("log")
    ax2.set_xlabel("$K_c$ [N/m]")
    ax2.set_ylabel("peak contact force [N]")
    k = np.geomspace(a[:, 1].min(), a[:, 1].max(), 50)
    ax3.plot(k, k * (a[0, 5] / a[0, 1]), "k--", label=r"$K_c\,\delta$")
    ax3.scatter(a[latched, 1], a[latched, 4], c="tab:blue", s=18, label="seated push (mean over the hold)")
    ax3.set_xscale("log")
    ax3.set_yscale("log")
    ax3.set_xlabel("$K_c$ [N/m]")
    ax3.set_ylabel("force [N]")
    ax3.legend(fontsize=8)
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    fig.suptitle(f"Insertion under misalignment: {len(a)} runs (colour in the middle: offset)")
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()

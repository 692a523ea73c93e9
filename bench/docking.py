"""Benchmark of whole runs of the packaged scenarios: real-time factor, JIT apart (not a test; always exits 0).

The default docking scenario (60 s, controller at 100 Hz, one 10 ms RK4 step per period, paper policy), the
station-keeping scenario (60 s in a 0.2 m/s current), docking-safety (60 s, four hull set tasks, two of them
active at once for a while, robust policy) and the intervention (the BlueROV2 Heavy with its Alpha 5 to the push,
13.6 s, half of it in contact at 2.5 ms substeps) are simulated several times in one process, figures excluded. The first run carries the JIT compile or the cache load; it is reported apart, as ``setup_time_s`` is
in every ``summary.json``. The real-time factor is simulated time over the wall time of the loop. The baseline,
timed in the same process, is the same run with every period stepped in Python (``simulate(..., fast=False)``);
both must give the same trajectory (checked before timing). A 2 ms plant step is timed too, the docking run
with each baseline controller of issue 16 (``controller.kind = "tpik"``, ``"osf"``), and the docking run with the
rendered camera (``camera.model = "rendered"``: 10 Hz frames rendered and detected with OpenCV, clear ocean).

    /work/venv/bin/python bench/docking.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

try:
    from _common import environment, fmt, print_table, run_main
except ImportError:  # imported as bench.docking
    from bench._common import environment, fmt, print_table, run_main

TARGET_RTF = {"docking": 120.0, "station keeping": 100.0, "docking-safety": 50.0, "intervention": 100.0}
TARGET_RENDERED_RTF = 10.0
RENDERED = "docking, rendered camera at 10 Hz, clear ocean (compiled chunks)"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one timed run per variant instead of three")
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else 3

    t0 = time.perf_counter()
    from uvms.scenarios import load_scenario, packaged_path
    from uvms.scenarios.run import simulate, summarize

    config = load_scenario()
    first = simulate(config)
    t_first = time.perf_counter() - t0
    s_first = summarize(first)
    holding = load_scenario(packaged_path("station-keeping.toml"))
    safety = load_scenario(packaged_path("docking-safety.toml"))
    simulate(safety)  # (compile or load the hull and set-based kernels)
    intervention = load_scenario(packaged_path("intervention.toml"))
    simulate(intervention)
    worst = 0.0
    for cfg in (config, holding, safety, intervention):
        a, b = simulate(cfg).trajectory.array(), simulate(cfg, fast=False).trajectory.array()
        worst = max(worst, float(np.abs(a - b).max()))
    assert worst <= 1e-9, f"the compiled and Python loops disagree by {worst:.2e}"

    variants = [("docking (compiled chunks)", config, True), ("baseline: docking, Python loop", config, False),
                ("docking, 2 ms plant step", load_scenario(overrides=["simulation.dt_s=0.002"]), True),
                ("docking with the TPIK baseline (compiled chunks)",
                 load_scenario(overrides=['controller.kind="tpik"']), True),
                ("docking with the OSF baseline (compiled chunks)",
                 load_scenario(overrides=['controller.kind="osf"']), True),
                (RENDERED, load_scenario(overrides=['camera.model="rendered"']), True),
                ("station keeping (compiled chunks)", holding, True),
                ("baseline: station keeping, Python loop", holding, False),
                ("docking-safety (compiled chunks)", safety, True),
                ("baseline: docking-safety, Python loop", safety, False),
                ("intervention (compiled chunks)", intervention, True),
                ("baseline: intervention, Python loop", intervention, False)]
    rows = []
    rtf = {}
    for name, cfg, fast in variants:
        runs = [summarize(simulate(cfg, fast=fast)) for _ in range(repeats)]
        rtf[name] = statistics.median(r["real_time_factor"] for r in runs)
        loop_s = statistics.median(r["wall_time_s"] - r["setup_time_s"] for r in runs)
        rows.append((name, fmt(rtf[name], 1), fmt(loop_s, 3), fmt(statistics.median(r["setup_time_s"] for r in runs),
                                                                   2)))
    print(f"# uvms scenario runs ({'quick' if args.quick else 'full'}: medians of {repeats} runs)")
    print()
    print(environment())
    print(f"Docking: {config.simulation.duration_s:g} s, controller {config.simulation.control_rate_hz:g} Hz, "
          f"plant step {config.simulation.dt_s * 1e3:g} ms, policy {config.controller.activation!r}; the two loops "
          f"agree to {worst:.1e} (station keeping, docking-safety and the intervention included).")
    print()
    print_table(("run", "real-time factor", "loop [s]", "setup [s]"), rows)
    print()
    for scenario, target in TARGET_RTF.items():
        fast, slow = rtf[f"{scenario} (compiled chunks)"], rtf[f"baseline: {scenario}, Python loop"]
        verdict = "met" if fast >= target else "MISSED"
        print(f"Real-time factor of {scenario}: {fast:.0f} (target ≥ {target:g}, {verdict}); "
              f"{fast / slow:.1f}× its Python loop.")
    print(f"Real-time factor of docking with the rendered camera at 10 Hz: {rtf[RENDERED]:.1f} (target ≥ "
          f"{TARGET_RENDERED_RTF:g}, {'met' if rtf[RENDERED] >= TARGET_RENDERED_RTF else 'MISSED'}); "
          f"{rtf['docking (compiled chunks)'] / rtf[RENDERED]:.1f}× slower than with the ideal camera.")
    print(f"First run in this process (JIT compile or cache load, then the run): {t_first:.1f} s, of which setup "
          f"{s_first['setup_time_s']:.1f} s.")
    return 0


if __name__ == "__main__":
    run_main(main)

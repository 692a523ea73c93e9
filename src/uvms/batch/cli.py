"""``uvms sweep``: the command-line front of :mod:`uvms.batch.sweep`."""

from __future__ import annotations

import json

from uvms.batch.sweep import SweepSpec, run_sweep


def run_sweep_command(args) -> int:
    overrides = list(args.set or [])
    spec = SweepSpec(runs=args.runs, variations=tuple(args.vary or ()), overrides=tuple(overrides),
                     config_path=args.config, seed=args.seed if args.seed is not None else 0)
    result = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=True)
    s = result.summary
    print(json.dumps({k: s[k] for k in ("runs", "completed", "failed", "docked", "docking_success_rate",
                                          "collisions", "min_obstacle_distance_m", "saturated_fraction")}, indent=2))
    if result.resumed:
        print(f"resumed: {result.resumed} runs were already finished in {args.out}")
    print(f"sweep folder: {args.out}")
    return 0

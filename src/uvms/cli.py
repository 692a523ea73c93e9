"""The ``uvms`` command: ``dock``, ``describe``, ``dmin``, ``sweep``.

Errors in the input (a bad config value, an unknown key, a missing file) print one clear line naming the field
and exit with status 2; a run that fails still writes its complete folder and exits with status 1.
"""

from __future__ import annotations

import argparse
import sys
from datetime import datetime
from pathlib import Path

from uvms.errors import ConfigError


def _describe(args) -> int:
    from uvms.model.describe import describe_vehicle

    print(describe_vehicle(args.vehicle))
    return 0


def _scenario(args):
    from uvms.scenarios.config import load_scenario

    overrides = list(args.set or [])
    if getattr(args, "seed", None) is not None:
        overrides.append(f"simulation.seed={args.seed}")
    return load_scenario(args.config, overrides)


def _dock(args) -> int:
    from uvms.scenarios.run import run_docking

    config = _scenario(args)
    out = Path(args.out) if args.out else Path("runs") / f"dock-{datetime.now():%Y%m%d-%H%M%S}"
    if not args.quiet:
        print(f"uvms dock: {config.name}, {config.simulation.duration_s:g} s simulated, "
              f"activation {config.controller.activation!r}, writing {out}", flush=True)
        _cold_start_notice("uvms dock")
    result = run_docking(config, out, progress=not args.quiet, animation=not args.no_animation)
    s = result.summary
    if not args.quiet:
        print(_summary_table(s))
        print(f"run folder: {out}")
    if s["status"] != "ok":
        print(f"uvms dock: run failed: {s['reason']}", file=sys.stderr)
        return 1
    return 0


def _cold_start_notice(command: str) -> None:
    """Say so when the kernels of this version are not cached yet (the run starts by compiling them)."""
    from uvms import _numba_cache

    if _numba_cache.cache_is_empty():
        print(f"{command}: first run of this version: compiling the numba kernels into {_numba_cache.cache_dir()} "
              "(about 40 s on a 2-core machine; later runs load them in about a second)", flush=True)


def _summary_table(s: dict) -> str:
    keys = ["status", "reason", "docked", "docking_time_s", "final_feature_error", "final_position_error_m",
            "final_attitude_error_deg", "min_obstacle_distance_m", "obstacle_radius_m", "d_min_m",
            "obstacle_activations", "excluded_joint_switches", "max_thrust_N", "max_joint_torque_Nm",
            "saturated_fraction", "sim_time_s", "wall_time_s", "setup_time_s", "real_time_factor"]
    rows = []
    for k in keys:
        v = s.get(k)
        if isinstance(v, float):
            v = f"{v:.4g}"
        rows.append(f"  {k:<26} {v}")
    return "\n".join(rows)


def _dmin(args) -> int:
    from uvms.analysis.safezone import estimate_d_min

    config = _scenario(args)
    estimate = estimate_d_min(config, n_samples=args.samples)
    print(estimate.report())
    if config.obstacle.d_min_m is not None:
        print(f"  (the scenario sets obstacle.d_min_m = {config.obstacle.d_min_m:.3f} m explicitly)")
    return 0


def _sweep(args) -> int:
    from uvms.batch.cli import run_sweep_command

    if args.scheduler is None:  # (the workers of a remote cluster have caches of their own)
        _cold_start_notice("uvms sweep")
    return run_sweep_command(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uvms", description="Underwater vehicle-manipulator systems: "
                                     "dynamics, hierarchical compliance control, visual-servo docking.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("describe", help="print a vehicle: links, masses, volumes, added masses, thrusters, limits")
    p.add_argument("vehicle", nargs="?", default="aiauv", help="built-in vehicle name or vehicle TOML (default aiauv)")
    p.set_defaults(func=_describe)

    def scenario_args(p):
        p.add_argument("--config", help="scenario TOML (default: the packaged docking scenario)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a scenario key, VALUE in TOML syntax (repeatable)")
        p.add_argument("--seed", type=int, help="simulation.seed")

    p = sub.add_parser("dock", help="run the docking scenario and write a run folder")
    scenario_args(p)
    p.add_argument("--out", help="run folder (default runs/dock-<timestamp>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--no-animation", action="store_true", help="skip the animation (faster)")
    p.set_defaults(func=_dock)

    p = sub.add_parser("dmin", help="estimate the obstacle safe-zone bound d_min (eq. 25)")
    scenario_args(p)
    p.add_argument("--samples", type=int, default=256, help="sampled configurations of the envelope")
    p.set_defaults(func=_dmin)

    p = sub.add_parser("sweep", help="Monte Carlo sweep of the docking scenario")
    scenario_args(p)
    from uvms.batch.cli import add_sweep_arguments

    add_sweep_arguments(p)
    p.set_defaults(func=_sweep)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"uvms {args.command}: configuration error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

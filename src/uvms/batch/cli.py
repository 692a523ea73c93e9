"""``uvms sweep``: the command-line front of :mod:`uvms.batch.sweep`.

Exit status: 0 when every run has its row (failed runs included: they are results); 1 when runs are left undone
(the scheduler or the workers were lost, or no worker joined in time: run the same command again to resume);
2 for bad input (``uvms.cli``: a ConfigError, one line naming the option or field); 130 on Ctrl-C (the rows
written so far are kept).
"""

from __future__ import annotations

import json
import logging
import sys
from contextlib import contextmanager

from uvms.batch.cluster import ClusterError
from uvms.batch.sweep import CONNECT_TIMEOUT_S, WORKER_TIMEOUT_S, SweepInterrupted, SweepSpec, run_sweep

EXIT_UNDONE = 1
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports Ctrl-C


def add_sweep_arguments(p) -> None:
    """The sweep sub-command's own options (beside --config, --set and --seed)."""
    p.add_argument("--runs", type=int, required=True, help="number of runs")
    p.add_argument("--out", required=True, help="sweep folder (the same command again resumes the sweep)")
    p.add_argument("--vary", action="append", metavar="KEY=DIST",
                   help="uniform(a,b), normal(m,s) or a list [a, b, ...] for a scenario key (repeatable)")
    p.add_argument("--workers", type=int, help="local Dask workers (default: the number of cores)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--connect-timeout-s", type=float, default=CONNECT_TIMEOUT_S, metavar="SECONDS",
                   help=f"give up connecting to --scheduler after this long (default {CONNECT_TIMEOUT_S:g})")
    p.add_argument("--worker-timeout-s", type=float, default=WORKER_TIMEOUT_S, metavar="SECONDS",
                   help="give up when no Dask worker is there for this long, at the start or once all are gone; "
                        f"the runs left are done by a resume (default {WORKER_TIMEOUT_S:g})")


def run_sweep_command(args) -> int:
    overrides = list(args.set or [])
    spec = SweepSpec(runs=args.runs, variations=tuple(args.vary or ()), overrides=tuple(overrides),
                     config_path=args.config, seed=args.seed if args.seed is not None else 0)
    try:
        with _quiet_dask():
            result = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=True,
                               connect_timeout_s=args.connect_timeout_s, worker_timeout_s=args.worker_timeout_s,
                               notify=lambda message: print(f"uvms sweep: {message}", file=sys.stderr, flush=True))
    except SweepInterrupted as stop:
        print(f"uvms sweep: interrupted: {stop.kept} of {stop.runs} rows are kept in {stop.out_dir}; run the same "
              "command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print("uvms sweep: interrupted before any run started", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ClusterError as exc:
        print(f"uvms sweep: {exc}", file=sys.stderr)
        return EXIT_UNDONE
    s = result.summary
    print(json.dumps({k: s[k] for k in ("runs", "undone", "completed", "failed", "docked", "docking_success_rate",
                                          "collisions", "collisions_base_origin", "min_hull_clearance_m",
                                          "min_obstacle_distance_m", "saturated_fraction") if k in s}, indent=2))
    if result.resumed:
        print(f"resumed: {result.resumed} runs were already finished in {args.out}")
    print(f"sweep folder: {args.out}")
    if result.undone:
        reasons: dict[str, int] = {}
        for why in result.undone.values():
            reasons[why] = reasons.get(why, 0) + 1
        why = ", ".join(f"{n} × {r}" for r, n in sorted(reasons.items(), key=lambda item: -item[1]))
        print(f"uvms sweep: {len(result.undone)} of {spec.runs} runs left undone ({why}); run the same command "
              "again to resume them", file=sys.stderr)
        return EXIT_UNDONE
    return 0


@contextmanager
def _quiet_dask():
    """The sweep reports lost schedulers and workers itself, in one line: keep distributed's own log (tracebacks
    of its reconnection attempts) off the terminal while it runs."""
    names = ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]
    loggers = [logging.getLogger(n) for n in names]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)

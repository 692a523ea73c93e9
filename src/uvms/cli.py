"""The ``uvms`` command: ``run``, ``dock``, ``view``, ``export``, ``scenarios``, ``describe``, ``convert``, ``dmin``,
``sweep``.

Errors in the input (a bad config value, an unknown key, a missing file, an ``--out`` folder that cannot be used)
print one clear line naming the field and exit with status 2, before anything is simulated; a run that fails
still writes its complete folder and exits with status 1 (also when a full disk refused its log or a file: the
summary says which); a run interrupted by Ctrl-C or SIGTERM writes what it has (``summary.json`` says what is
missing) and exits with status 130. A folder that cannot take even the summary is one line and status 1.
A warning (a URDF's mesh replaced by its bounding box, a parallel compile that failed) is one line too.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
import warnings
from datetime import datetime
from functools import partial
from pathlib import Path

from uvms.errors import ConfigError, RunFolderError


def _describe(args) -> int:
    from uvms.model.describe import describe_vehicle, vehicle_summary

    if args.json:
        import json

        print(json.dumps(vehicle_summary(args.vehicle), indent=2))
    else:
        print(describe_vehicle(args.vehicle))
    return 0


def _convert(args) -> int:
    from uvms.model.convert import convert

    print(f"uvms convert: wrote {convert(args.source, args.dest, args.hydro)}")
    return 0


def scenario_file(name: str | None) -> str | None:
    """A scenario file given by path, or by the name of a packaged one (``station-keeping`` or
    ``station-keeping.toml``, as ``uvms scenarios`` lists them)."""
    from uvms.scenarios import packaged_path

    if name is None or Path(name).exists():
        return name
    packaged = packaged_path(name if name.endswith(".toml") else f"{name}.toml")
    return str(packaged) if packaged.exists() else name


def _scenario(args, kind: str | None = None):
    from uvms.scenarios import load_scenario

    overrides = list(args.set or [])
    if getattr(args, "seed", None) is not None:
        overrides.append(f"simulation.seed={args.seed}")
    config = load_scenario(scenario_file(args.config), overrides)
    if kind is not None and config.kind != kind:
        raise ConfigError("kind", f"the file is a {config.kind!r} scenario", f"a {kind!r} scenario (or use uvms run)")
    _import_plugins(config)
    return config


def _import_plugins(config) -> None:
    """Import the classes of the scenario's plug-ins now: one that cannot be imported is a configuration error
    before the command names its run folder or starts anything (the scenario imports them again from the
    module cache)."""
    from uvms.sim.plugins import load_class

    spec = getattr(getattr(config, "controller", None), "plugin", None)
    if spec:
        load_class(spec, "controller.plugin")
    for i, sensor in enumerate(getattr(config, "sensors", ())):
        load_class(sensor.plugin, f"sensors[{i}].plugin")


def _run(args) -> int:
    return _run_scenario(args, _scenario(args), f"uvms {args.command}")


def _dock(args) -> int:
    return _run_scenario(args, _scenario(args, kind="docking"), "uvms dock")


def _run_scenario(args, config, command: str) -> int:
    from uvms.viz.workers import FigureWorkers

    out = Path(args.out) if args.out else Path("runs") / f"{config.kind}-{datetime.now():%Y%m%d-%H%M%S}"
    # forked first, before the folder's lock exists (a worker holds no copy of it) and before the run starts, so
    # they warm up (matplotlib) on the other core while this process simulates
    workers = FigureWorkers.start(args.figure_workers)
    try:
        return _run_into(args, config, command, out, workers)
    finally:
        if workers is not None:
            workers.close()


def _run_into(args, config, command: str, out: Path, workers) -> int:
    from uvms import _numba_cache
    from uvms.scenarios.run import run_scenario
    from uvms.sim.runfolder import prepare_run_folder, terminate_as_interrupt

    # kill (SIGTERM) ends the run as Ctrl-C does; the folder is checked and locked before the run starts
    with terminate_as_interrupt() as signals, prepare_run_folder(out, force=args.force) as folder:
        for notice in folder.notices:
            print(f"{command}: {notice}", file=sys.stderr)
        if not args.quiet:
            policy = getattr(getattr(config, "controller", None), "activation", None)
            extra = f", activation {policy!r}" if policy is not None else ""
            kind = "" if config.name == config.kind else f" ({config.kind})"
            print(f"{command}: {config.name}{kind}, {config.simulation.duration_s:g} s simulated{extra}, "
                  f"writing {out}", flush=True)
        cold = not args.quiet and _cold_start_notice(command)
        try:
            with _numba_cache.CompileClock() as clock:
                result = run_scenario(config, folder, progress=not args.quiet, animation=args.video, pdf=args.pdf,
                                      view_3d=args.view_3d, workers=workers)
        except KeyboardInterrupt:  # during the setup: the folder holds the config and a summary that says so
            print(f"{command}: interrupted during the setup; {out} holds the config and summary.json",
                  file=sys.stderr)
            return 130
    s = result.summary
    if cold:
        print(f"{command}: compiled {clock.signatures} kernel signatures in {clock.seconds:.0f} s (now cached)")
    if not args.quiet:
        print(_summary_table(s))
        print(f"run folder: {out}")
    if signals.received:
        missing = s.get("figures_missing")
        print(f"{command}: interrupted ({', '.join(signals.received)}): {out} holds what was done"
              + (f" (figures missing: {', '.join(missing)})" if missing else ""), file=sys.stderr)
        return 130
    if args.ros2_bag:  # (a failed run's folder is complete too: its bag shows how it failed)
        _export_bag(command, out, args.ros2_bag, force=args.force)
    if s["status"] != "ok":
        print(f"{command}: run failed: {s['reason']}", file=sys.stderr)
        return 1
    return 0


def _export_bag(command: str, run_dir: Path, out: str, *, force: bool) -> None:
    from uvms.export import write_ros2_bag

    report = write_ros2_bag(run_dir, out, force=force)
    print(f"{command}: wrote {report.path} ({report.messages} messages on {len(report.counts)} topics)")


def _view(args) -> int:
    from uvms.viz.view import view_run

    return view_run(args.run_dir, open_browser=not args.no_open, port=args.port)


def _export(args) -> int:
    from uvms.export import write_ros2_bag

    report = write_ros2_bag(args.run_dir, args.ros2_bag, decimate=args.decimate, force=args.force)
    print(f"uvms export: wrote {report.path} ({report.messages} messages on {len(report.counts)} topics, "
          f"{report.rows} rows)" + (f" and {report.layout}" if report.layout else ""))
    return 0


def _scenarios(args) -> int:
    from uvms.configfile import read_toml
    from uvms.scenarios import SCENARIOS, kind_of, packaged_path

    own = {cls.packaged_file: cls for cls in SCENARIOS.values()}
    for path in sorted(packaged_path("").glob("*.toml"), key=lambda p: (p.name not in own, p.name)):
        cls = own.get(path.name)
        data = {} if cls is not None else read_toml(path)
        kind = cls.kind if cls is not None else kind_of(data)
        line = cls.summary_line if cls is not None else str(data.get("description", ""))
        print(f"{path.name:<22} kind = {kind!r:<18} {line}")
    print(f"(packaged in {packaged_path('')}; run one with: uvms run NAME.toml)")
    return 0


def _warmup(args) -> int:
    from uvms import _numba_cache
    from uvms.warmup import warm

    if args.jobs < 1:
        raise ConfigError("--jobs", f"got {args.jobs}", "a number of processes >= 1")
    print(f"uvms warmup: {', '.join(args.scenarios)} into {_numba_cache.cache_dir()}", flush=True)
    start = time.perf_counter()
    for w in warm(args.scenarios, jobs=args.jobs):
        what = (f"compiled {w.signatures} kernel signatures in {w.compile_s:.1f} s" if w.signatures
                else "cached already")
        print(f"  {w.scenario:<24} {what} ({w.wall_s:.1f} s)")
    print(f"uvms warmup: done in {time.perf_counter() - start:.1f} s")
    return 0


def _cold_start_notice(command: str) -> bool:
    """Say so when the kernels of this version are not cached yet (the run starts by compiling them); True then."""
    from uvms import _numba_cache
    from uvms.sim.compiling import compile_processes

    if not _numba_cache.cache_is_empty():
        return False
    processes = compile_processes()
    where = f", its loop in {processes} processes" if processes > 1 else ""
    print(f"{command}: first run of this version: compiling the kernels this run uses (its loop's parts, its "
          f"setup and its summary{where}) into {_numba_cache.cache_dir()}; later runs load them (uvms warmup "
          "compiles them ahead)", flush=True)
    return True


def _summary_table(s: dict) -> str:
    """The scalar fields of a summary, one a line (lists and nested tables are in summary.json)."""
    rows = []
    for k, v in s.items():
        if isinstance(v, (dict, list)) or k in ("kind", "seed", "control_rate_hz", "dt_s"):
            continue
        if isinstance(v, float):
            v = f"{v:.4g}"
        rows.append(f"  {k:<29} {v}")
    return "\n".join(rows)


def _dmin(args) -> int:
    from uvms.model.vehicle import load_vehicle
    from uvms.scenarios.docking import DockingScenario, d_min_estimate, set_task_of

    config = _scenario(args, kind="docking")
    model = load_vehicle(config.vehicle.name)
    bodies = {b.name: b for b in DockingScenario.environment_bodies(config, model)}
    tasks = [set_task_of(config, model, bodies[name]) for name in config.obstacle.avoid if name in bodies]
    for i, task in enumerate(tasks or [None]):
        if len(tasks) > 1:
            print(("\n" if i else "") + f"set task {task.name!r}:")
        print(d_min_estimate(config, model, task, n_samples=args.samples).report())
    if config.obstacle.d_min_m is not None:
        print(f"  (the scenario sets obstacle.d_min_m = {config.obstacle.d_min_m:.3f} m explicitly)")
    return 0


def _sweep(args) -> int:
    from uvms.batch.cli import run_sweep_command

    args.config = scenario_file(args.config)
    if args.scheduler is None:  # (the workers of a remote cluster have caches of their own)
        _cold_start_notice("uvms sweep")
    return run_sweep_command(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uvms", description="Underwater vehicle-manipulator systems: "
                                     "dynamics, hierarchical compliance control, visual-servo docking.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("describe", help="print a vehicle: links, masses, volumes, added masses, thrusters, limits")
    p.add_argument("vehicle", nargs="?", default="aiauv",
                   help="packaged vehicle name, vehicle TOML, URDF or xacro file (default aiauv)")
    p.add_argument("--json", action="store_true", help="print the resolved vehicle as JSON")
    p.set_defaults(func=_describe)

    p = sub.add_parser("convert", help="write a vehicle as a URDF or a vehicle TOML file (DEST's extension)")
    p.add_argument("source", help="packaged vehicle name, vehicle TOML, URDF or xacro file")
    p.add_argument("dest", help="the file to write: NAME.urdf or NAME.toml")
    p.add_argument("--hydro", choices=("uuv", "gz"), default="uuv",
                   help="the URDF's hydrodynamics dialect: UUV Simulator (default) or gz-sim")
    p.set_defaults(func=_convert)

    def scenario_args(p, config=True):
        if config:
            p.add_argument("--config", help="scenario TOML (default: the packaged docking scenario)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a scenario key, VALUE in TOML syntax (repeatable)")
        p.add_argument("--seed", type=int, help="simulation.seed")

    def run_args(p):
        p.add_argument("--out", help="run folder (default runs/<kind>-<timestamp>): new, empty, or an earlier run "
                       "folder (whose files are replaced)")
        p.add_argument("--force", action="store_true",
                       help="write into --out even if it holds other files (those of the same names are replaced)")
        p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
        p.add_argument("--pdf", action="store_true", help="PDF copies of the figures too (TrueType fonts, slower)")
        p.add_argument("--video", action="store_true",
                       help="the animated GIF too (animation.gif, about 1.5 s more; replay.html is always written)")
        p.add_argument("--3d", dest="view_3d", action="store_true",
                       help="the static 3-D view too (trajectory_3d.png; replay.html has the interactive one)")
        p.add_argument("--no-animation", action="store_true", help=argparse.SUPPRESS)  # (the default now)
        p.add_argument("--ros2-bag", metavar="OUT", help="also write the run as a ROS 2 bag (MCAP) at the end, as uvms "
                       "export RUN_DIR --ros2-bag OUT does (needs the extra 'ros'; OUT is replaced with --force)")
        p.add_argument("--figure-workers", type=int, default=2, metavar="N",
                       help="processes that draw the figures while the run simulates and writes its results "
                       "(default 2; 0: drawn in this process, one after another)")

    p = sub.add_parser("run", help="run any scenario (a TOML file naming its kind) and write a run folder")
    p.add_argument("config", metavar="SCENARIO.toml",
                   help="scenario file, or the name of a packaged one (see uvms scenarios)")
    scenario_args(p, config=False)
    run_args(p)
    p.set_defaults(func=_run)

    p = sub.add_parser("dock", help="run the docking scenario and write a run folder (uvms run for docking)")
    scenario_args(p)
    run_args(p)
    p.set_defaults(func=_dock)

    p = sub.add_parser("view", help="open the replay page of a run folder in the browser")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (written by uvms run or uvms dock)")
    p.add_argument("--no-open", action="store_true", help="print the page's address, do not start a browser")
    p.add_argument("--port", type=int, metavar="N",
                   help="serve the page on http://127.0.0.1:N/ until Ctrl-C (0: any free port), for a browser that "
                   "cannot open files (e.g. on another machine, through an SSH tunnel)")
    p.set_defaults(func=_view)

    p = sub.add_parser("export", help="write a run folder as a ROS 2 bag (MCAP) for ros2 bag play, RViz and Foxglove")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (written by uvms run or uvms dock)")
    p.add_argument("--ros2-bag", required=True, metavar="OUT",
                   help="the bag folder to write (new; a Foxglove layout goes into RUN_DIR); needs the extra 'ros'")
    p.add_argument("--decimate", type=int, default=1, metavar="N",
                   help="keep every N-th row of the log, and the last (default 1: every row)")
    p.add_argument("--force", action="store_true", help="replace an earlier bag folder at OUT")
    p.set_defaults(func=_export)

    p = sub.add_parser("warmup", help="compile the kernels of scenarios into numba's cache, ahead of a first run")
    p.add_argument("scenarios", nargs="*", default=["docking"], metavar="SCENARIO",
                   help="packaged scenario names or files (default: docking)")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="scenarios compiled at once, in processes")
    p.set_defaults(func=_warmup)

    p = sub.add_parser("scenarios", help="list the packaged scenarios")
    p.set_defaults(func=_scenarios)

    p = sub.add_parser("dmin", help="estimate the obstacle safe-zone bound d_min (eq. 25)")
    scenario_args(p)
    p.add_argument("--samples", type=int, default=256, help="sampled configurations of the envelope")
    p.set_defaults(func=_dmin)

    p = sub.add_parser("sweep", help="Monte Carlo sweep of a scenario (default: docking)")
    scenario_args(p)
    from uvms.batch.cli import add_sweep_arguments

    add_sweep_arguments(p)
    p.set_defaults(func=_sweep)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        with warnings.catch_warnings():  # (restores the usual display when the command ends)
            warnings.showwarning = partial(_show_warning, args.command)
            code = args.func(args)
        sys.stdout.flush()  # (here, so that a reader gone away is caught below and not at the interpreter's exit)
        return code
    except BrokenPipeError:  # the reader went away (``uvms describe | head``): stop quietly, as Unix tools do
        _silence_stdout()
        return 0
    except ConfigError as exc:
        print(f"uvms {args.command}: configuration error: {exc}", file=sys.stderr)
        return 2
    except RunFolderError as exc:
        print(f"uvms {args.command}: {exc}", file=sys.stderr)
        return 1


def _show_warning(command: str, message, category, filename, lineno, file=None, line=None) -> None:
    """A warning of the command's (a URDF's mesh replaced, a failed parallel compile) as one line of its own."""
    print(f"uvms {command}: warning: {message}", file=sys.stderr if file is None else file)


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush of a closed pipe raises nothing."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def entry() -> None:
    """The ``uvms`` command: :func:`main`, then exit with its status.

    Before the interpreter's teardown the heap is frozen (:func:`gc.freeze`): the collections that the teardown
    runs would otherwise walk every object the command made (numba's types and compiled libraries above all),
    0.6–0.8 s at the end of a warm ``uvms dock``. Only the command's own process does this; :func:`main` called
    from Python leaves the collector alone.
    """
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    entry()

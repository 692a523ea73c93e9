"""Monte Carlo sweeps of the docking scenario on a Dask cluster (a ``LocalCluster`` by default).

Every run gets its own seed, spawned from the sweep seed (``numpy.random.SeedSequence``), which draws its varied
values and seeds its simulation: the results do not depend on how many workers ran them, nor in which order.
Each finished run is written at once (atomically) to ``rows/NNNNNN.json``, so an interrupted sweep resumes where
it stopped, and a run that crashes is a failed row, not a lost one.

Nothing lost, nothing mixed:

- a sweep's identity is its resolved content (:attr:`SweepPlan.identity`), recorded in ``sweep.json``; a resume
  into the folder must have the same identity, and the Dask keys of its runs derive from it, so two sweeps on one
  scheduler never share results;
- a failure of the infrastructure (a lost scheduler, a task whose workers died too often, a cancelled future)
  leaves the run *undone* (:attr:`SweepResult.undone`), to be done by the next resume, never a failed row;
- the scenario is built once when the sweep is planned, so a scenario that no run could build (an unknown
  vehicle) is a ConfigError before anything starts; every wait on the cluster is bounded.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uvms.batch import folder
from uvms.batch.vary import Variation, parse_variation, toml_value
from uvms.configfile import read_toml
from uvms.errors import ConfigError, UVMSError
from uvms.scenarios import DockingScenario, build, kind_of, scenario_class
from uvms.scenarios.base import resolve_plugins
from uvms.scenarios.config import ScenarioConfig, apply_overrides, default_scenario_path, scenario_from_dict

CONNECT_TIMEOUT_S = 10.0  # default bound on connecting to a scheduler
WORKER_TIMEOUT_S = 60.0  # default bound on waiting for a worker (at the start, or when all are gone)

SUMMARY_FIELDS = DockingScenario.summary_fields  # the row fields of a docking sweep (each kind has its own)


def summary_fields(base: dict) -> tuple[str, ...]:
    """The summary fields a run's row keeps: those of the scenario kind that the base scenario names."""
    return scenario_class(kind_of(base)).summary_fields


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs: the base scenario (file + overrides), the variations, the number of runs, the seed."""

    runs: int
    variations: tuple[str, ...] = ()
    overrides: tuple[str, ...] = ()
    config_path: str | None = None
    seed: int = 0

    def __post_init__(self):
        if self.runs < 1:
            raise ConfigError("--runs", f"got {self.runs}", "a positive number of runs")
        if self.seed < 0:
            raise ConfigError("--seed", f"got {self.seed}", "a whole number >= 0")


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (plain data, cheap to ship)."""

    index: int
    seed: int
    base: dict
    overrides: tuple[str, ...]
    varied: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SweepPlan:
    """A sweep resolved: its runs, and its identity (what a resume must match, and what its Dask keys derive from).

    ``identity`` is the resolved base scenario (the config file with every ``--set`` applied, every default filled
    in), the overrides, the variations, the number of runs and the seed: the content, not the path the config file
    was given by. ``sweep_id`` is a hash of it."""

    spec: SweepSpec
    identity: dict
    sweep_id: str
    tasks: tuple[RunTask, ...]

    def key(self, task: RunTask) -> str:
        """The Dask key of a run: unique to this sweep (two sweeps on one scheduler never share a result)."""
        return f"uvms-run-{self.sweep_id}-{task.index:06d}"


def plan_sweep(spec: SweepSpec) -> SweepPlan:
    """The runs of a sweep, validated up front: a bad --vary or --set, or a scenario that cannot be built (an
    unknown vehicle, an unbounded d_min), fails here, before anything runs."""
    variations = [parse_variation(v) for v in spec.variations]
    path = Path(spec.config_path if spec.config_path else default_scenario_path())
    # (the user's parts' files found relative to the scenario file, else to the working directory, and kept
    # with absolute paths: every worker imports the same file)
    base = resolve_plugins(apply_overrides(read_toml(path), list(spec.overrides)), path.resolve().parent)
    base_config = scenario_from_dict(base)  # raises ConfigError on a bad base scenario
    _check_builds(base_config)
    children = np.random.SeedSequence(spec.seed).spawn(spec.runs)
    strides, stride = {}, 1  # grid variations: the last varies fastest
    for k in reversed(range(len(variations))):
        if variations[k].kind == "grid":
            strides[k] = stride
            stride *= len(variations[k].choices)
    tasks = []
    for index, child in enumerate(children):
        rng = np.random.default_rng(child)
        run_seed = int(child.generate_state(1, dtype=np.uint32)[0])
        overrides, varied, vectors = [], {}, {}
        for k, var in enumerate(variations):
            value = var.grid_value(index, strides[k]) if k in strides else var.sample(rng)
            varied[var.column] = value
            if var.index is None:
                overrides.append(f"{var.key}={toml_value(value)}")
                continue
            vector = vectors.setdefault(var.key, _vector(base_config, var))
            if var.index >= len(vector):
                raise ConfigError(f"--vary {var.column}", f"index {var.index} is out of range",
                                  f"an index below {len(vector)}")
            vector[var.index] = value
        overrides += [f"{key}={toml_value(vector)}" for key, vector in vectors.items()]
        overrides.append(f"simulation.seed={run_seed}")
        tasks.append(RunTask(index, run_seed, base, tuple(overrides), varied))
    if tasks:  # every sampled value must be valid for the schema (first run checked)
        _validate(tasks[0])
    identity = _json({"runs": spec.runs, "seed": spec.seed, "variations": list(spec.variations),
                      "overrides": list(spec.overrides), "scenario": base_config.model_dump()})
    files = {v.source: hashlib.sha256(repr(v.choices).encode()).hexdigest() for v in variations if v.source}
    if files:  # an @FILE list is its content: an edited file is another sweep
        identity["variation_files"] = files
    digest = hashlib.sha256(json.dumps(identity, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    return SweepPlan(spec, identity, digest[:16], tuple(tasks))


def _json(data):
    """``data`` as it reads back from JSON (tuples become lists), so a stored identity compares equal."""
    return json.loads(json.dumps(data))


def _check_builds(config: ScenarioConfig) -> None:
    """Build the base scenario once (about 0.03 s once the kernels are loaded): what no run could build fails the
    plan, as one ConfigError, rather than every run. A sampled value that breaks only some runs stays their failed
    rows."""
    try:
        build(config)
    except ConfigError:
        raise
    except (UVMSError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        raise ConfigError("scenario", f"cannot be built: {type(exc).__name__}: {exc}",
                          "a scenario that `uvms run` accepts") from None


def _vector(config, var: Variation) -> list:
    """The base value of an indexed key, as a list to modify."""
    node = config
    for part in var.key.split("."):
        if not hasattr(node, part):
            raise ConfigError(f"--vary {var.column}", "unknown scenario key", "a key of the scenario file")
        node = getattr(node, part)
    if not isinstance(node, (list, tuple)):
        raise ConfigError(f"--vary {var.column}", "the key is not a vector", "an index into a vector key such as "
                          "obstacle.center_m")
    return list(node)


def _validate(task: RunTask):
    scenario_from_dict(task.base, list(task.overrides))


def execute_run(task: RunTask) -> dict:
    """Run one sweep member; any exception becomes a failed row (never raises)."""
    row = {"index": task.index, "seed": task.seed, **{k: _plain(v) for k, v in task.varied.items()}}
    start = time.perf_counter()
    try:
        from uvms.scenarios.run import simulate, summarize

        summary = summarize(simulate(scenario_from_dict(task.base, list(task.overrides))))
        row.update({k: _plain(summary.get(k)) for k in summary_fields(task.base)})
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt):
            raise
        row.update({k: None for k in summary_fields(task.base)})
        row.update(status="failed", reason=f"{type(exc).__name__}: {exc}",
                   wall_time_s=time.perf_counter() - start)
    return row


def _plain(v):
    if isinstance(v, tuple):
        return json.dumps(list(v))
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class SweepResult:
    """What :func:`run_sweep` did: every row in the folder, the summary, and the runs it could not do."""

    rows: list[dict]
    summary: dict
    out_dir: Path
    resumed: int = 0  # runs found finished in the folder and not rerun
    undone: dict[int, str] = field(default_factory=dict)  # run index -> why the infrastructure did not finish it
    reread: list[int] = field(default_factory=list)  # runs done again because their row file could not be read

    @property
    def complete(self) -> bool:
        """Whether every run of the sweep has its row."""
        return not self.undone


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: the rows written so far are kept, and the same call resumes the sweep."""

    def __init__(self, kept: int, runs: int, out_dir: Path):
        self.kept, self.runs, self.out_dir = kept, runs, out_dir
        super().__init__(f"interrupted: {kept} of {runs} rows are kept in {out_dir}")


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run_sweep(spec: SweepSpec, out_dir: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, figures: bool = True, connect_timeout_s: float = CONNECT_TIMEOUT_S,
              worker_timeout_s: float = WORKER_TIMEOUT_S,
              notify: Callable[[str], None] | None = None) -> SweepResult:
    """Run (or resume) a sweep into ``out_dir``: rows/, runs.csv, summary.json, histograms.

    ``workers`` local worker processes (default: one per core), or the cluster of the Dask ``scheduler`` at that
    address. ``connect_timeout_s`` bounds the connection to the scheduler, ``worker_timeout_s`` the wait for a
    first worker (and for a new one when all are gone). ``notify`` gets the messages about the folder (a row that
    cannot be read, a stray file); default: standard error.

    Raises ConfigError for bad input, a folder that holds another sweep, or a scheduler that does not answer
    (nothing is written then); :class:`~uvms.batch.cluster.ClusterError` when no worker joins in time;
    :class:`SweepInterrupted` on Ctrl-C. Runs that the infrastructure did not finish are in ``result.undone``."""
    from uvms.batch.cluster import dask_client, run_tasks

    _check_options(workers, scheduler, connect_timeout_s, worker_timeout_s)
    notify = notify or _stderr
    out = Path(out_dir)
    rows_dir = out / "rows"
    plan = plan_sweep(spec)  # validates everything before anything is written
    known = folder.check_folder(out, plan.identity)
    done, reread = folder.read_rows(rows_dir, plan.tasks, summary_fields(plan.tasks[0].base), notify)
    todo = [t for t in plan.tasks if t.index not in done]
    resumed = len(plan.tasks) - len(todo)
    undone: dict[int, str] = {}
    try:
        if todo:
            with dask_client(scheduler=scheduler, workers=workers, connect_timeout_s=connect_timeout_s,
                             worker_timeout_s=worker_timeout_s) as client:
                if not known:  # the sweep really starts: claim the folder
                    out.mkdir(parents=True, exist_ok=True)
                    folder.write_identity(out, plan.identity, plan.sweep_id, spec.config_path)
                rows_dir.mkdir(exist_ok=True)
                bar = _progress_bar(len(todo)) if progress else None

                def keep(task: RunTask, row: dict) -> None:
                    folder.write_row(rows_dir, row)
                    done[task.index] = row
                    if bar is not None:
                        bar.update(1)

                try:
                    undone = run_tasks(client, todo, execute_run, plan.key, keep, worker_timeout_s=worker_timeout_s)
                finally:
                    if bar is not None:
                        bar.close()
    except KeyboardInterrupt:
        raise SweepInterrupted(len(done), len(plan.tasks), out) from None
    rows = [done[t.index] for t in plan.tasks if t.index in done]
    summary = _write_results(rows, spec, out, figures)
    return SweepResult(rows, summary, out, resumed, undone, [i for i in reread if i in done])


def _check_options(workers, scheduler, connect_timeout_s, worker_timeout_s) -> None:
    if workers is not None:
        if scheduler:
            raise ConfigError("--workers", "applies to the local cluster only", "either --workers K (a local "
                              "cluster) or --scheduler ADDRESS (that cluster's workers run the sweep)")
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError("--workers", f"got {workers!r}", "a whole number >= 1 of local worker processes")
    for name, value in (("--connect-timeout-s", connect_timeout_s), ("--worker-timeout-s", worker_timeout_s)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(name, f"got {value!r}", "a finite number of seconds > 0")


def _progress_bar(total: int):
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="sweep", dynamic_ncols=True)


def _write_results(rows: list[dict], spec: SweepSpec, out: Path, figures: bool) -> dict:
    """runs.csv, summary.json and the histograms of the rows there are (atomically, each)."""
    from uvms.atomic import write_text_atomic
    from uvms.batch.report import summarize_sweep, write_histograms, write_runs_csv

    write_runs_csv(rows, out / "runs.csv")
    summary = summarize_sweep(rows, spec)
    if figures and rows:
        try:
            summary["figures"] = write_histograms(rows, out)
        except Exception as exc:  # noqa: BLE001 - figures never cost the results
            summary["figures_error"] = f"{type(exc).__name__}: {exc}"
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary

"""Monte Carlo sweeps of the docking scenario on a Dask cluster (a ``LocalCluster`` by default).

Every run gets its own seed, spawned from the sweep seed (``numpy.random.SeedSequence``), which draws its varied
values and seeds its simulation: the results do not depend on how many workers ran them, nor in which order.
Each finished run is written at once to ``rows/NNNNNN.json``, so an interrupted sweep resumes where it stopped
and a crashed run is a failed row, not a lost one.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from uvms.batch.vary import Variation, parse_variation, toml_value
from uvms.configfile import read_toml
from uvms.errors import ConfigError
from uvms.scenarios.config import apply_overrides, default_scenario_path, scenario_from_dict

SUMMARY_FIELDS = (
    "status", "reason", "docked", "docking_time_s", "final_feature_error", "final_position_error_m",
    "final_attitude_error_deg", "min_obstacle_distance_m", "obstacle_radius_m", "d_min_m", "collision",
    "obstacle_activations", "excluded_joint_switches", "max_thrust_N", "max_joint_torque_Nm", "saturated_fraction",
    "sim_time_s", "wall_time_s", "setup_time_s", "real_time_factor",
)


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


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (plain data, cheap to ship)."""

    index: int
    seed: int
    base: dict
    overrides: tuple[str, ...]
    varied: dict = field(default_factory=dict)


def plan_sweep(spec: SweepSpec) -> list[RunTask]:
    """The runs of a sweep, validated up front: a bad --vary or --set fails here, before anything runs."""
    variations = [parse_variation(v) for v in spec.variations]
    base = read_toml(spec.config_path if spec.config_path else default_scenario_path())
    base = apply_overrides(base, list(spec.overrides))
    base_config = scenario_from_dict(base)  # raises ConfigError on a bad base scenario
    children = np.random.SeedSequence(spec.seed).spawn(spec.runs)
    tasks = []
    for index, child in enumerate(children):
        rng = np.random.default_rng(child)
        run_seed = int(child.generate_state(1, dtype=np.uint32)[0])
        overrides, varied, vectors = [], {}, {}
        for var in variations:
            value = var.sample(rng)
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
    return tasks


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
        row.update({k: _plain(summary.get(k)) for k in SUMMARY_FIELDS})
    except BaseException as exc:  # noqa: BLE001 - a crashed run is a failed row
        if isinstance(exc, KeyboardInterrupt):
            raise
        row.update({k: None for k in SUMMARY_FIELDS})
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
    rows: list[dict]
    summary: dict
    out_dir: Path
    resumed: int = 0  # runs found finished in the folder and not rerun


def run_sweep(spec: SweepSpec, out_dir: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True, figures: bool = True) -> SweepResult:
    """Run (or resume) a sweep into ``out_dir``: rows/, runs.csv, summary.json, histograms."""
    out = Path(out_dir)
    rows_dir = out / "rows"
    tasks = plan_sweep(spec)  # validates everything before anything is written
    rows_dir.mkdir(parents=True, exist_ok=True)
    _check_plan(out, spec)
    done = {int(p.stem): json.loads(p.read_text()) for p in rows_dir.glob("*.json")}
    todo = [t for t in tasks if t.index not in done]
    resumed = len(tasks) - len(todo)
    if todo:
        _run_on_dask(todo, rows_dir, done, workers, scheduler, progress)
    rows = [done[t.index] for t in tasks if t.index in done]
    from uvms.batch.report import summarize_sweep, write_histograms, write_runs_csv

    write_runs_csv(rows, out / "runs.csv")
    summary = summarize_sweep(rows, spec)
    if figures and rows:
        try:
            summary["figures"] = write_histograms(rows, out)
        except Exception as exc:  # figures never cost the results
            summary["figures_error"] = f"{type(exc).__name__}: {exc}"
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return SweepResult(rows, summary, out, resumed)


def _check_plan(out: Path, spec: SweepSpec):
    plan_file = out / "sweep.json"
    data = asdict(spec)
    data["variations"], data["overrides"] = list(spec.variations), list(spec.overrides)
    if plan_file.exists():
        previous = json.loads(plan_file.read_text())
        if previous != data:
            raise ConfigError("--out", f"{out} holds a different sweep ({plan_file})",
                              "an empty folder, or the same sweep to resume it")
    else:
        plan_file.write_text(json.dumps(data, indent=2) + "\n")


def _run_on_dask(todo, rows_dir: Path, done: dict, workers, scheduler, progress):
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers if workers else (os.cpu_count() or 1)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="run", desc="sweep", dynamic_ncols=True)
    try:
        futures = {client.submit(execute_run, t, pure=False, key=f"uvms-run-{t.index}"): t for t in todo}
        for future in as_completed(futures):
            task = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # the worker itself died
                row = {"index": task.index, "seed": task.seed, **{k: _plain(v) for k, v in task.varied.items()},
                       **{k: None for k in SUMMARY_FIELDS}, "status": "failed",
                       "reason": f"worker failure: {type(exc).__name__}: {exc}"}
            (rows_dir / f"{task.index:06d}.json").write_text(json.dumps(row) + "\n")
            done[task.index] = row
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()

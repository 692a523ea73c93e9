"""Run any scenario end to end and write its run folder.

A run folder always ends complete, even when the run fails (singularity, divergence, markers leaving the image,
Ctrl-C): ``config.resolved.toml``, ``summary.json`` (``status`` and ``reason``), ``trajectory.csv``, ``scene.json``
(what the figures draw besides the log) and the figures of what was simulated.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uvms.scenarios.base import build
from uvms.scenarios.config import to_toml
from uvms.sim.engine import Run


@dataclass
class RunResult:
    run: Run
    summary: dict
    out_dir: Path | None


def summarize(run: Run) -> dict:
    """The fields of ``summary.json`` (the scenario's)."""
    return run.scenario.summarize(run)


def simulate(config, *, progress: bool = False, fast: bool = True) -> Run:
    """Simulate a scenario of any kind; failures end the run with ``status = "failed"`` and the reason (never
    raise; a configuration error found while building the scenario is raised as :class:`~uvms.errors.ConfigError`).

    ``fast`` runs the periods without a decision in compiled chunks (:mod:`uvms.sim.compiled`); ``fast=False``
    steps every period in Python (the reference loop; both give the same run)."""
    start = time.perf_counter()
    scenario = build(config)
    sim = scenario.simulation()
    bar = None  # shown from the second period on: the first one carries any JIT compile

    def first_period():
        nonlocal bar
        if progress and scenario.duration_s > 5.0:
            from tqdm import tqdm

            bar = tqdm(total=int(round(scenario.duration_s / sim.period_s)), initial=1, unit="step",
                       desc=scenario.kind, leave=False, dynamic_ncols=True)

    try:
        run = sim.run_for(scenario.duration_s, fast=fast, start=start, on_first_period=first_period,
                          progress=lambda n: bar.update(n) if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    run.scenario, run.scene = scenario, scenario.scene()
    return run


def write_run_folder(run: Run, out_dir: str | Path, *, figures: bool = True, animation: bool = True) -> dict:
    """Write config, trajectory, scene, summary and the scenario's figures; return the summary."""
    from uvms.viz import write_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenario = run.scenario
    (out / "config.resolved.toml").write_text(to_toml(scenario.config))
    run.trajectory.to_csv(out / "trajectory.csv")
    (out / "scene.json").write_text(json.dumps(_jsonable(run.scene), indent=1) + "\n")
    summary = summarize(run)
    if figures:
        try:
            summary["figures"] = write_figures(run, out, animation=animation, names=scenario.figures)
        except Exception as exc:  # a figure must never cost the run its results
            summary["figures_error"] = f"{type(exc).__name__}: {exc}"
    (out / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
    return summary


def run_scenario(config, out_dir: str | Path | None = None, *, progress: bool = False, figures: bool = True,
                 animation: bool = True) -> RunResult:
    """Simulate a scenario and, with ``out_dir``, write its complete run folder."""
    run = simulate(config, progress=progress)
    if out_dir is None:
        return RunResult(run, summarize(run), None)
    summary = write_run_folder(run, out_dir, figures=figures, animation=animation)
    return RunResult(run, summary, Path(out_dir))


run_docking = run_scenario  # the docking scenario is one scenario among others


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value

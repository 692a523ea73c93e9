"""Run any scenario end to end and write its run folder.

A run folder always ends complete, even when the run fails (singularity, divergence, markers leaving the image,
Ctrl-C, SIGTERM): ``config.resolved.toml``, ``summary.json`` (``status`` and ``reason``), ``trajectory.csv``,
``scene.json`` (what the figures draw besides the log), the replay page ``replay.html`` and the figures of what
was simulated (PNG; PDF copies and the animated GIF on request). The folder is
checked and locked before the run starts, and written by :mod:`uvms.sim.runfolder` (results first, then the
figures; every file whole). A long run's log spills into the folder while it runs (an anonymous file, gone with
the run) and ``trajectory.csv`` is written from it block by block, so memory stays bounded whatever the duration.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

from uvms.interrupts import interrupt_of
from uvms.scenarios.base import build
from uvms.scenarios.config import to_toml
from uvms.sim.engine import Run
from uvms.sim.runfolder import RunFolder, TextStream, jsonable, prepare_run_folder, write_run
from uvms.viz.workers import FigureWorkers

CONFIG_NAME = "config.resolved.toml"
TRAJECTORY_NAME = "trajectory.csv"
SCENE_NAME = "scene.json"
CAMERA_DIR = "camera"  # a rendered camera's frames


@dataclass
class RunResult:
    run: Run
    summary: dict
    out_dir: Path | None


def summarize(run: Run) -> dict:
    """The fields of ``summary.json`` (the scenario's)."""
    return run.scenario.summarize(run)


def simulate(config, *, progress: bool = False, fast: bool = True, log_dir: str | Path | None = None) -> Run:
    """Simulate a scenario of any kind; failures end the run with ``status = "failed"`` and the reason (never
    raise; a configuration error found while building the scenario is raised as :class:`~uvms.errors.ConfigError`).

    ``fast`` runs the periods without a decision in compiled chunks (:func:`uvms.sim.loop.run_chunk`); ``fast=False``
    steps every period in Python (the reference loop; both give the same run). ``log_dir``: where the log spills
    the rows beyond its in-memory bound (the run folder; None: the temp dir)."""
    start = time.perf_counter()
    scenario = build(config)
    sim = scenario.simulation()
    if log_dir is not None:
        sim.log_dir = log_dir
        sim.reset()  # (a new, empty log that spills there)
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


def write_run_folder(run: Run, out_dir: str | Path | RunFolder, *, figures: bool = True, replay: bool = True,
                     animation: bool = False, pdf: bool = False, view_3d: bool = False, force: bool = False,
                     workers: FigureWorkers | None = None) -> dict:
    """Write config, trajectory, scene and summary, then the replay page and the scenario's figures
    (:func:`uvms.sim.runfolder.write_run`, which lists them in the summary as ``figures``, the page as
    ``replay``); return the summary.

    ``out_dir``: a folder, checked, locked and cleared by :func:`~uvms.sim.runfolder.prepare_run_folder` (new,
    empty or an earlier run folder; any folder with ``force``), or a RunFolder already prepared (left open).
    ``figures``: the scenario's figures as PNG (with ``pdf``, PDF copies too; with ``view_3d``, the static 3-D
    view ``trajectory_3d`` too); ``replay``: ``replay.html``; ``animation``: ``animation.gif``. ``workers``
    (:class:`uvms.viz.workers.FigureWorkers`, started before the run) draw the figures while this process writes
    the trajectory and the replay page; without, they are drawn here, one after another.
    """
    if not isinstance(out_dir, RunFolder):
        with prepare_run_folder(out_dir, force=force, field="out_dir") as folder:
            return write_run_folder(run, folder, figures=figures, replay=replay, animation=animation, pdf=pdf,
                                    view_3d=view_3d, workers=workers)
    scenario = run.scenario
    formats = ("png", "pdf") if pdf else ("png",)
    names = tuple(dict.fromkeys(scenario.figures + (("trajectory_3d",) if view_3d else ()))) if figures else ()

    def figure_plan():  # (made before the results are written: the workers draw while they are)
        plan = {}
        if replay:
            from uvms.viz.replay import REPLAY_NAME, replay_html

            plan["replay"] = lambda: {REPLAY_NAME: replay_html(run)}
        if workers is not None and (figures or animation):
            plan.update(workers.plan(run, names=names, animation=animation, formats=formats))
        elif figures or animation:
            from uvms.viz.export import figure_files

            plan.update(figure_files(run, animation=animation, formats=formats, names=names))
        return plan

    files = {CONFIG_NAME: lambda: to_toml(scenario.config), TRAJECTORY_NAME: TextStream(run.trajectory.write_csv),
             SCENE_NAME: lambda: json.dumps(jsonable(run.scene), indent=1) + "\n", **camera_frame_files(run)}
    return write_run(out_dir, files=files, summary=summarize(run),
                     figures=figure_plan if figures or replay or animation else None)


def camera_frame_files(run: Run) -> dict:
    """A rendered camera's saved frames: ``camera/frame_NNNNN.png`` and ``camera/frames.csv`` (``t_s,file``, the
    file relative to ``camera/``)."""
    if not run.camera_frames:
        return {}
    files, lines = {}, ["t_s,file"]
    for i, (t_s, png) in enumerate(run.camera_frames):
        name = f"frame_{i:05d}.png"
        files[f"{CAMERA_DIR}/{name}"] = lambda png=png: png
        lines.append(f"{t_s:.6f},{name}")
    files[f"{CAMERA_DIR}/frames.csv"] = lambda: "\n".join(lines) + "\n"
    return files


def run_scenario(config, out_dir: str | Path | RunFolder | None = None, *, progress: bool = False,
                 figures: bool = True, replay: bool = True, animation: bool = False, pdf: bool = False,
                 view_3d: bool = False, force: bool = False, workers: FigureWorkers | None = None) -> RunResult:
    """Simulate a scenario and, with ``out_dir``, write its complete run folder (``figures``, ``replay``,
    ``animation``, ``pdf``, ``view_3d`` and ``workers`` as in :func:`write_run_folder`).

    The folder is checked and locked before the run starts (:func:`~uvms.sim.runfolder.prepare_run_folder`, with
    ``force``), so a folder that cannot be used costs no simulation; a RunFolder already prepared is taken as is
    (and closed at the end). Ctrl-C during the setup, before :func:`simulate` can end the run itself, leaves the
    config and a failed summary, and is raised again.
    """
    if out_dir is None:
        run = simulate(config, progress=progress)
        return RunResult(run, summarize(run), None)
    folder = out_dir if isinstance(out_dir, RunFolder) else prepare_run_folder(out_dir, force=force, field="out_dir")
    with folder:
        try:
            run = simulate(config, progress=progress, log_dir=folder.root)
        except (KeyboardInterrupt, SystemError) as exc:  # (one that came inside a kernel shows as a SystemError)
            interrupt = interrupt_of(exc)
            if interrupt is None:
                raise
            write_run(folder, files={CONFIG_NAME: lambda: to_toml(config)},
                      summary={"status": "failed", "reason": "interrupted during the setup, before the first "
                               "control period (nothing was simulated)"})
            raise interrupt from None
        summary = write_run_folder(run, folder, figures=figures, replay=replay, animation=animation, pdf=pdf,
                                   view_3d=view_3d, workers=workers)
    return RunResult(run, summary, folder.root)


run_docking = run_scenario  # the docking scenario is one scenario among others

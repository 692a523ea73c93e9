"""Run the docking scenario end to end and write its run folder.

A run folder always ends complete, even when the run fails (singularity, divergence, markers leaving the image,
Ctrl-C): ``config.resolved.toml``, ``summary.json`` (``status`` and ``reason``), ``trajectory.csv`` and the
figures of what was simulated. The folder is checked and locked before the run starts, and written by
:mod:`uvms.sim.runfolder` (results first, then the figures; every file whole).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uvms.errors import UVMSError
from uvms.scenarios import fastpath
from uvms.scenarios.config import ScenarioConfig, to_toml
from uvms.scenarios.docking import DockingRun, DockingSimulation, build_docking
from uvms.sim.runfolder import RunFolder, prepare_run_folder, write_run

CONFIG_NAME = "config.resolved.toml"
TRAJECTORY_NAME = "trajectory.csv"


@dataclass
class RunResult:
    run: DockingRun
    summary: dict
    out_dir: Path | None


def _docked_mask(traj, criteria) -> np.ndarray:
    if len(traj) == 0:
        return np.zeros(0, dtype=bool)
    return ((traj["feature_error_norm"] < criteria.feature_error)
            & (traj["camera_position_error_m"] < criteria.position_error_m)
            & (traj["camera_attitude_error_deg"] < criteria.attitude_error_deg))


def summarize(run: DockingRun) -> dict:
    """The fields of ``summary.json``."""
    setup, traj = run.setup, run.trajectory
    cfg = setup.config
    mask = _docked_mask(traj, cfg.docking)
    docked = bool(len(mask) and mask[-1])
    docking_time = math.nan
    if docked:
        not_docked = np.flatnonzero(~mask)
        first = not_docked[-1] + 1 if len(not_docked) else 0
        docking_time = float(traj["t_s"][first])
    thrust = traj.group("thrust")
    torque = traj.group("joint_torque")
    last = lambda c: float(traj[c][-1]) if len(traj) else math.nan  # noqa: E731
    summary = {
        "status": run.status,
        "reason": run.reason,
        "docked": docked,
        "docking_time_s": docking_time,
        "final_feature_error": last("feature_error_norm"),
        "final_position_error_m": last("camera_position_error_m"),
        "final_attitude_error_deg": last("camera_attitude_error_deg"),
        "min_obstacle_distance_m": run.min_obstacle_distance_m if setup.obstacle is not None else math.nan,
        "obstacle_radius_m": cfg.obstacle.radius_m if setup.obstacle is not None else math.nan,
        "d_min_m": setup.d_min_m if setup.d_min_m is not None else math.nan,
        "collision": bool(setup.obstacle is not None and run.min_obstacle_distance_m < cfg.obstacle.radius_m),
        "obstacle_activations": run.obstacle_activations,
        "excluded_joint_switches": run.excluded_joint_switches,
        "max_thrust_N": float(np.abs(thrust).max()) if thrust.size else 0.0,
        "max_joint_torque_Nm": float(np.abs(torque).max()) if torque.size else 0.0,
        "saturated_fraction": run.saturated_steps / run.control_steps if run.control_steps else 0.0,
        "sim_time_s": run.t_end_s,
        "wall_time_s": run.wall_time_s,
        "setup_time_s": run.setup_time_s,
        "real_time_factor": _real_time_factor(run, cfg.control_period_s),
        "activation_policy": cfg.controller.activation,
        "seed": cfg.simulation.seed,
        "control_rate_hz": cfg.simulation.control_rate_hz,
        "dt_s": cfg.simulation.dt_s,
        "desired_features": [float(x) for x in setup.p_star],
    }
    if setup.d_min_report is not None:
        r = setup.d_min_report
        summary["d_min_estimate"] = {k: getattr(r, k) for k in r.__dataclass_fields__}
    return summary


def _real_time_factor(run: DockingRun, period_s: float) -> float:
    """Simulated time over wall time for the steps after the first (which carries setup and JIT work,
    reported as ``setup_time_s``)."""
    loop_s = run.wall_time_s - run.setup_time_s
    steps_s = run.t_end_s - period_s
    return steps_s / loop_s if loop_s > 0.0 and steps_s > 0.0 else math.nan


CHUNK = 100  # control periods per compiled call (Ctrl-C and the progress bar act between calls)


def simulate(config: ScenarioConfig, *, progress: bool = False, fast: bool = True) -> DockingRun:
    """Simulate a scenario; failures end the run with ``status = "failed"`` and the reason (never raise).

    ``fast`` runs the periods without a set-based decision in compiled chunks (:mod:`uvms.scenarios.fastpath`);
    ``fast=False`` steps every period in Python (the reference loop; both give the same run)."""
    start = time.perf_counter()
    setup = build_docking(config)
    sim = DockingSimulation(setup)
    run = sim.run
    period = config.control_period_s
    n_steps = int(round(config.simulation.duration_s / period))
    bar = None  # shown from the second period on: the first one carries any JIT compile
    settle = int(round(config.simulation.settle_time_s / period))
    stop = config.simulation.stop_when_docked
    k = 0
    try:
        while k < n_steps:
            if k > 0 and fast and sim.fast_path_ready():
                done, why = sim.advance(k, min(CHUNK, n_steps - k))
                k += done
                if bar is not None:
                    bar.update(done)
                if why == fastpath.DOCKED:
                    break
                if why == fastpath.COMPLETED:
                    continue
            if k == n_steps:
                break
            sim.step(k * period)  # the Python loop body: the first period, and every one with a decision
            if k == 0:  # building, the d_min estimate and the first step carry any JIT compile or cache load
                if fast and sim.fast_path_ready():
                    sim.advance(1, 0)  # and so does the compiled chunk: load it now, outside the timed loop
                run.setup_time_s = time.perf_counter() - start
                if progress and config.simulation.duration_s > 5.0:
                    from tqdm import tqdm

                    bar = tqdm(total=n_steps, unit="step", desc="docking", leave=False, dynamic_ncols=True)
            k += 1
            if bar is not None:
                bar.update(1)
            if stop:
                sim.docked_for = sim.docked_for + 1 if sim.docked_now(config.docking) else 0
                if sim.docked_for > settle:
                    break
        if stop and sim.docked_for > settle:
            run.reason = f"docked; stopped after {config.simulation.settle_time_s} s of settling"
        else:
            run.reason = "completed the configured duration"
    except UVMSError as exc:
        run.status, run.reason = "failed", f"{type(exc).__name__}: {exc}"
    except np.linalg.LinAlgError as exc:  # e.g. the actuators lose rank in some configuration
        run.status, run.reason = "failed", f"a factorization failed at t = {run.t_end_s:.3f} s: {exc}"
    except KeyboardInterrupt:
        run.status, run.reason = "failed", f"interrupted by the user (Ctrl-C) at t = {run.t_end_s:.3f} s"
    finally:
        if bar is not None:
            bar.close()
        run.wall_time_s = time.perf_counter() - start
    return run


def write_run_folder(run: DockingRun, out_dir: str | Path | RunFolder, *, figures: bool = True,
                     animation: bool = True, force: bool = False) -> dict:
    """Write config, trajectory and summary, then the figures (:func:`uvms.sim.runfolder.write_run`); return
    the summary.

    ``out_dir``: a folder, checked, locked and cleared by :func:`~uvms.sim.runfolder.prepare_run_folder` (new,
    empty or an earlier run folder; any folder with ``force``), or a RunFolder already prepared (left open).
    """
    if not isinstance(out_dir, RunFolder):
        with prepare_run_folder(out_dir, force=force, field="out_dir") as folder:
            return write_run_folder(run, folder, figures=figures, animation=animation)

    def figure_plan():
        from uvms.viz import figure_files

        return figure_files(run, animation=animation)

    return write_run(out_dir, files={CONFIG_NAME: lambda: to_toml(run.setup.config),
                                     TRAJECTORY_NAME: run.trajectory.csv_text},
                     summary=summarize(run), figures=figure_plan if figures else None)


def run_docking(config: ScenarioConfig, out_dir: str | Path | RunFolder | None = None, *, progress: bool = False,
                figures: bool = True, animation: bool = True, force: bool = False) -> RunResult:
    """Simulate a docking scenario and, with ``out_dir``, write its complete run folder.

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
            run = simulate(config, progress=progress)
        except KeyboardInterrupt:
            write_run(folder, files={CONFIG_NAME: lambda: to_toml(config)},
                      summary={"status": "failed", "reason": "interrupted during the setup, before the first "
                               "control period (nothing was simulated)"})
            raise
        summary = write_run_folder(run, folder, figures=figures, animation=animation)
    return RunResult(run, summary, folder.root)


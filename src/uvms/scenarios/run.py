"""Run the docking scenario end to end and write its run folder.

A run folder always ends complete, even when the run fails (singularity, divergence, markers leaving the image,
Ctrl-C): ``config.resolved.toml``, ``summary.json`` (``status`` and ``reason``), ``trajectory.csv`` and the
figures of what was simulated.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uvms.errors import UVMSError
from uvms.scenarios import fastpath
from uvms.scenarios.config import ScenarioConfig, to_toml
from uvms.scenarios.docking import DockingRun, DockingSimulation, build_docking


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


def write_run_folder(run: DockingRun, out_dir: str | Path, *, figures: bool = True, animation: bool = True) -> dict:
    """Write config, summary, trajectory and figures; return the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.resolved.toml").write_text(to_toml(run.setup.config))
    run.trajectory.to_csv(out / "trajectory.csv")
    summary = summarize(run)
    if figures:
        try:
            from uvms.viz import write_figures

            summary["figures"] = write_figures(run, out, animation=animation)
        except Exception as exc:  # a figure must never cost the run its results
            summary["figures_error"] = f"{type(exc).__name__}: {exc}"
    (out / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
    return summary


def run_docking(config: ScenarioConfig, out_dir: str | Path | None = None, *, progress: bool = False,
                figures: bool = True, animation: bool = True) -> RunResult:
    """Simulate a docking scenario and, with ``out_dir``, write its complete run folder."""
    run = simulate(config, progress=progress)
    if out_dir is None:
        return RunResult(run, summarize(run), None)
    summary = write_run_folder(run, out_dir, figures=figures, animation=animation)
    return RunResult(run, summary, Path(out_dir))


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

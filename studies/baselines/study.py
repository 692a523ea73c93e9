"""The baselines study of issue 16: the hierarchical compliance controller against kinematic set-based task
priority (TPIK) and the operational space formulation (OSF), on the same model, tasks, references and allocation.

Every scenario of ``SCENARIOS`` (one that is not packaged is skipped, and the table says so) runs under every
condition of ``CONDITIONS`` with every controller; the nominal runs are repeated with the lower task (the joint
task) switched off, ``controller.joint_stiffness = 0`` and ``controller.joint_damping = 0``, for the priority
check: the top task's error with the lower one and without it.
The baselines' gains are mapped from the compliance gains (uvms.control.gains; docs/controller.md §10).

    python studies/baselines/study.py [--out studies/baselines/results] [--images docs/images] [--workers 2]

writes ``OUT/results.json`` (every run's metrics), ``OUT/table.md`` (the tables of docs/results.md) and the figures
``baselines_free.png``, ``baselines_contact.png`` and ``baselines_priority.png`` into ``--images``. About a minute
on two workers once the kernels are cached.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

SCENARIOS = {  # name: packaged file
    "free": "docking.toml",
    "safety": "docking-safety.toml",
    "contact": "docking-insertion.toml",
}
CONDITIONS = {  # name: overrides of the plant (the controller's model keeps the nominal parameters)
    "nominal": [],
    "model error": ["vehicle.added_mass_error=-0.3", "vehicle.damping_error=0.5"],  # the controller's model
    "current 0.2 m/s": ["vehicle.current_m_s=[0.0, 0.2, 0.0]"],  # across the approach (world y), plant only
}
CONTROLLERS = ("compliance", "tpik", "osf")
WITHOUT_LOWER = ["controller.joint_stiffness=0.0", "controller.joint_damping=0.0"]
LABEL = {"compliance": "compliance", "tpik": "TPIK", "osf": "OSF"}
COLOR = {"compliance": "tab:blue", "tpik": "tab:orange", "osf": "tab:green"}
SERIES = ("t_s", "feature_error_norm", "obstacle_distance_m", "station_contact_force_N",
          "receptacle_contact_force_N", "probe_axial_m", "probe_radial_m")
FIELDS = ("status", "reason", "docked", "docking_time_s", "latched", "latch_time_s", "insertion_start_s",
          "insertion_failure", "final_feature_error", "final_position_error_m", "final_attitude_error_deg",
          "min_obstacle_distance_m", "d_min_m", "min_hull_clearance_m", "collision", "obstacle_activations",
          "excluded_joint_switches", "saturated_fraction", "max_thrust_N", "peak_contact_force_N",
          "preload_force_N", "real_time_factor", "wall_time_s")


def packaged(file: str) -> bool:
    from uvms.scenarios import packaged_path

    return packaged_path(file).is_file()


def camera_velocity_error(scenario, traj, until_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, ‖J_cζ − ν_c‖ linear [m/s]) over the IBVS approach (rows with features, t ≤ ``until_s``): the top
    task's velocity error, from the log's state and IBVS twist (the plant's camera Jacobian)."""
    from uvms import dynamics

    model = scenario.plant
    n = model.n_joints
    cols = traj.columns
    idx = lambda names: [cols.index(c) for c in names]  # noqa: E731
    a = traj.array()
    t = a[:, cols.index("t_s")]
    keep = np.isfinite(a[:, cols.index("feature_error_norm")]) & (t <= until_s)
    q = a[:, idx(["base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz"]
                 + [f"theta_{j + 1}_rad" for j in range(n)])]
    zeta = a[:, idx(["base_u_m_s", "base_v_m_s", "base_w_m_s", "base_p_rad_s", "base_q_rad_s", "base_r_rad_s"]
                    + [f"theta_dot_{j + 1}_rad_s" for j in range(n)])]
    nu = a[:, idx(["ibvs_vx_m_s", "ibvs_vy_m_s", "ibvs_vz_m_s", "ibvs_wx_rad_s", "ibvs_wy_rad_s",
                   "ibvs_wz_rad_s"])]
    err = np.full(len(t), np.nan)
    for k in np.flatnonzero(keep):
        twist = dynamics.frame_jacobian(model, np.ascontiguousarray(q[k]), "camera") @ zeta[k]
        err[k] = float(np.linalg.norm(twist[:3] - nu[k, :3]))
    return t[keep], err[keep]


def priority_leak(scenario, without, traj, until_s: float, every: int = 10) -> tuple:
    """(RMS of ‖J_cΔζ̇‖ linear [m/s²], RMS of ‖Δθ̈‖ [rad/s²], the times, ‖J_cΔζ̇‖ at them) over the IBVS
    approach with the obstacle task
    inactive, every ``every``-th logged state: Δζ̇ = M_plant⁻¹Δτ, Δτ the part of the inactive hierarchy's torque
    that the joint task adds (its controller against ``without``'s, whose joint gains are zero) at the same
    state and references. Strict priority makes the first zero; it measures how much the lower task moves the
    top one on the plant (model error included)."""
    from uvms import dynamics
    from uvms.control import TaskReference

    model, n = scenario.plant, scenario.plant.n_joints
    full_ctl = scenario.controller.controller_for((), ())
    bare_ctl = without.controller.controller_for((), ())
    cols = traj.columns
    a = traj.array()
    idx = lambda names: [cols.index(c) for c in names]  # noqa: E731
    q_all = a[:, idx(["base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz"]
                     + [f"theta_{j + 1}_rad" for j in range(n)])]
    z_all = a[:, idx(["base_u_m_s", "base_v_m_s", "base_w_m_s", "base_p_rad_s", "base_q_rad_s", "base_r_rad_s"]
                     + [f"theta_dot_{j + 1}_rad_s" for j in range(n)])]
    nu = a[:, idx(["ibvs_vx_m_s", "ibvs_vy_m_s", "ibvs_vz_m_s", "ibvs_wx_rad_s", "ibvs_wy_rad_s",
                   "ibvs_wz_rad_s"])]
    t = a[:, cols.index("t_s")]
    active_cols = [cols.index(c) for c in cols if c.endswith("_task_active")]  # every set task inactive
    inactive = np.all(a[:, active_cols] == 0.0, axis=1) if active_cols else np.ones(len(t), dtype=bool)
    rows = np.flatnonzero(np.isfinite(a[:, cols.index("feature_error_norm")]) & (t <= until_s) & inactive)[::every]
    joints = TaskReference(np.array(scenario.theta_C), np.zeros(n), np.zeros(n))
    top, low = [], []
    for k in rows:
        q, zeta = np.ascontiguousarray(q_all[k]), np.ascontiguousarray(z_all[k])
        refs = {"camera": TaskReference(velocity=nu[k], acceleration=np.zeros(6)), "joints": joints}
        d_tau = full_ctl.compute(t[k], q, zeta, refs).tau - bare_ctl.compute(t[k], q, zeta, refs).tau
        d_acc = np.linalg.solve(dynamics.mass_matrix(model, q), d_tau)
        top.append(np.linalg.norm((dynamics.frame_jacobian(model, q, "camera") @ d_acc)[:3]))
        low.append(np.linalg.norm(d_acc[6:]))
    rms = lambda x: float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan  # noqa: E731
    return rms(top), rms(low), t[rows], np.array(top)


def one_run(job: dict) -> dict:
    """Simulate one (scenario, condition, controller, variant) and return its metrics and series."""
    from uvms.scenarios import build, load_scenario, packaged_path
    from uvms.scenarios.run import simulate, summarize

    overrides = [f'controller.kind="{job["controller"]}"', *CONDITIONS[job["condition"]]]
    if job["variant"] == "without lower task":
        overrides += WITHOUT_LOWER
    start = time.perf_counter()
    run = simulate(load_scenario(packaged_path(job["file"]), overrides))
    s = summarize(run)
    traj = run.trajectory
    out = dict(job, **{k: s.get(k) for k in FIELDS if k in s})
    out["elapsed_s"] = time.perf_counter() - start
    bodies = s.get("bodies", {})
    out["min_clearance_by_body_m"] = {name: b["min_hull_clearance_m"] for name, b in bodies.items()}
    until = s.get("insertion_start_s")
    until = until if until is not None and math.isfinite(until) else math.inf
    t, err = camera_velocity_error(run.scenario, traj, until)
    out["camera_velocity_error_rms_m_s"] = float(np.sqrt(np.mean(err ** 2))) if len(err) else math.nan
    if job["variant"] == "full" and job["scenario"] != "contact":  # (the contact scenario's approach is the free one)
        without = build(load_scenario(packaged_path(job["file"]), overrides + WITHOUT_LOWER))
        out["leak_top_rms_m_s2"], out["lower_own_rms_rad_s2"], t_leak, leak = priority_leak(run.scenario, without,
                                                                                         traj, until)
    intended = ("station", "receptacle")
    others = [b["min_hull_clearance_m"] for name, b in bodies.items() if name not in intended]
    out["min_clearance_unintended_m"] = min(others) if others else math.nan
    if "probe_axial_m" in traj.columns and len(traj):
        last = traj.last()
        out["final_probe_axial_m"] = float(last[traj.index("probe_axial_m")])
        out["final_probe_radial_m"] = float(last[traj.index("probe_radial_m")])
    a = traj.array()
    cols = traj.columns
    out["series"] = {c: a[::5, cols.index(c)].tolist() for c in SERIES if c in cols}
    out["series"]["camera_velocity_error_t_s"] = t[::5].tolist()
    out["series"]["camera_velocity_error_m_s"] = err[::5].tolist()
    if "leak_top_rms_m_s2" in out:
        out["series"]["leak_t_s"], out["series"]["leak_m_s2"] = t_leak.tolist(), leak.tolist()
    return out


def jobs() -> tuple[list[dict], list[str]]:
    todo, skipped = [], []
    for scenario, file in SCENARIOS.items():
        if not packaged(file):
            skipped.append(f"{scenario} ({file} is not packaged yet)")
            continue
        for condition in CONDITIONS:
            for controller in CONTROLLERS:
                todo.append(dict(scenario=scenario, file=file, condition=condition, controller=controller,
                                 variant="full"))
        for controller in CONTROLLERS:
            todo.append(dict(scenario=scenario, file=file, condition="nominal", controller=controller,
                             variant="without lower task"))
    return todo, skipped


# --- report ------------------------------------------------------------------------------------------------------
def fmt(x, spec=".3g", unit=""):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{x:{spec}}{unit}"


def table(results: list[dict], skipped: list[str]) -> str:
    full = [r for r in results if r["variant"] == "full"]
    lines = []
    for scenario in SCENARIOS:
        rows = [r for r in full if r["scenario"] == scenario]
        if not rows:
            continue
        contact = scenario == "contact"
        head = ["condition", "controller", "latched, time [s]" if contact else "docked, time [s]"]
        head += (["final probe tip: axial, radial [mm]", "peak force [N]", "preload [N] (target 20)"] if contact
                 else ["final feature error", "final camera error [mm, °]"])
        head += ["min hull clearance [m]", "activations", "saturated"]
        lines += [f"**{scenario}** ({SCENARIOS[scenario]})", "", "| " + " | ".join(head) + " |",
                  "|" + "---|" * len(head)]
        for r in rows:
            if contact:
                when = fmt(r.get("latched")) + (f", {r['latch_time_s']:.1f}" if r.get("latched") else
                                                 f" ({r.get('insertion_failure') or r.get('reason')})")
            else:
                when = fmt(r.get("docked")) + (f", {r['docking_time_s']:.1f}" if r.get("docked") else "")
            if r.get("status") != "ok":
                when += f" (failed: {r.get('reason', '')[:60]})"
            cells = [r["condition"], LABEL[r["controller"]], when]
            if contact:
                tip = (f"{1e3 * r['final_probe_axial_m']:.1f}, {1e3 * r['final_probe_radial_m']:.1f}"
                       if r.get("latched") or r.get("insertion_start_s") == r.get("insertion_start_s") and
                       r.get("final_probe_axial_m") is not None else "—")
                cells += [tip, fmt(r.get("peak_contact_force_N"), ".1f"), fmt(r.get("preload_force_N"), ".1f")]
            else:
                cells += [fmt(r.get("final_feature_error"), ".1e"),
                          f"{fmt(1e3 * r['final_position_error_m'], '.2g')}, {fmt(r['final_attitude_error_deg'], '.2g')}"]
            clearance = fmt(r.get("min_clearance_unintended_m"), ".3f")
            if r.get("collision"):
                clearance += " (hull touched)"
            cells += [clearance, fmt(r.get("obstacle_activations"), "d"),
                      fmt(100 * r.get("saturated_fraction", math.nan), ".2f", " %")]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["**priority**: the top (camera) task's linear acceleration that the joint task's torque causes on the "
              "plant, RMS over the approach's states [mm/s²], beside the joint accelerations it causes [rad/s²]; "
              "and the camera's velocity error ‖J_cζ − ν_c‖ (RMS over the approach [mm/s]) of whole runs with the "
              "joint task and without it (its gains zero)", "",
              "| scenario | condition | controller | top task's acceleration from the lower task [mm/s²] | "
              "lower task's own [rad/s²] | camera velocity error with / without [mm/s] |",
              "|---|---|---|---:|---:|---|"]
    for r in full:
        if "leak_top_rms_m_s2" not in r:
            continue
        wo = [x for x in results if x["variant"] == "without lower task" and x["scenario"] == r["scenario"]
              and x["controller"] == r["controller"] and x["condition"] == r["condition"]]
        velocity = (f"{1e3 * r['camera_velocity_error_rms_m_s']:.2f} / "
                    f"{1e3 * wo[0]['camera_velocity_error_rms_m_s']:.2f}" if wo else "")
        lines.append(f"| {r['scenario']} | {r['condition']} | {LABEL[r['controller']]} | "
                     f"{1e3 * r['leak_top_rms_m_s2']:.3g} | {r['lower_own_rms_rad_s2']:.3g} | {velocity} |")
    lines.append("")
    if skipped:
        lines.append("Not run: " + "; ".join(skipped) + ".")
    return "\n".join(lines)


def figures(results: list[dict], images: Path) -> list[Path]:
    from uvms.viz.style import new_figure, style, style_axes

    written = []
    full = [r for r in results if r["variant"] == "full"]

    def series(r, name):
        return np.asarray(r["series"].get(name, []), dtype=float)

    with style():
        fig = new_figure(10.0, 5.2)
        axes = fig.subplots(2, len(CONDITIONS), sharex=True)
        for j, condition in enumerate(CONDITIONS):
            d_min = None
            for r in (r for r in full if r["scenario"] == "free" and r["condition"] == condition):
                t = series(r, "t_s")
                axes[0, j].semilogy(t, series(r, "feature_error_norm"), color=COLOR[r["controller"]],
                                    label=LABEL[r["controller"]])
                axes[1, j].plot(t, series(r, "obstacle_distance_m"), color=COLOR[r["controller"]])
                d_min = r.get("d_min_m")
            axes[0, j].axhline(1e-3, color="0.5", ls=":", lw=0.8)
            if d_min:
                axes[1, j].axhline(d_min, color="tab:red", ls="--", lw=0.8, label="d_min")
            axes[0, j].set_title(condition)
            axes[1, j].set_xlabel("t [s]")
            for ax in axes[:, j]:
                style_axes(ax)
        axes[0, 0].set_ylabel("feature error ‖p − p*‖")
        axes[1, 0].set_ylabel("base–obstacle distance [m]")
        axes[0, 0].legend(loc="lower left")
        axes[1, 0].legend(loc="upper right")
        written.append(images / "baselines_free.png")
        fig.savefig(written[-1], dpi=130)

        inserted = [c for c in CONDITIONS if any(r["scenario"] == "contact" and r["condition"] == c and
                                                 math.isfinite(r.get("insertion_start_s") or math.nan) for r in full)]
        if inserted:
            fig = new_figure(3.6 * len(inserted), 5.0)
            axes = fig.subplots(2, len(inserted), sharex="col", squeeze=False)
            for j, condition in enumerate(inserted):
                for r in (r for r in full if r["scenario"] == "contact" and r["condition"] == condition):
                    start = r.get("insertion_start_s")
                    if start is None or not math.isfinite(start):
                        continue
                    t = series(r, "t_s") - start
                    keep = t >= 5.0
                    force = series(r, "station_contact_force_N") + series(r, "receptacle_contact_force_N")
                    axes[0, j].plot(t[keep], force[keep], color=COLOR[r["controller"]], label=LABEL[r["controller"]])
                    axes[1, j].plot(t[keep], 1e3 * series(r, "probe_radial_m")[keep], color=COLOR[r["controller"]])
                axes[0, j].axhline(20.0, color="0.4", ls="--", lw=0.8, label="K_c δ = 20 N")
                axes[1, j].axhline(25.0, color="tab:red", ls=":", lw=0.8, label="latch play 25 mm")
                axes[0, j].set_title(condition)
                axes[1, j].set_xlabel("t − insertion start [s]")
                for ax in axes[:, j]:
                    style_axes(ax)
            axes[0, 0].set_ylabel("contact force, station + funnel [N]")
            axes[1, 0].set_ylabel("probe tip off the axis [mm]")
            axes[0, 0].legend(loc="upper right")
            axes[1, 0].legend(loc="upper right")
            written.append(images / "baselines_contact.png")
            fig.savefig(written[-1], dpi=130)

        fig = new_figure(10.0, 5.4)
        axes = fig.subplots(2, 3)
        for j, condition in enumerate(CONDITIONS):
            for r in (r for r in full if r["scenario"] == "free" and r["condition"] == condition):
                axes[0, j].semilogy(series(r, "leak_t_s"), np.maximum(series(r, "leak_m_s2"), 1e-16),
                                    color=COLOR[r["controller"]], label=LABEL[r["controller"]], lw=0.9)
            axes[0, j].set_title(condition)
            axes[0, j].set_ylim(1e-16, 1.0)
            style_axes(axes[0, j])
        axes[0, 0].set_ylabel("camera accel. from the joint task [m/s²]")
        axes[0, 0].legend(loc="center right")
        for j, controller in enumerate(CONTROLLERS):
            for r in results:
                if r["scenario"] != "free" or r["controller"] != controller or r["condition"] != "nominal":
                    continue
                with_lower = r["variant"] == "full"
                axes[1, j].semilogy(series(r, "camera_velocity_error_t_s"), series(r, "camera_velocity_error_m_s"),
                                    color=COLOR[controller], ls="-" if with_lower else "--", lw=0.9,
                                    label="with the joint task" if with_lower else "without it")
            axes[1, j].set_title(f"{LABEL[controller]} (nominal)")
            axes[1, j].set_xlabel("t [s]")
            style_axes(axes[1, j])
            axes[1, j].legend(loc="upper right")
        axes[1, 0].set_ylabel("camera velocity error [m/s]")
        written.append(images / "baselines_priority.png")
        fig.savefig(written[-1], dpi=130)
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("studies/baselines/results"))
    parser.add_argument("--images", type=Path, default=Path("docs/images"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    todo, skipped = jobs()
    for s in skipped:
        print(f"skipped: {s}")
    start = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(one_run, todo))
    else:
        results = [one_run(j) for j in todo]
    for r in results:
        print(f"{r['scenario']:8s} {r['condition']:16s} {r['controller']:10s} {r['variant']:18s} "
              f"{r.get('status')} {r['elapsed_s']:.1f} s")
    args.out.mkdir(parents=True, exist_ok=True)
    args.images.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(
        [{k: v for k, v in r.items() if k != "series"} for r in results], indent=1, default=float))
    text = table(results, skipped)
    (args.out / "table.md").write_text(text + "\n")
    print(text)
    for path in figures(results, args.images):
        print(f"wrote {path}")
    print(f"{len(results)} runs in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The closest-link switch of hull set tasks: smooth minimum against the exact one, in closed loop (not a test).

docking-safety.toml (four hull set tasks, robust policy) is run with the hull distance as the smooth minimum
(``obstacle.hull_softness_m`` = 0.02 m, the default) and as the exact minimum (0: the closest link's distance,
whose Jacobian jumps where the closest link changes). Reported per variant: the closest-link switches while a task
is active (counted from the logged states), activations and excluded-joint switches, the largest change of a
thruster or joint command from one period to the next while a task is active, saturation, the smallest hull
clearance, docking; and strict priority on the applied hierarchies of sampled periods (the largest change of a
higher level's acceleration under a unit force on a lower level, relative).

    /work/venv/bin/python bench/hull_switching.py [--quick]
"""

from __future__ import annotations

import argparse

import numpy as np

try:
    from _common import run_main
except ImportError:  # imported as bench.hull_switching
    from bench._common import run_main


def priority_residual(model, ctl, q, zeta, tau, rng) -> float:
    """max over levels j and levels i < j of ‖Δẍ_i‖ / (‖ẍ‖ + 1) under the force J̄_jᵀΛ_ju, ‖u‖ = 1."""
    from uvms import dynamics as dyn
    from uvms.control import decompose

    tasks = [lv.task for lv in ctl.levels]
    dec = decompose(dyn.mass_matrix(model, q), [t.jacobian(model, q) for t in tasks])
    o = dec.offsets

    def accelerations(t):
        zdd = dyn.forward_dynamics(model, q, zeta, t)
        return np.concatenate([k.jacobian(model, q) @ zdd + k.jdot_zeta(model, q, zeta) for k in tasks])

    base = accelerations(tau)
    worst = 0.0
    for j in range(1, len(tasks)):
        u = rng.normal(size=tasks[j].dim)
        u /= np.linalg.norm(u)
        change = accelerations(tau + dec.Jbar[o[j]:o[j + 1]].T @ (dec.Lambdas[j] @ u)) - base
        worst = max(worst, float(np.linalg.norm(change[:o[j]])) / (np.linalg.norm(base) + 1.0))
    return worst


def variant(softness: float, duration_s: float, samples: int) -> dict:
    from uvms.scenarios import build, load_scenario, packaged_path

    scenario = build(load_scenario(packaged_path("docking-safety.toml"),
                                   [f"obstacle.hull_softness_m={softness}", f"simulation.duration_s={duration_s}"]))
    ctl = scenario.controller
    recorded = []
    compute = ctl.compute

    def recording(t, q, zeta, references=None):
        out = compute(t, q, zeta, references)
        if out.active and not out.yielded:
            recorded.append((q.copy(), zeta.copy(), out.tau.copy(), ctl._active, ctl._plan))
        return out

    ctl.compute = recording
    run = scenario.simulation().run_for(duration_s, fast=False)  # the Python loop: every period is recorded
    s = scenario.summarize(run)
    traj = run.trajectory
    names = [t.name for t in scenario.set_task_list]
    active = np.column_stack([traj[f"{n}_task_active"] for n in names]) > 0
    cols = (["base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz"]
            + [f"theta_{i + 1}_rad" for i in range(scenario.plant.n_joints)])
    Q = np.column_stack([traj[c] for c in cols])
    u = np.column_stack([traj[c] for c in traj.group_columns("thrust") + traj.group_columns("joint_torque")])
    du = np.abs(np.diff(u, axis=0)).max(axis=1)  # du[k]: from period k to k + 1
    excluded = np.column_stack([traj["excluded_joint" + ("" if i == 0 else f"_{i + 1}")] for i in range(len(names))])
    steady = np.all(active[1:] == active[:-1], axis=1) & np.all(excluded[1:] == excluded[:-1], axis=1)
    either = active.any(axis=1)[1:] & active.any(axis=1)[:-1] & steady  # active, no mode or joint change
    switches, at_switch = 0, []
    for j, task in enumerate(scenario.set_task_list):
        exact = type(task)(name=task.name, vehicle_shapes=task.vehicle_shapes, body=task.body, softness_m=0.0)
        rows = np.flatnonzero(active[:, j])
        closest = [exact.closest_shape(scenario.control_model, Q[k]) for k in rows]
        for a, b, ka, kb in zip(closest, closest[1:], rows, rows[1:]):
            if a != b and kb == ka + 1:
                switches += 1
                if steady[ka]:
                    at_switch.append(du[ka])
    rng = np.random.default_rng(0)
    picks = recorded[::max(1, len(recorded) // samples)][:samples]
    residual = max((priority_residual(scenario.control_model, ctl.controller_for(a, p), q, z, tau, rng)
                    for q, z, tau, a, p in picks), default=float("nan"))
    return {"softness": softness, "closest-link switches while active": switches,
            "activations": s["obstacle_activations"], "excluded-joint switches": s["excluded_joint_switches"],
            "max |Δu| [N, N m] at a closest-link switch": max(at_switch, default=0.0),
            "median |Δu| while active (no switch of any kind)": float(np.median(du[either])) if either.any() else 0.0,
            "max |Δu| while active (no mode or joint change)": float(du[either].max()) if either.any() else 0.0,
            "saturated fraction": s["saturated_fraction"], "min hull clearance [m]": s["min_hull_clearance_m"],
            "docked": s["docked"], "priority residual (max, sampled)": residual, "periods checked": len(picks)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20 s and 5 sampled periods instead of 60 s and 20")
    args = parser.parse_args(argv)
    duration, samples = (20.0, 5) if args.quick else (60.0, 20)
    rows = [variant(s, duration, samples) for s in (0.02, 0.0)]
    print(f"# hull set tasks: smooth against exact minimum (docking-safety, {duration:g} s, robust policy)")
    print()
    print("| quantity | smooth (0.02 m) | exact (0) |")
    print("|---|---:|---:|")
    for key in rows[0]:
        if key == "softness":
            continue
        cells = [f"{r[key]:.3g}" if isinstance(r[key], float) else str(r[key]) for r in rows]
        print(f"| {key} | {cells[0]} | {cells[1]} |")
    return 0


if __name__ == "__main__":
    run_main(main)

"""Run the docking case study from Python: load the scenario, override a few keys, run, read the summary.

The same as ``uvms dock --set controller.activation='"robust"' --set simulation.duration_s=45 --out DIR``:
the overrides use the CLI's KEY=VALUE syntax (VALUE in TOML), and every key of the packaged scenario
(src/uvms/scenarios/data/docking.toml) can be changed. Bad keys or values raise a ConfigError naming the field.

The run folder holds config.resolved.toml (every value used), summary.json, trajectory.csv (one row per control
period, units in the column names), replay.html (open it in a browser, or run `uvms view DIR`) and the figures as
PNG. A run that fails (markers out of view, divergence, Ctrl-C) still writes its folder, with "status": "failed"
and the reason.

Run:  python examples/03_run_docking_from_code.py [--out DIR]   (default: a temporary folder, removed afterwards)
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from uvms.scenarios import load_scenario, run_docking
from uvms.sim.trajectory import Trajectory


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="run folder (default: a temporary folder)")
    args = parser.parse_args()

    config = load_scenario(overrides=[
        'controller.activation="robust"',  # look-ahead, hysteresis and dwell time instead of Algorithm 1 as printed
        "simulation.duration_s=45",  # docked after about 40 s
        "simulation.stop_when_docked=false",
    ])
    print(f"scenario {config.name!r}: {config.simulation.duration_s:g} s, activation {config.controller.activation!r}, "
          f"obstacle r = {config.obstacle.radius_m} m at {config.obstacle.center_m}")

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "docking-run"
        # the PNG figures and replay.html; pdf=True adds PDF copies, animation=True the (slow) animated GIF
        result = run_docking(config, out)
        s = result.summary

        print(f"status {s['status']} ({s['reason']}), docked: {s['docked']} at t = {s['docking_time_s']:.1f} s")
        print(f"final errors: features {s['final_feature_error']:.2e}, camera position "
              f"{s['final_position_error_m'] * 1000:.3f} mm, attitude {s['final_attitude_error_deg']:.4f} deg")
        print(f"obstacle: closest approach {s['min_obstacle_distance_m']:.3f} m (radius {s['obstacle_radius_m']} m, "
              f"d_min {s['d_min_m']:.3f} m), {s['obstacle_activations']} activation(s), "
              f"{s['excluded_joint_switches']} excluded-joint switch(es)")
        print(f"actuators: max thrust {s['max_thrust_N']:.1f} N, max joint torque {s['max_joint_torque_Nm']:.1f} N m, "
              f"saturated {100 * s['saturated_fraction']:.1f} % of the control steps")
        print(f"{s['sim_time_s']:g} s simulated in {s['wall_time_s']:.1f} s ({s['real_time_factor']:.1f}x real time)")

        # the log, read back from the folder: named columns, one row per control period
        traj = Trajectory.from_csv(out / "trajectory.csv")
        print(f"trajectory.csv: {len(traj)} rows x {len(traj.columns)} columns, e.g. "
              f"base x from {traj['base_x_m'][0]:.2f} m to {traj['base_x_m'][-1]:.2f} m")
        print(f"run folder {'(temporary) ' if not args.out else ''}{out}: "
              + ", ".join(sorted(p.name for p in out.iterdir())))


if __name__ == "__main__":
    main()

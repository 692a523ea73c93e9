"""The hull against the obstacle: what the paper's collision measure does not see, and what contact does.

The paper's collision measure (eq. 23, ``collision_base_origin`` in a summary) is the base origin inside the
obstacle sphere. A run's ``collision`` is the hull's: one capsule per link touching a body. This script runs
placements of the safety study's distribution (docs/results.md) (paper policy, seeded as ``uvms sweep --seed 1`` plans them)
twice: with ``contact.enabled = false``, where the hull passes through the obstacle and its clearance says how
deep; and with contact on (the default), where the obstacle pushes back (Hunt–Crossley, 5e4 N/m) and the summary
reports the peak contact force and the time in contact.

Run:  python examples/04_hull_clearance.py [--runs N]   (default 10; docs/results.md quotes --runs 40)
"""

from __future__ import annotations

import argparse

from uvms.batch.sweep import SweepSpec, plan_sweep
from uvms.scenarios import scenario_from_dict, simulate, summarize

VARY = ("obstacle.center_m[0]=uniform(-2.0,-0.5)", "obstacle.center_m[1]=uniform(-0.8,-0.2)",
        "obstacle.center_m[2]=uniform(0.0,0.4)", "obstacle.radius_m=uniform(0.2,0.4)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    args = parser.parse_args()
    spec = SweepSpec(runs=args.runs, seed=1, variations=VARY,
                     overrides=('controller.activation="paper"', "simulation.stop_when_docked=true"))
    base_hits, hull_hits, touched, deepest, peak = 0, 0, 0, 0.0, 0.0
    for task in plan_sweep(spec).tasks:
        free = summarize(simulate(scenario_from_dict(task.base, [*task.overrides, "contact.enabled=false"])))
        config = scenario_from_dict(task.base, list(task.overrides))
        hard = summarize(simulate(config))
        clearance = free["bodies"]["obstacle"]["min_hull_clearance_m"]
        obstacle = hard["bodies"]["obstacle"]
        base_hits += free["collision_base_origin"]
        hull_hits += clearance < 0.0
        touched += obstacle["contact_time_s"] > 0.0
        deepest = max(deepest, -clearance)
        peak = max(peak, obstacle["max_contact_force_N"])
        print(f"run {task.index:2d}: radius {config.obstacle.radius_m:.2f} m, hull clearance {clearance:+.3f} m "
              f"without contact; with contact {obstacle['max_contact_force_N']:5.1f} N for "
              f"{obstacle['contact_time_s']:.2f} s, docked: {hard['docked']}")
    print(f"{args.runs} runs: the base origin entered the obstacle in {base_hits} (the paper's measure), "
          f"the hull in {hull_hits}, at most {deepest:.3f} m deep")
    print(f"with contact on, the hull touched the obstacle in {touched} runs, at most {peak:.1f} N")


if __name__ == "__main__":
    main()

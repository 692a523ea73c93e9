"""The hull against the obstacle: what the paper's collision measure does not see.

The docking scenario's ``collision`` is the paper's (eq. 23): the base origin inside the obstacle sphere. This
script runs placements of the README's safety-study distribution (paper policy, seeded as ``uvms sweep --seed 1``
plans them) and measures, at every logged control period, the signed distance of the whole hull — one capsule per
link (``uvms.model.shapes.default_hull``) — to the sphere (``uvms.geometry.DistanceQuery``). A negative distance
is the hull inside the obstacle.

Run:  python examples/04_hull_clearance.py [--runs N]   (default 10; the README quotes --runs 40)
"""

from __future__ import annotations

import argparse

import numpy as np

from uvms.batch.sweep import SweepSpec, plan_sweep
from uvms.geometry import DistanceQuery
from uvms.model.shapes import PlacedShape, Sphere, default_hull
from uvms.scenarios import scenario_from_dict, simulate, summarize

VARY = ("obstacle.center_m[0]=uniform(-2.0,-0.5)", "obstacle.center_m[1]=uniform(-0.8,-0.2)",
        "obstacle.center_m[2]=uniform(0.0,0.4)", "obstacle.radius_m=uniform(0.2,0.4)")
STATE = ("base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz")


def hull_clearance_m(run, config) -> float:
    """The smallest signed distance of the hull to the obstacle over the logged periods [m] (< 0: inside)."""
    plant = run.scenario.plant
    obstacle = PlacedShape("obstacle", Sphere(config.obstacle.radius_m), None, np.eye(3), config.obstacle.center_m)
    query = DistanceQuery(plant, default_hull(plant), [obstacle])
    log = run.trajectory.array()
    columns = list(run.trajectory.columns)
    index = [columns.index(c) for c in STATE] + [columns.index(f"theta_{i + 1}_rad") for i in range(plant.n_joints)]
    return min(float(np.min(query(np.ascontiguousarray(row[index])).distance_m)) for row in log)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    args = parser.parse_args()
    spec = SweepSpec(runs=args.runs, seed=1, variations=VARY,
                     overrides=('controller.activation="paper"', "simulation.stop_when_docked=true"))
    base_hits, hull_hits, deepest = 0, 0, 0.0
    for task in plan_sweep(spec).tasks:
        config = scenario_from_dict(task.base, list(task.overrides))
        run = simulate(config)
        base_hits += bool(summarize(run)["collision"])
        clearance = hull_clearance_m(run, config)
        hull_hits += clearance < 0.0
        deepest = max(deepest, -clearance)
        print(f"run {task.index:2d}: radius {config.obstacle.radius_m:.2f} m, hull clearance {clearance:+.3f} m")
    print(f"{args.runs} runs: the base origin entered the obstacle in {base_hits} (the paper's measure), "
          f"the hull in {hull_hits}, at most {deepest:.3f} m deep")


if __name__ == "__main__":
    main()

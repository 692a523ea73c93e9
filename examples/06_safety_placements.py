"""Obstacle centres anywhere in the volume the whole vehicle sweeps: the placements of the safety study
(docs/results.md).

The obstacle-free run of the docking scenario gives the hull's capsules every 0.1 s; centres are drawn uniformly
in the swept volume, clear of the hull at the start and in the docked pose by 0.6 m (a 0.4 m sphere and 0.2 m:
an obstacle the vehicle starts next to gives no guarantee, one in the docked pose nothing to avoid it for). With
``--out FILE`` they are written as ``values = [...]`` for ``uvms sweep --vary 'obstacle.center_m=@FILE'``.

Run:  python examples/06_safety_placements.py [--count N] [--seed S] [--out FILE]   (docs/results.md: 5000, seed 1)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uvms import load_vehicle
from uvms.scenarios import load_scenario, simulate
from uvms.scenarios.placements import hull_sweep, placements_toml, swept_placements


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    run = simulate(load_scenario(overrides=["obstacle.enabled=false"]))
    sweep = hull_sweep(load_vehicle("aiauv"), run.trajectory, every=10)
    centres, rejected = swept_placements(sweep, args.count, seed=args.seed)
    lo, hi = centres.min(axis=0), centres.max(axis=0)
    print(f"the hull swept {len(sweep.times_s)} sampled poses over {sweep.times_s[-1]:.1f} s of the obstacle-free run")
    print(f"{args.count} centres from {rejected['draws']} draws in the box (rejected: {rejected['not swept']} not "
          f"swept, {rejected['near the start']} near the start, {rejected['near the end']} near the docked pose)")
    print(f"they span x {lo[0]:+.2f} … {hi[0]:+.2f} m, y {lo[1]:+.2f} … {hi[1]:+.2f} m, z {lo[2]:+.2f} … {hi[2]:+.2f} m")
    if args.out is not None:
        args.out.write_text(placements_toml(centres, f"{args.count} obstacle centres in the swept volume, seed "
                                                     f"{args.seed} (examples/06_safety_placements.py)"))
        print(f"written to {args.out}")


if __name__ == "__main__":
    main()

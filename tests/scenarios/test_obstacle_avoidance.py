"""Closed-loop safety of the set-based obstacle task in the docking scenario (the paper's Sections V-C, VI).

The obstacle-free docking run gives the path of the base. Obstacles are put ON that path: a point drawn uniformly
along the first 60 % of its arc length, offset by a random vector shorter than half the radius (so without
avoidance the base would pass through the sphere), radius uniform in [0.2, 0.4] m. d_min is left to
``estimate_d_min``. Safety: the base never enters the sphere, ``min_obstacle_distance_m`` (the minimum over every
plant step) ≥ radius.

Placements are drawn from a fixed seed. A draw is discarded (and the reason logged) when the base would start
inside the safe zone (σ(0) < d_min: no guarantee applies there). A run that ends early because the docking task
failed (a marker left the image: VisibilityError) or its hierarchy became singular still counts: its clearance up
to the end is checked like any other. Any other failure fails the test with its reason.

The whole body (issue 14): hull set tasks (``obstacle.distance = "hull"``, the settings of docking-safety.toml),
obstacles anywhere in the volume the hull sweeps in the obstacle-free run (:mod:`uvms.scenarios.placements`),
and no hull penetration (``collision`` false, ``min_hull_clearance_m`` ≥ 0) in 20 seeded placements (3 in the
default run).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvms.scenarios.docking import d_min_estimate as estimate_d_min
from uvms.scenarios.config import load_scenario
from uvms.scenarios.run import run_docking

DURATION_S = 25.0  # the encounter happens well before (the first 60 % of the path is covered by t ≈ 14 s)
SEED = 20240611
PATH_FRACTION = 0.6
RADIUS_RANGE_M = (0.2, 0.4)
N_ROBUST = 20  # valid placements for the robust policy (slow test)
N_PAPER = 5  # the paper policy on the first valid ones (slow test)
N_FAST = 3  # robust placements of the fast variant
MAX_DRAWS = 200
ENDED_EARLY = ("VisibilityError", "SingularityError")  # the docking task failed: the run counts up to its end
HULL = ['obstacle.distance="hull"', 'obstacle.d_min_method="energy"', "obstacle.d_min_fixed_point=true",
        "obstacle.d_min_joint_spread_deg=90", "obstacle.d_min_attitude_deg=25", "controller.swap_relative=0.9",
        "controller.obstacle_stiffness=200", "controller.obstacle_damping=400"]
HULL_DURATION_S = 30.0  # the vehicle has passed every placement of the swept volume by then (x > −1.4 m by t ≈ 16 s)
N_HULL = 20  # whole-vehicle placements, hull tasks, robust (slow test)
N_HULL_FAST = 3

_RESULTS: dict = {}  # (policy, placement index) → summary; shared by the fast and the slow tests


def _overrides(center=None, radius=None, policy=None, enabled=True):
    items = [f"simulation.duration_s={DURATION_S}"]
    if not enabled:
        return items + ["obstacle.enabled=false"]
    items += [f"obstacle.center_m=[{center[0]!r}, {center[1]!r}, {center[2]!r}]", f"obstacle.radius_m={radius!r}",
              f'controller.activation="{policy}"']
    return items


@pytest.fixture(scope="module")
def base_path() -> np.ndarray:
    result = run_docking(load_scenario(overrides=_overrides(enabled=False)), None)
    assert result.summary["status"] == "ok", result.summary["reason"]
    traj = result.run.trajectory
    path = np.column_stack([traj["base_x_m"], traj["base_y_m"], traj["base_z_m"]])
    assert len(path) == round(DURATION_S * 100) and np.linalg.norm(path[-1] - path[0]) > 2.0
    return path


@pytest.fixture(scope="module")
def d_min_offset() -> float:
    """d_min − radius of the estimate: the radius only shifts d_min (checked in tests/analysis), so the draws can
    be screened for a start inside the safe zone without rerunning the estimate."""
    config = load_scenario(overrides=_overrides(enabled=False))
    return estimate_d_min(config).d_min_m - config.obstacle.radius_m


def placements(path: np.ndarray, d_min_offset: float, log: list):
    """Yield (index, center, radius) on the path; draws whose start is inside the safe zone are logged and skipped."""
    rng = np.random.default_rng(SEED)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    for index in range(MAX_DRAWS):
        s = rng.uniform(0.0, PATH_FRACTION) * arc[-1]
        i = int(np.searchsorted(arc, s))
        radius = float(rng.uniform(*RADIUS_RANGE_M))
        direction = rng.normal(size=3)
        offset = direction / np.linalg.norm(direction) * rng.uniform(0.0, 0.5 * radius)
        center = [float(x) for x in path[i] + offset]
        start_distance = float(np.linalg.norm(path[0] - center))
        d_min = radius + d_min_offset
        if start_distance < d_min:
            log.append(f"draw {index}: discarded, the base starts inside the safe zone "
                       f"(σ(0) = {start_distance:.3f} m < d_min = {d_min:.3f} m)")
            continue
        yield index, center, radius


def run_placement(policy: str, index: int, center, radius: float) -> dict:
    key = (policy, index)
    if key not in _RESULTS:
        _RESULTS[key] = run_docking(load_scenario(overrides=_overrides(center, radius, policy)), None).summary
    return _RESULTS[key]


def safety_runs(policy: str, n_valid: int, path, d_min_offset, only=None):
    """Run ``policy`` on placements until ``n_valid`` valid runs (or on the placements ``only``).
    Returns (valid records, log, errors)."""
    log, errors, valid = [], [], []
    source = only if only is not None else placements(path, d_min_offset, log)
    for index, center, radius in source:
        summary = run_placement(policy, index, center, radius)
        on_path = float(np.linalg.norm(path - np.asarray(center), axis=1).min())
        record = {"index": index, "center": center, "radius": radius, "on_path": on_path, "summary": summary}
        if summary["status"] != "ok":
            if summary["reason"].startswith(ENDED_EARLY):
                log.append(f"draw {index}: ended early at t = {summary['sim_time_s']:.2f} s, counted up to there "
                           f"({summary['reason'].split(':')[0]})")
            else:
                errors.append(f"draw {index} (center {np.round(center, 3)}, r = {radius:.3f}): {summary['reason']}")
                continue
        valid.append(record)
        if len(valid) == n_valid:
            break
    return valid, log, errors


def describe(records, log) -> str:
    lines = [f"{'draw':>4} {'radius':>7} {'d_min':>6} {'min σ':>7} {'margin':>7} {'activations':>11}"]
    for r in records:
        s = r["summary"]
        lines.append(f"{r['index']:>4} {r['radius']:7.3f} {s['d_min_m']:6.3f} {s['min_obstacle_distance_m']:7.3f} "
                     f"{s['min_obstacle_distance_m'] - r['radius']:+7.3f} {s['obstacle_activations']:>11}")
    return "\n".join(lines + log)


def check_safety(policy, records, log, errors, n_expected, d_min_offset):
    report = describe(records, log)
    print(f"\n{policy}:\n{report}")
    assert not errors, f"{policy}: runs failed for another reason:\n" + "\n".join(errors) + "\n" + report
    assert len(records) == n_expected, f"{policy}: only {len(records)} valid runs of {n_expected}\n{report}"
    unsafe = []
    for r in records:
        s = r["summary"]
        assert r["on_path"] < 0.5 * r["radius"], "the obstacle must sit on the obstacle-free path"
        assert s["d_min_m"] == pytest.approx(r["radius"] + d_min_offset, rel=1e-12), "d_min not from estimate_d_min"
        assert s["obstacle_radius_m"] == r["radius"]
        assert s["obstacle_activations"] >= 1, f"draw {r['index']}: the obstacle task never activated\n{report}"
        assert math.isfinite(s["min_obstacle_distance_m"])
        if s["min_obstacle_distance_m"] < r["radius"] or s["collision"]:
            unsafe.append(f"draw {r['index']}: min σ = {s['min_obstacle_distance_m']:.4f} m < radius "
                          f"{r['radius']:.4f} m (center {np.round(r['center'], 3)})")
    assert not unsafe, f"{policy}: the base entered the obstacle:\n" + "\n".join(unsafe) + "\n" + report


def test_obstacle_avoidance_fast(base_path, d_min_offset):
    """Three placements on the path, robust policy: the base never enters the sphere."""
    records, log, errors = safety_runs("robust", N_FAST, base_path, d_min_offset)
    check_safety("robust", records, log, errors, N_FAST, d_min_offset)


@pytest.mark.slow
def test_obstacle_avoidance_robust_many_placements(base_path, d_min_offset):
    records, log, errors = safety_runs("robust", N_ROBUST, base_path, d_min_offset)
    check_safety("robust", records, log, errors, N_ROBUST, d_min_offset)
    assert len({r["index"] for r in records}) == N_ROBUST
    radii = [r["radius"] for r in records]
    assert max(radii) - min(radii) > 0.1, "the draws should span the radius range"


@pytest.mark.slow
def test_obstacle_avoidance_paper_policy_subset(base_path, d_min_offset):
    """The paper's Algorithm 1 (chattering, but safe) on the first valid robust placements."""
    robust, _, errors = safety_runs("robust", N_PAPER, base_path, d_min_offset)
    assert not errors, errors
    subset = [(r["index"], r["center"], r["radius"]) for r in robust]
    records, log, errors = safety_runs("paper", N_PAPER, base_path, d_min_offset, only=subset)
    check_safety("paper", records, log, errors, N_PAPER, d_min_offset)


# --- the whole body: hull tasks, placements in the swept volume -----------------------------------------------
_HULL_RESULTS: dict = {}


@pytest.fixture(scope="module")
def swept_centres():
    """2 N_HULL centres in the volume the hull sweeps in the obstacle-free run (clear of its start and end)."""
    from uvms import load_vehicle
    from uvms.scenarios.placements import hull_sweep, swept_placements

    run = run_docking(load_scenario(overrides=["obstacle.enabled=false"]), None).run
    centres, _ = swept_placements(hull_sweep(load_vehicle("aiauv"), run.trajectory, every=10), 2 * N_HULL, seed=SEED)
    return centres


def hull_runs(centres, n_valid):
    """Robust hull runs on the swept placements until ``n_valid`` counted ones; (records, log, errors)."""
    rng = np.random.default_rng(SEED + 1)
    records, log, errors = [], [], []
    for index, centre in enumerate(centres):
        radius = float(rng.uniform(*RADIUS_RANGE_M))
        if index not in _HULL_RESULTS:
            config = load_scenario(overrides=[*HULL, f"simulation.duration_s={HULL_DURATION_S}",
                                              'controller.activation="robust"',
                                              "obstacle.center_m=[{!r}, {!r}, {!r}]".format(*map(float, centre)),
                                              f"obstacle.radius_m={radius!r}"])
            _HULL_RESULTS[index] = run_docking(config, None).summary
        s = _HULL_RESULTS[index]
        if s["status"] != "ok":
            if not s["reason"].startswith(ENDED_EARLY):
                errors.append(f"draw {index}: {s['reason']}")
                continue
            log.append(f"draw {index}: ended early at t = {s['sim_time_s']:.2f} s, counted up to there")
        records.append({"index": index, "center": centre, "radius": radius, "summary": s})
        if len(records) == n_valid:
            break
    return records, log, errors


def check_hull_safety(records, log, errors, n_expected):
    lines = [f"{'draw':>4} {'radius':>7} {'d_min':>6} {'hull clearance':>14} {'activations':>11} {'docked':>6}"]
    for r in records:
        s = r["summary"]
        lines.append(f"{r['index']:>4} {r['radius']:7.3f} {s['d_min_m']:6.3f} {s['min_hull_clearance_m']:14.4f} "
                     f"{s['obstacle_activations']:>11} {str(s['docked']):>6}")
    report = "\n".join(lines + log)
    print("\nhull, robust:\n" + report)
    assert not errors, "runs failed for another reason:\n" + "\n".join(errors) + "\n" + report
    assert len(records) == n_expected, report
    assert sum(r["summary"]["obstacle_activations"] > 0 for r in records) >= 0.5 * n_expected, (
        "most placements in the swept volume should need the set task\n" + report)
    unsafe = [r for r in records if r["summary"]["collision"] or not r["summary"]["min_hull_clearance_m"] >= 0.0]
    assert not unsafe, "the hull penetrated a body:\n" + report


def test_hull_tasks_keep_the_whole_vehicle_out_fast(swept_centres):
    """Three placements in the swept volume, hull tasks, robust policy: the hull never penetrates."""
    check_hull_safety(*hull_runs(swept_centres, N_HULL_FAST), N_HULL_FAST)


@pytest.mark.slow
def test_hull_tasks_keep_the_whole_vehicle_out_many_placements(swept_centres):
    records, log, errors = hull_runs(swept_centres, N_HULL)
    check_hull_safety(records, log, errors, N_HULL)  # (30 s runs: docking is the study's, docs/results.md)

"""Monte Carlo sweeps (``uvms.batch``): planning, --vary validation, Dask execution, failed rows, resume, summary.

The sweeps here run on a real Dask ``LocalCluster`` (worker processes), kept cheap with 2 s runs at dt = 0.01 s:
cluster start-up dominates. One 8-run sweep on 2 workers (module fixture) serves most assertions; the 1-worker
sweep runs once, to compare with it. The resume tests that need a few runs done again use an in-process cluster
(``inproc``: threads of this process, which has the kernels loaded), which starts in a fraction of a second.
Faults of a cluster (lost workers and schedulers, two sweeps on one scheduler, Ctrl-C) are in ``test_faults.py``.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uvms.batch import RunTask, SweepSpec, execute_run, parse_variation, plan_sweep, run_sweep
from uvms.batch.sweep import SUMMARY_FIELDS
from uvms.cli import main
from uvms.errors import ConfigError
from uvms.scenarios.config import default_scenario_path, load_scenario, scenario_from_dict

FAST = ("simulation.duration_s=2", "simulation.dt_s=0.01")
TIMING = ("wall_time_s", "setup_time_s", "real_time_factor")  # differ from run to run

REST = [0] * 14
# a base surge/yaw velocity that takes the markers out of the image at t ≈ 0.34 s (VisibilityError)
LEAVES_IMAGE = [0, 0, 0, 0, 0, 1.0] + [0] * 8
VARY = (
    "obstacle.radius_m=uniform(0.2,0.4)",
    "obstacle.center_m[1]=uniform(-0.8,-0.3)",
    f"initial.velocity=[{REST}, {LEAVES_IMAGE}]",
)
# seed 3 picks LEAVES_IMAGE for runs 1, 2 and 4 of 8 (checked in test_sweep_fixture_has_both_outcomes)
SPEC = SweepSpec(runs=8, variations=VARY, overrides=FAST, seed=3)


def plan_tasks(spec: SweepSpec) -> list[RunTask]:
    """The runs of a sweep's plan."""
    return list(plan_sweep(spec).tasks)


def _leaves_image(row: dict) -> bool:
    return json.loads(row["initial.velocity"])[5] == 1.0


def _read_csv(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames), list(reader)


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


@pytest.fixture(scope="module")
def inproc():
    """The address of an in-process Dask cluster (one worker thread): a real scheduler, no process start-up.
    Everything it serves (scheduler, worker, HTTP) listens on 127.0.0.1 only."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster:
        yield cluster.scheduler_address


@pytest.fixture
def no_cluster(monkeypatch):
    """Forbid a Dask cluster: a sweep that has nothing left to run must not start one."""
    import uvms.batch.cluster

    def no_dask(*args, **kwargs):
        raise AssertionError("a finished sweep started a cluster")

    monkeypatch.setattr(uvms.batch.cluster, "dask_client", no_dask)


@pytest.fixture(scope="module")
def sweep2(tmp_path_factory):
    """SPEC on a LocalCluster with 2 workers, with figures."""
    out = tmp_path_factory.mktemp("sweep2")
    result = run_sweep(SPEC, out, workers=2, progress=False)
    return result


# --------------------------------------------------------------------------------------------- planning


def test_plan_depends_only_on_sweep_seed_and_index():
    short = plan_tasks(SweepSpec(runs=8, variations=VARY, overrides=FAST, seed=11))
    long = plan_tasks(SweepSpec(runs=16, variations=VARY, overrides=FAST, seed=11))
    assert [t.index for t in long] == list(range(16))
    for a, b in zip(short, long[:8], strict=True):
        assert (a.index, a.seed, a.overrides, a.varied) == (b.index, b.seed, b.overrides, b.varied)
    # the plan is a pure function of the spec
    again = plan_tasks(SweepSpec(runs=8, variations=VARY, overrides=FAST, seed=11))
    assert [(t.seed, t.varied) for t in again] == [(t.seed, t.varied) for t in short]
    # every run gets its own seed, and its simulation uses it
    seeds = [t.seed for t in long]
    assert len(set(seeds)) == len(seeds)
    for t in long:
        assert t.overrides[-1] == f"simulation.seed={t.seed}"
        assert scenario_from_dict(t.base, list(t.overrides)).simulation.seed == t.seed
    # the runs differ in their varied values
    assert len({t.varied["obstacle.radius_m"] for t in long}) == 16


def test_plan_differs_between_sweep_seeds():
    a = plan_tasks(SweepSpec(runs=8, variations=VARY, overrides=FAST, seed=1))
    b = plan_tasks(SweepSpec(runs=8, variations=VARY, overrides=FAST, seed=2))
    assert not {t.seed for t in a} & {t.seed for t in b}
    for ta, tb in zip(a, b, strict=True):
        assert ta.varied["obstacle.radius_m"] != tb.varied["obstacle.radius_m"]
        assert ta.varied["obstacle.center_m[1]"] != tb.varied["obstacle.center_m[1]"]


@pytest.mark.parametrize("dist, lo, hi", [("uniform(0.2,0.4)", 0.2, 0.4), ("uniform( -0.8 , -0.3 )", -0.8, -0.3),
                                          ("loguniform(0.05, 2.0)", 0.05, 2.0)])
def test_continuous_samples_lie_in_their_bounds(dist, lo, hi):
    key = "obstacle.radius_m" if lo > 0 else "obstacle.center_m[1]"
    tasks = plan_tasks(SweepSpec(runs=300, variations=(f"{key}={dist}",), overrides=FAST, seed=5))
    x = np.array([t.varied[key] for t in tasks])
    assert np.all((x >= lo) & (x <= hi)), (x.min(), x.max())
    # spread over the interval, not a constant or a corner
    assert x.min() < lo + 0.1 * (hi - lo) and x.max() > hi - 0.1 * (hi - lo)
    assert len(set(x.tolist())) == x.size
    # and the sampled value reaches the scenario
    for t in tasks[:5]:
        config = scenario_from_dict(t.base, list(t.overrides))
        value = config.obstacle.radius_m if key == "obstacle.radius_m" else config.obstacle.center_m[1]
        assert value == t.varied[key]


def test_list_choices_pick_from_the_list():
    tasks = plan_tasks(SweepSpec(runs=60, variations=("obstacle.radius_m=[0.2, 0.3, 0.45]",
                                                       'controller.activation=["paper", "robust"]'),
                                 overrides=FAST, seed=7))
    radii = [t.varied["obstacle.radius_m"] for t in tasks]
    policies = [t.varied["controller.activation"] for t in tasks]
    assert set(radii) == {0.2, 0.3, 0.45}
    assert set(policies) == {"paper", "robust"}
    for t in tasks[:6]:
        config = scenario_from_dict(t.base, list(t.overrides))
        assert config.obstacle.radius_m == t.varied["obstacle.radius_m"]
        assert config.controller.activation == t.varied["controller.activation"]


def test_grid_variations_make_their_cartesian_product_by_run_index():
    """grid(LIST): every point of the product once per len(product) runs, the last grid varying fastest; a
    random variation beside them keeps drawing from each run's own generator."""
    currents = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]
    spec = SweepSpec(runs=12, variations=(f"vehicle.current_m_s=grid({currents})",
                                          "controller.disturbance_observer=grid([false, true])",
                                          "obstacle.radius_m=uniform(0.2, 0.4)"), overrides=FAST, seed=3)
    tasks = plan_tasks(spec)
    points = [(t.varied["vehicle.current_m_s"], t.varied["controller.disturbance_observer"]) for t in tasks]
    expected = [(tuple(c), o) for c in currents for o in (False, True)]
    assert points == expected + expected
    config = scenario_from_dict(tasks[3].base, list(tasks[3].overrides))
    assert config.vehicle.current_m_s == (0.1, 0.0, 0.0) and config.controller.disturbance_observer is True
    radii = [t.varied["obstacle.radius_m"] for t in tasks]
    assert len(set(radii)) == 12 and radii == [t.varied["obstacle.radius_m"] for t in plan_tasks(spec)]
    with pytest.raises(ConfigError, match="grid takes a non-empty list"):
        parse_variation("obstacle.radius_m=grid([])")


def test_vector_list_choice_sets_the_whole_vector():
    choices = [[-1.2, -0.5, 0.2], [-1.0, -0.6, 0.3]]
    tasks = plan_tasks(SweepSpec(runs=30, variations=(f"obstacle.center_m={choices}",), overrides=FAST, seed=2))
    picked = {scenario_from_dict(t.base, list(t.overrides)).obstacle.center_m for t in tasks}
    assert picked == {tuple(c) for c in choices}


def test_indexed_key_changes_only_that_component():
    base = load_scenario(None, list(FAST))
    tasks = plan_tasks(SweepSpec(runs=10, variations=("obstacle.center_m[1]=uniform(-0.8,-0.3)",),
                                 overrides=FAST, seed=4))
    for t in tasks:
        config = scenario_from_dict(t.base, list(t.overrides))
        c = config.obstacle.center_m
        assert c[0] == base.obstacle.center_m[0] and c[2] == base.obstacle.center_m[2]
        assert c[1] == t.varied["obstacle.center_m[1]"] != base.obstacle.center_m[1]
        assert -0.8 <= c[1] <= -0.3
        assert config.obstacle.radius_m == base.obstacle.radius_m
        assert config.initial == base.initial


def test_indexed_key_starts_from_the_overridden_vector():
    over = FAST + ("obstacle.center_m=[-1.0, -0.6, 0.3]",)
    tasks = plan_tasks(SweepSpec(runs=5, variations=("obstacle.center_m[1]=uniform(-0.8,-0.7)",), overrides=over))
    for t in tasks:
        c = scenario_from_dict(t.base, list(t.overrides)).obstacle.center_m
        assert (c[0], c[2]) == (-1.0, 0.3) and c[1] == t.varied["obstacle.center_m[1]"]


def test_two_indices_of_one_key_combine():
    base = load_scenario(None, list(FAST))
    tasks = plan_tasks(SweepSpec(runs=10, variations=("obstacle.center_m[0]=uniform(-1.5,-1.3)",
                                                       "obstacle.center_m[2]=[0.1, 0.4]"), overrides=FAST, seed=9))
    for t in tasks:
        assert sum(o.startswith("obstacle.center_m=") for o in t.overrides) == 1
        c = scenario_from_dict(t.base, list(t.overrides)).obstacle.center_m
        assert c[0] == t.varied["obstacle.center_m[0]"] and -1.5 <= c[0] <= -1.3
        assert c[2] == t.varied["obstacle.center_m[2]"] and c[2] in (0.1, 0.4)
        assert c[1] == base.obstacle.center_m[1]


# --------------------------------------------------------------------------------------------- bad --vary

BAD_VARY = [
    # (item, field of the ConfigError, words of its message)
    ("obstacle.radius_m", "--vary", "'obstacle.radius_m' is not KEY=DIST"),
    ("obstacle.radius_m=gauss(0.2,0.4)", "--vary obstacle.radius_m", "unknown distribution 'gauss(0.2,0.4)'"),
    ("obstacle.radius_m=uniform(2,1)", "--vary obstacle.radius_m", "needs a < b"),
    ("obstacle.radius_m=uniform(0.2,0.2)", "--vary obstacle.radius_m", "needs a < b"),
    ("obstacle.radius_m=uniform(a,b)", "--vary obstacle.radius_m", "the arguments must be numbers"),
    ("obstacle.radius_m=loguniform(0,1)", "--vary obstacle.radius_m", "needs a > 0"),
    ("obstacle.radius_m=normal(0.3,-1)", "--vary obstacle.radius_m", "standard deviation"),
    ("obstacle.radius_m=[]", "--vary obstacle.radius_m", "unknown distribution"),
    ("obstacle..radius_m=uniform(0,1)", "--vary", "bad key"),
    ("obstacle.colour=uniform(0,1)", "obstacle.colour", "unknown key"),
    ("obstacle.colour[1]=uniform(0,1)", "--vary obstacle.colour[1]", "unknown scenario key"),
    ("obstacle.radius_m[0]=uniform(0.2,0.4)", "--vary obstacle.radius_m[0]", "not a vector"),
    ("obstacle.center_m[3]=uniform(0,1)", "--vary obstacle.center_m[3]", "index 3 is out of range"),
    ("initial.joint_angles_deg[8]=uniform(0,1)", "--vary initial.joint_angles_deg[8]", "index 8 is out of range"),
    ("obstacle.radius_m=uniform(-1,-0.5)", "obstacle.radius_m", "a number > 0"),  # sampled value fails the schema
]


@pytest.mark.parametrize("item, field, words", BAD_VARY, ids=[b[0] for b in BAD_VARY])
def test_bad_vary_is_a_config_error_naming_the_item(item, field, words):
    with pytest.raises(ConfigError) as err:
        plan_sweep(SweepSpec(runs=3, variations=("obstacle.center_m[0]=uniform(-1.3,-1.1)", item), overrides=FAST))
    assert err.value.field == field
    assert words in str(err.value)


@pytest.mark.parametrize("item, field, words", BAD_VARY, ids=[b[0] for b in BAD_VARY])
def test_bad_vary_through_the_cli(item, field, words, tmp_path, capsys):
    out = tmp_path / "sweep"
    argv = ["sweep", "--runs", "3", "--out", str(out), "--workers", "1", "--vary", item]
    for o in FAST:
        argv += ["--set", o]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("uvms sweep: configuration error: ")
    assert f"{field}: " in captured.err and words in captured.err
    assert not list(out.glob("rows/*.json"))  # nothing ran


def test_bad_set_in_a_sweep_is_a_config_error(tmp_path, capsys):
    argv = ["sweep", "--runs", "2", "--out", str(tmp_path / "s"), "--set", "simulation.duration_s=-1"]
    assert main(argv) == 2
    assert "simulation.duration_s" in capsys.readouterr().err


def test_parse_variation_fields():
    v = parse_variation("obstacle.center_m[1] = uniform(-0.8, -0.3)")
    assert (v.key, v.index, v.kind, v.a, v.b, v.column) == ("obstacle.center_m", 1, "uniform", -0.8, -0.3,
                                                           "obstacle.center_m[1]")
    v = parse_variation("initial.velocity=[[0, 1], [2, 3]]")
    assert (v.key, v.index, v.kind, v.choices) == ("initial.velocity", None, "choice", ((0, 1), (2, 3)))


@pytest.mark.parametrize("dist", ["uniform(0.1,inf)", "loguniform(0.1,1e400)"])
def test_infinite_bound_is_a_config_error(dist):
    with pytest.raises(ConfigError) as err:
        plan_sweep(SweepSpec(runs=2, variations=(f"obstacle.radius_m={dist}",), overrides=FAST))
    assert "obstacle.radius_m" in err.value.field


# --------------------------------------------------------------------------------------------- failed runs


@pytest.mark.parametrize("override, words", [
    ("initial.joint_angles_deg=[1.0, 2.0]", "initial.joint_angles_deg"),  # only build_docking checks the length
    ("obstacle.radius_m=-1", "obstacle.radius_m"),
    ("obstacle.colour=1", "obstacle.colour"),
    ("not-an-override", "--set"),
])
def test_execute_run_turns_an_exception_into_a_failed_row(override, words):
    base = plan_tasks(SweepSpec(runs=1, overrides=FAST))[0]
    task = RunTask(index=7, seed=123, base=base.base, overrides=base.overrides + (override,),
                   varied={"obstacle.radius_m": 0.25, "initial.velocity": (0, 1.0)})
    row = execute_run(task)  # must not raise
    assert row["index"] == 7 and row["seed"] == 123
    assert row["obstacle.radius_m"] == 0.25 and json.loads(row["initial.velocity"]) == [0, 1.0]
    assert row["status"] == "failed"
    assert row["reason"].startswith("ConfigError: ") and words in row["reason"]
    assert set(SUMMARY_FIELDS) <= set(row)
    assert all(row[k] is None for k in SUMMARY_FIELDS if k not in ("status", "reason", "wall_time_s"))
    assert row["wall_time_s"] >= 0.0
    json.dumps(row, allow_nan=False)  # writable as a row file


def test_execute_run_of_a_good_task_is_ok():
    task = plan_tasks(SweepSpec(runs=1, overrides=("simulation.duration_s=0.2", "simulation.dt_s=0.01")))[0]
    row = execute_run(task)
    assert row["status"] == "ok", row["reason"]
    assert row["sim_time_s"] == pytest.approx(0.2)
    json.dumps(row, allow_nan=False)


def test_sweep_fixture_has_both_outcomes():
    tasks = plan_tasks(SPEC)
    assert [i for i, t in enumerate(tasks) if t.varied["initial.velocity"][5] == 1.0] == [1, 2, 4]


def test_a_run_that_fails_is_a_failed_row(sweep2):
    rows = sorted(sweep2.rows, key=lambda r: r["index"])
    assert [r["index"] for r in rows] == list(range(8))
    failed = [r for r in rows if _leaves_image(r)]
    assert [r["index"] for r in failed] == [1, 2, 4]
    for r in failed:
        assert r["status"] == "failed"
        assert r["reason"].startswith("VisibilityError: ") and "left the image" in r["reason"], r["reason"]
        assert r["sim_time_s"] == pytest.approx(0.34, abs=0.05)
    for r in rows:
        if not _leaves_image(r):
            assert r["status"] == "ok", r["reason"]
            assert r["sim_time_s"] == pytest.approx(2.0)
    s = json.loads((sweep2.out_dir / "summary.json").read_text())
    assert (s["runs"], s["completed"], s["failed"]) == (8, 5, 3)
    assert s["failure_reasons"] == {"VisibilityError": 3}
    # the row files and runs.csv hold the failed rows too
    for r in rows:
        assert json.loads((sweep2.out_dir / "rows" / f"{r['index']:06d}.json").read_text()) == r
    _, csv_rows = _read_csv(sweep2.out_dir / "runs.csv")
    assert [c["status"] for c in csv_rows] == [r["status"] for r in rows]
    assert [c["reason"] for c in csv_rows] == [r["reason"] for r in rows]


def test_a_run_that_fails_at_setup_is_a_failed_row_in_a_sweep(tmp_path):
    """A ConfigError raised in the worker (a joint vector of the wrong length) is a failed row; no cluster needed
    to plan it, and the plan accepts it (only build_docking checks the length)."""
    spec = SweepSpec(runs=6, variations=("initial.joint_angles_deg=[[45, 0, 45, 0, 45, 0, 45, 0], [1, 2]]",),
                     overrides=FAST, seed=0)
    tasks = plan_tasks(spec)
    bad = [t for t in tasks if len(t.varied["initial.joint_angles_deg"]) == 2]
    assert bad, "the seed must pick the bad vector at least once"
    row = execute_run(bad[0])
    assert row["status"] == "failed" and "initial.joint_angles_deg" in row["reason"]


# --------------------------------------------------------------------------------------------- Dask execution


def test_runs_csv_does_not_depend_on_the_number_of_workers(sweep2, tmp_path):
    one = run_sweep(SPEC, tmp_path / "one", workers=1, progress=False, figures=False)
    cols2, rows2 = _read_csv(sweep2.out_dir / "runs.csv")
    cols1, rows1 = _read_csv(one.out_dir / "runs.csv")
    assert cols1 == cols2
    assert cols2[:5] == ["index", "seed", "obstacle.radius_m", "obstacle.center_m[1]", "initial.velocity"]
    assert set(TIMING) <= set(cols2) and set(SUMMARY_FIELDS) <= set(cols2)
    assert len(rows1) == len(rows2) == 8
    assert [r["index"] for r in rows2] == [str(i) for i in range(8)]
    assert _without_timing(rows1) == _without_timing(rows2)
    # the results are real numbers, not empty cells, and the runs differ
    assert all(r["final_feature_error"] and r["min_obstacle_distance_m"] for r in rows2)
    assert len({r["min_obstacle_distance_m"] for r in rows2}) == 8
    assert one.summary["failed"] == 3 and one.resumed == 0


def test_row_files_and_runs_csv(sweep2):
    out = sweep2.out_dir
    assert sorted(p.name for p in (out / "rows").iterdir()) == [f"{i:06d}.json" for i in range(8)]
    assert sweep2.resumed == 0
    plan = plan_tasks(SPEC)
    _, csv_rows = _read_csv(out / "runs.csv")
    for task, row, c in zip(plan, sorted(sweep2.rows, key=lambda r: r["index"]), csv_rows, strict=True):
        assert (row["index"], row["seed"]) == (task.index, task.seed)
        assert row["obstacle.radius_m"] == task.varied["obstacle.radius_m"]
        assert row["obstacle.center_m[1]"] == task.varied["obstacle.center_m[1]"]
        assert (int(c["index"]), int(c["seed"])) == (task.index, task.seed)
        assert float(c["obstacle.radius_m"]) == task.varied["obstacle.radius_m"]  # written with all digits
        assert float(c["obstacle_radius_m"]) == task.varied["obstacle.radius_m"]  # the run used it
    plan = json.loads((out / "sweep.json").read_text())
    assert plan["seed"] == SPEC.seed and plan["sweep_id"] == plan_sweep(SPEC).sweep_id
    assert plan["scenario"]["simulation"]["duration_s"] == 2.0  # the resolved content, not a path


# --------------------------------------------------------------------------------------------- resume


def test_interrupted_sweep_resumes_without_redoing_finished_runs(sweep2, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(sweep2.out_dir, out)
    rows_dir = out / "rows"
    old = 1_000_000_000  # an old modification time: a rewritten file cannot keep it
    for p in rows_dir.iterdir():
        os.utime(p, ns=(old * 10**9, old * 10**9))
    kept = {p.name: p.read_bytes() for p in rows_dir.iterdir()}
    lost = ["000002.json", "000005.json"]  # one failed run, one ok run
    for name in lost:
        (rows_dir / name).unlink()
        del kept[name]
    (out / "runs.csv").unlink()
    (out / "summary.json").unlink()

    result = run_sweep(SPEC, out, workers=2, progress=False, figures=False)

    assert result.resumed == 6
    assert sorted(p.name for p in rows_dir.iterdir()) == [f"{i:06d}.json" for i in range(8)]
    for name, content in kept.items():
        p = rows_dir / name
        assert p.stat().st_mtime_ns == old * 10**9, f"{name} was rewritten"
        assert p.read_bytes() == content
    for name in lost:
        assert (rows_dir / name).stat().st_mtime_ns > old * 10**9
    # the recomputed rows are new runs (their own timing) with the same results
    first = {r["index"]: r for r in sweep2.rows}
    for r in result.rows:
        if r["index"] in (2, 5):
            assert r["wall_time_s"] != first[r["index"]]["wall_time_s"]
    cols_a, rows_a = _read_csv(sweep2.out_dir / "runs.csv")
    cols_b, rows_b = _read_csv(out / "runs.csv")
    assert cols_a == cols_b and _without_timing(rows_a) == _without_timing(rows_b)
    # the kept rows keep even their timing
    assert [r for r in rows_a if r["index"] not in ("2", "5")] == [r for r in rows_b if r["index"] not in ("2", "5")]
    s = json.loads((out / "summary.json").read_text())
    assert (s["runs"], s["completed"], s["failed"]) == (8, 5, 3)


def test_a_finished_sweep_reruns_nothing(sweep2, tmp_path, no_cluster):
    out = tmp_path / "again"
    shutil.copytree(sweep2.out_dir, out)
    result = run_sweep(SPEC, out, workers=2, progress=False, figures=False)
    assert result.resumed == 8 and result.complete
    assert (out / "runs.csv").read_bytes() == (sweep2.out_dir / "runs.csv").read_bytes()


@pytest.mark.parametrize("change, words", [
    ({"seed": 4}, "--seed is 3 there, 4 here"),
    ({"runs": 9}, "--runs is 8 there, 9 here"),
    ({"variations": VARY[:2]}, "--vary is "),
    ({"overrides": FAST + ("obstacle.enabled=false",)}, "obstacle.enabled is true there, false here"),
], ids=["seed", "runs", "variations", "overrides"])
def test_a_different_sweep_into_the_same_folder_is_refused(sweep2, tmp_path, change, words):
    out = tmp_path / "other"
    shutil.copytree(sweep2.out_dir, out)
    before = {p.name: p.read_bytes() for p in (out / "rows").iterdir()}
    fields = {"runs": SPEC.runs, "variations": SPEC.variations, "overrides": SPEC.overrides, "seed": SPEC.seed}
    other = SweepSpec(**{**fields, **change})
    with pytest.raises(ConfigError) as err:
        run_sweep(other, out, workers=1, progress=False)
    assert err.value.field == "--out"
    assert "different sweep" in str(err.value) and str(out) in str(err.value)
    assert words in str(err.value)
    assert {p.name: p.read_bytes() for p in (out / "rows").iterdir()} == before
    assert (out / "runs.csv").read_bytes() == (sweep2.out_dir / "runs.csv").read_bytes()


# --------------------------------------------------------------------------------------------- summary


def test_summary_json(sweep2):
    out = sweep2.out_dir
    s = json.loads((out / "summary.json").read_text())
    rows = sweep2.rows
    assert s == json.loads(json.dumps(sweep2.summary))
    assert s["runs"] == 8 and s["undone"] == 0 and s["seed"] == SPEC.seed
    assert s["variations"] == list(VARY) and s["overrides"] == list(FAST)
    assert s["completed"] == sum(r["status"] == "ok" for r in rows) == 5
    assert s["failed"] == sum(r["status"] == "failed" for r in rows) == 3
    assert s["docked"] == sum(r["docked"] is True for r in rows)
    assert s["docking_success_rate"] == s["docked"] / 8
    assert s["collisions"] == sum(r["collision"] is True for r in rows)

    dist = np.array([r["min_obstacle_distance_m"] for r in rows], dtype=float)
    assert np.all(np.isfinite(dist))
    q = s["min_obstacle_distance_m"]
    assert set(q) == {"min", "q05", "median", "q95", "max"}
    for name, p in (("min", 0.0), ("q05", 0.05), ("median", 0.5), ("q95", 0.95), ("max", 1.0)):
        assert q[name] == pytest.approx(float(np.quantile(dist, p)), rel=1e-12)
    assert q["min"] <= q["q05"] <= q["median"] <= q["q95"] <= q["max"] and q["min"] < q["max"]

    sat = np.array([r["saturated_fraction"] for r in rows], dtype=float)
    assert s["saturated_fraction"]["mean"] == pytest.approx(sat.mean(), rel=1e-12)
    assert s["saturated_fraction"]["max"] == pytest.approx(sat.max(), rel=1e-12)
    assert s["saturated_fraction"]["runs_with_saturation"] == int((sat > 0).sum())
    assert 0.0 <= s["saturated_fraction"]["mean"] <= s["saturated_fraction"]["max"] <= 1.0
    assert s["wall_time_s_total"] == pytest.approx(sum(r["wall_time_s"] for r in rows))


def test_histograms(sweep2):
    out = sweep2.out_dir
    assert "figures_error" not in sweep2.summary, sweep2.summary.get("figures_error")
    assert sorted(Path(p).name for p in sweep2.summary["figures"]) == ["histograms.pdf", "histograms.png"]
    png = (out / "histograms.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000
    assert (out / "histograms.pdf").read_bytes()[:5] == b"%PDF-"


# --------------------------------------------------------------------------------------------- identity


def _keys(plan) -> list[str]:
    return [plan.key(t) for t in plan.tasks]


def test_dask_keys_are_unique_to_the_sweep():
    """Keys were ``uvms-run-N`` for every sweep: two sweeps on one scheduler swapped results. They now derive
    from the sweep's identity (test_faults.py runs two sweeps at once on one scheduler)."""
    plan = plan_sweep(SPEC)
    assert len(set(_keys(plan))) == SPEC.runs
    assert _keys(plan_sweep(SPEC)) == _keys(plan)  # a pure function of the content
    for change in ({"seed": 4}, {"overrides": FAST + ("obstacle.radius_m=0.35",)}, {"variations": VARY[:2]}):
        assert not set(_keys(plan_sweep(replace(SPEC, **change)))) & set(_keys(plan)), change
    # the default scenario named by its path is the same sweep as the default scenario
    assert _keys(plan_sweep(replace(SPEC, config_path=str(default_scenario_path())))) == _keys(plan)


CONFIG = 'name = "docking"\n\n[simulation]\nduration_s = 2.0\ndt_s = 0.01\n'
# the same content spelled differently: keys reordered, an int for a float, a default written out, comments
CONFIG_SPELLED_OTHERWISE = ('# the same scenario\nname = "docking"\n[obstacle]\nradius_m = 0.3  # the default\n'
                            '[simulation]\ndt_s = 0.01\nduration_s = 2\n')


@pytest.fixture(scope="module")
def config_sweep(tmp_path_factory, inproc):
    """A 2-run sweep of a config file given by a relative path (``cfg.toml`` in the folder ``root``)."""
    root = tmp_path_factory.mktemp("config")
    (root / "cfg.toml").write_text(CONFIG)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        spec = SweepSpec(runs=2, variations=VARY[:1], config_path="cfg.toml", seed=1)
        result = run_sweep(spec, "out", scheduler=inproc, progress=False, figures=False)
    finally:
        os.chdir(cwd)
    assert result.complete and len(result.rows) == 2
    return root, spec


def test_the_same_config_by_another_path_or_spelling_resumes(config_sweep, tmp_path, no_cluster):
    """Passing the same file by an absolute path was refused as "a different sweep"."""
    root, spec = config_sweep
    out = tmp_path / "out"
    shutil.copytree(root / "out", out)
    result = run_sweep(replace(spec, config_path=str(root / "cfg.toml")), out, progress=False, figures=False)
    assert result.resumed == 2
    other = tmp_path / "other.toml"
    other.write_text(CONFIG_SPELLED_OTHERWISE)
    assert run_sweep(replace(spec, config_path=str(other)), out, progress=False, figures=False).resumed == 2


def test_a_resume_after_editing_the_config_is_refused(config_sweep, tmp_path):
    """Editing the --config file between resumes mixed rows of the two configs (50 s and 20 s runs in one table)."""
    root, spec = config_sweep
    out = tmp_path / "out"
    shutil.copytree(root / "out", out)
    edited = tmp_path / "cfg.toml"
    edited.write_text(CONFIG.replace("duration_s = 2.0", "duration_s = 1.0"))
    (out / "rows" / "000001.json").unlink()  # a run left to do: the refusal must come before it runs
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(ConfigError) as err:
        run_sweep(replace(spec, config_path=str(edited)), out, progress=False, figures=False)
    assert err.value.field == "--out" and "different sweep" in str(err.value)
    assert "simulation.duration_s is 2.0 there, 1.0 here" in str(err.value)
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_a_folder_from_an_older_uvms_or_without_sweep_json_is_refused(sweep2, tmp_path):
    """An old sweep.json names a config path, not its content; rows without a sweep.json cannot be checked."""
    out = tmp_path / "old"
    shutil.copytree(sweep2.out_dir, out)
    old = {"runs": 8, "variations": list(VARY), "overrides": list(FAST), "config_path": None, "seed": 3}
    (out / "sweep.json").write_text(json.dumps(old))
    with pytest.raises(ConfigError, match="older uvms"):
        run_sweep(SPEC, out, workers=1, progress=False)
    (out / "sweep.json").unlink()
    with pytest.raises(ConfigError, match="sweep.json is missing"):
        run_sweep(SPEC, out, workers=1, progress=False)


# --------------------------------------------------------------------------------------------- row files


def test_unreadable_and_stray_row_files_are_reported_and_rerun(sweep2, tmp_path, inproc):
    """A truncated or stray file in rows/ made every later resume fail with a traceback. Now a row that cannot be
    read is said so and done again; a stray file is said so and left alone; the rows end as the undisturbed
    sweep's."""
    out = tmp_path / "resumed"
    shutil.copytree(sweep2.out_dir, out)
    rows = out / "rows"
    good = (rows / "000003.json").read_text()
    (rows / "000003.json").write_text(good[: len(good) // 2])  # truncated
    (rows / "000005.json").write_text(json.dumps({"index": 5, "seed": 1}))  # not this run's row
    (rows / "notes.txt").write_text("my notes")
    (rows / "foo.json").write_text("{}")
    (rows / ".000006.json.0123abcd.tmp").write_text("{")  # a write that a crash cut off: skipped
    messages = []
    result = run_sweep(SPEC, out, scheduler=inproc, progress=False, figures=False, notify=messages.append)
    assert result.complete and result.resumed == 6 and result.reread == [3, 5]
    said = "\n".join(messages)
    assert f"{rows / '000003.json'} cannot be read (not valid JSON" in said
    assert f"{rows / '000005.json'} cannot be read (it holds index 5, seed 1, not run 5's)" in said
    assert "run 3 will be done again" in said and "run 5 will be done again" in said
    assert f"ignoring {rows / 'foo.json'}" in said and f"ignoring {rows / 'notes.txt'}" in said
    assert len(messages) == 4
    assert (rows / "notes.txt").read_text() == "my notes"
    assert _without_timing(_read_csv(out / "runs.csv")[1]) == _without_timing(_read_csv(sweep2.out_dir /
                                                                                         "runs.csv")[1])
    # the rows that were done again are whole, and nothing else was left beside them
    for name in ("000003.json", "000005.json"):
        assert json.loads((rows / name).read_text())["index"] == int(name[:6])
    assert not [p for p in rows.iterdir() if p.name.startswith(".") and "000006" not in p.name]


# --------------------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("override, field", [
    ('vehicle.name="nope"', "vehicle.name"),
    ("controller.obstacle_damping=0.001", "obstacle.d_min_m"),  # eq. 25's bound is unbounded
], ids=["unknown-vehicle", "unbounded-d_min"])
def test_a_scenario_that_no_run_could_build_is_a_config_error(override, field, tmp_path, capsys):
    """Such a sweep ran every run, each a failed row, and exited 0. The scenario is now built once, when the sweep
    is planned: one line, exit 2, nothing written."""
    out = tmp_path / "sweep"
    argv = ["sweep", "--runs", "3", "--out", str(out), "--workers", "1", "--set", override]
    for o in FAST:
        argv += ["--set", o]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"uvms sweep: configuration error: {field}: ") and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize("options, field, words", [
    (["--workers", "-1"], "--workers", "got -1"),
    (["--workers", "0"], "--workers", "got 0"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--workers", "local cluster only"),
    (["--connect-timeout-s", "0"], "--connect-timeout-s", "got 0.0"),
    (["--worker-timeout-s", "-1"], "--worker-timeout-s", "got -1.0"),
    (["--worker-timeout-s", "nan"], "--worker-timeout-s", "got nan"),
    (["--seed", "-1"], "--seed", "got -1"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_bad_cluster_options_are_config_errors(options, field, words, tmp_path, capsys):
    """``--workers -1`` and ``0`` hung silently. Now one line naming the option and what is allowed, exit 2."""
    out = tmp_path / "sweep"
    assert main(["sweep", "--runs", "2", "--out", str(out), *options]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"uvms sweep: configuration error: {field}: ") and words in err and "allowed: " in err
    assert not out.exists()


def test_a_sweep_runs_any_scenario_kind(tmp_path):
    """A station-keeping sweep: its rows keep that kind's summary fields, and its summary counts the held runs."""
    from uvms.batch.sweep import summary_fields
    from uvms.scenarios import StationKeepingScenario, packaged_path

    spec = SweepSpec(runs=2, config_path=str(packaged_path("station-keeping.toml")), seed=3,
                     overrides=("simulation.duration_s=1.0", "holding.after_s=0.5"),
                     variations=("vehicle.current_m_s[1]=uniform(-0.1,0.1)",))
    result = run_sweep(spec, tmp_path / "hold", workers=1, progress=False, figures=False)
    assert summary_fields({"kind": "station_keeping"}) == StationKeepingScenario.summary_fields
    for row in result.rows:
        assert row["status"] == "ok" and row["held"] is True and "docked" not in row
    assert result.summary["held"] == 2 and "docked" not in result.summary

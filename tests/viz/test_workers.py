"""uvms.viz.workers: figures drawn by forked workers are the figures drawn here, byte for byte; a worker that dies
costs only time (its figures are drawn here); closing ends every worker; where nothing can be forked, there are
no workers and the caller draws."""

from __future__ import annotations

import os
import signal
import sys

import pytest

from uvms.scenarios import load_scenario, simulate
from uvms.viz.export import figure_files
from uvms.viz.workers import FigureWorkers

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers are forked on Linux only")
NAMES = ("fig3_feature_error", "fig6_actuators", "trajectory_3d")


@pytest.fixture(scope="module")
def run():
    return simulate(load_scenario(overrides=["simulation.duration_s=3"]))


def _drawn(plan) -> dict[str, dict[str, bytes]]:
    return {name: dict(render()) for name, render in plan.items()}


def test_workers_draw_the_same_files(run):
    here = _drawn(figure_files(run, names=NAMES, formats=("png", "pdf")))
    with FigureWorkers.start(2) as workers:
        plan = workers.plan(run, names=NAMES, formats=("png", "pdf"))
        assert list(plan) == list(NAMES)
        there = _drawn(plan)
    assert there.keys() == here.keys()
    for name in NAMES:
        assert sorted(there[name]) == [f"{name}.pdf", f"{name}.png"]
        assert there[name][f"{name}.png"] == here[name][f"{name}.png"], f"{name}.png differs"


def test_a_dead_worker_costs_only_time(run):
    workers = FigureWorkers.start(2)
    try:
        os.killpg(workers._pid, signal.SIGKILL)  # every worker: the first one and the one it forked
        os.waitpid(workers._pid, 0)
        workers._pid = None
        files = _drawn(workers.plan(run, names=("fig7_joint_angles",)))
        assert list(files["fig7_joint_angles"]) == ["fig7_joint_angles.png"]
    finally:
        workers.close()


def test_an_error_in_a_worker_is_reported_as_the_figures_error(run):
    with FigureWorkers.start(1) as workers:
        render = workers.plan(run, names=("no_such_figure",))["no_such_figure"]
        with pytest.raises(RuntimeError, match="unknown figures"):
            render()


def test_close_ends_every_worker(run):
    workers = FigureWorkers.start(2)
    pid = workers._pid
    workers.plan(run, names=("fig4_image_features",))["fig4_image_features"]()
    workers.close()
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # reaped
    with pytest.raises(ProcessLookupError):
        os.killpg(pid, 0)  # the group is gone: the forked worker too


def test_no_workers_where_nothing_is_forked(monkeypatch):
    assert FigureWorkers.start(0) is None
    monkeypatch.setattr(sys, "platform", "darwin")
    assert FigureWorkers.start(2) is None

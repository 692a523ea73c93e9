"""Interrupts during a run (issue #12, item 15): Ctrl-C and SIGTERM act within tens of milliseconds whatever the
plant step, end the run at a period boundary with its log in step, and never surface as a ``SystemError``.

The cause of that ``SystemError`` (see :mod:`uvms.interrupts`): a signal that comes while a numba kernel runs is
handled at the first Python bytecode after it, which is numba's callback that boxes the returned arrays; an
exception raised there is lost by numba and reported by CPython as a ``SystemError``. The command-level tests,
with real processes, are in ``tests/scenarios/test_run_folders.py``.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from uvms import load_vehicle
from uvms.dynamics.integrator import rk4_rollout_path_kernel
from uvms.interrupts import hold_interrupts, interrupt_of, safe_point, terminate_as_interrupt
from uvms.scenarios import build, load_scenario, packaged_path
from uvms.sim.plant import CHUNK_SUBSTEPS, Plant


class SignalLater:
    """Send ``signum`` to this process after ``delay_s`` (from a thread, as a terminal or ``kill`` would);
    ``sent_at`` is the monotonic time it was sent."""

    def __init__(self, signum: int, delay_s: float):
        self.sent_at = None
        self.signum = signum
        self._timer = threading.Timer(delay_s, self._send)

    def _send(self):
        self.sent_at = time.monotonic()
        os.kill(os.getpid(), self.signum)

    def __enter__(self):
        self._timer.start()
        return self

    def __exit__(self, *exc_info):
        self._timer.cancel()
        self._timer.join()


def test_interrupt_of_finds_the_keyboardinterrupt_behind_the_systemerrors():
    interrupt = KeyboardInterrupt("SIGTERM")
    inner = SystemError("<function _numba_unpickle> returned a result with an exception set")
    inner.__cause__ = interrupt
    outer = SystemError("CPUDispatcher(<function rk4_rollout_path_kernel>) returned a result with an exception set")
    outer.__cause__ = inner
    assert interrupt_of(outer) is interrupt and interrupt_of(interrupt) is interrupt
    assert interrupt_of(SystemError("a genuine one")) is None
    assert interrupt_of(ValueError("x")) is None


def test_a_long_plant_step_is_interrupted_between_slices_of_substeps():
    """One control period of 400 000 RK4 substeps (seconds of work): SIGINT held meanwhile comes out of the plant
    step as a KeyboardInterrupt within a slice of CHUNK_SUBSTEPS, never as a SystemError from the kernel."""
    plant_model = load_vehicle("aiauv")
    plant = Plant(plant_model, dt_s=1e-7, substeps=400_000)
    q, zeta = plant_model.neutral_configuration(), np.zeros(plant_model.nv)
    short = Plant(plant_model, dt_s=1e-7, substeps=2 * CHUNK_SUBSTEPS + 7)  # sliced and whole give one result
    assert not short.compiled  # (more substeps than a compiled call takes: the period runs in Python, sliced)
    q_sliced, zeta_sliced = short.period(q, zeta, np.ones(plant_model.nv), 0.0)
    body, _, ints, vc = plant_model.arrays
    whole = rk4_rollout_path_kernel(body, ints, vc, q, zeta, np.ones(plant_model.nv), 1e-7, 2 * CHUNK_SUBSTEPS + 7)
    for a, b in zip((q_sliced, zeta_sliced), whole[:2], strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(KeyboardInterrupt), hold_interrupts(at_safe_points=True), SignalLater(signal.SIGINT, 0.3) as later:
        plant.period(q, zeta, np.zeros(plant_model.nv), 0.0)
    assert later.sent_at is not None and time.monotonic() - later.sent_at < 0.5


def test_outside_a_hold_a_safe_point_does_nothing_and_a_plain_hold_waits_for_its_end():
    safe_point()
    done = []
    with pytest.raises(KeyboardInterrupt), hold_interrupts(), SignalLater(signal.SIGINT, 0.0):
        time.sleep(0.1)
        safe_point()  # not a hold with safe points: the signal waits for the end of the block
        done.append("the block ran to its end")
    assert done == ["the block ran to its end"]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupt_ends_a_python_loop_run_at_a_period_boundary(signum):
    """The reference (Python) loop with 1000 substeps a period, which spends its time in the RK4 kernel: the
    interrupt ends the run within a slice of substeps, as "failed", with as many rows as periods."""
    config = load_scenario(packaged_path("station-keeping.toml"),
                           ["simulation.duration_s=100", "simulation.dt_s=1e-5"])
    sim = build(config).simulation()
    sim.run_for(0.02, fast=False)  # the setup (kernels loaded) before the clock starts
    with terminate_as_interrupt() as signals, SignalLater(signum, 0.8) as later:
        run = sim.run_for(100.0, fast=False)
        ended_at = time.monotonic()
    assert signals.received == [signum.name]
    assert run.status == "failed" and run.reason.startswith(f"interrupted by {signum.name} at t = "), run.reason
    assert ended_at - later.sent_at < 0.5
    assert 2 < len(run.trajectory) == run.control_steps == sim.k
    assert run.t_end_s == pytest.approx(sim.k * sim.period_s)
    assert run.trajectory.last()[0] == pytest.approx((sim.k - 1) * sim.period_s)


def test_a_period_of_more_substeps_than_a_compiled_call_runs_in_python():
    """5000 substeps a period (dt_s = 2 µs) exceed CHUNK_SUBSTEPS: those periods run on the Python path, whose
    plant step is interruptible between slices. (The plant is set here rather than by the config, whose bounds on
    the substeps are not this test's subject.)"""
    sim = build(load_scenario(packaged_path("station-keeping.toml"))).simulation()
    sim.plant.dt_s, sim.plant.substeps = 2e-6, 5000
    sim.reset()
    assert sim.plant.substeps > CHUNK_SUBSTEPS and not sim.fast_path_ready()  # (its plant step is Python's)
    advanced = []
    advance = sim.advance
    sim.advance = lambda n: advanced.append(n) or advance(n)
    run = sim.run_for(0.05)
    assert run.status == "ok" and len(run.trajectory) == 5 and advanced == []

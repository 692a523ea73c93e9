"""The figures of a run drawn in worker processes, while the main process writes the run's results.

Drawn one after another, the figures of a docking run take about as long as the run itself (matplotlib's text
and layout, not the pixels), and matplotlib takes a third of a second to import. :meth:`FigureWorkers.start`
forks the workers before the run starts: the first imports matplotlib and draws a small figure while the
simulation runs on the other core, then forks the others from itself, and they wait. When the run is done,
:meth:`FigureWorkers.plan` sends each worker the log, the figure context and its share of the figures, and returns
the plan of
:func:`uvms.viz.export.figure_files` ({name: render}), whose ``render()`` waits for that figure's files. The main
process meanwhile writes ``trajectory.csv`` and the replay page. The files are written by the main process, as
before (:func:`uvms.sim.runfolder.write_run`): a worker only returns bytes.

Workers ignore Ctrl-C and SIGTERM's handler (the main process handles them and ends the workers), and end by
themselves when the main process goes away (their end of the pipe sees EOF). A worker that dies costs nothing but
time: its figures are drawn in the main process. Where processes cannot be forked (not Linux, or a daemonic
process) :meth:`FigureWorkers.start` returns None and the caller draws the figures itself.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping
from functools import partial
from typing import Self

import numpy as np

from uvms.viz.context import FigureContext, Log, resolve

Render = Callable[[], Mapping[str, bytes]]


class FigureWorkers:
    """Worker processes that draw figures (:meth:`start`); :meth:`close` them, or use them as a context
    manager."""

    def __init__(self, pid: int, connections: list):
        self._pid = pid  # the first worker: it forked the others, in its own process group
        self._connections = connections

    @classmethod
    def start(cls, n_workers: int = 2) -> FigureWorkers | None:
        """Fork ``n_workers`` workers that wait for figures to draw, None where processes cannot be forked here.

        The first worker warms up once (matplotlib, a first figure) and then forks the others from itself, so they
        start warm at the cost of one warm-up. The workers form a process group of their own: Ctrl-C at the
        terminal reaches only the main process, which ends them."""
        if n_workers < 1 or not sys.platform.startswith("linux"):
            return None
        pipes = [multiprocessing.Pipe(duplex=True) for _ in range(n_workers)]
        try:
            pid = os.fork()
        except OSError:
            for here, there in pipes:
                here.close()
                there.close()
            return None
        if pid == 0:  # the first worker
            status = 1
            try:
                os.setpgid(0, 0)
                _first_worker(pipes)
                status = 0
            finally:
                os._exit(status)
        try:
            os.setpgid(pid, pid)  # (also here: whichever of the two runs first)
        except OSError:  # it has set it already
            pass
        for _, there in pipes:
            there.close()
        return cls(pid, [here for here, _ in pipes])

    def plan(self, run, ctx: FigureContext | None = None, *, names: tuple[str, ...], animation: bool = False,
             formats: tuple[str, ...] = ("png",), dpi: float = 120.0, fps: float = 12.0,
             max_frames: int = 150) -> dict[str, Render]:
        """Send the figures ``names`` (of :data:`uvms.viz.export.FIGURES`) of ``run`` (a Run, or a Trajectory with
        ``ctx``) and, with ``animation``, the GIF to the workers, round robin; return {name: render} as
        :func:`~uvms.viz.export.figure_files` does (``render()`` waits for the files of that figure). Nothing
        here imports matplotlib (but the GIF's name: ``animation`` does)."""
        log, ctx = resolve(run, ctx)
        wanted = list(dict.fromkeys(names))
        if animation and len(log) > 0:
            from uvms.viz.export import ANIMATION_NAME

            wanted.append(ANIMATION_NAME)
        options = {"formats": tuple(formats), "dpi": dpi, "fps": fps, "max_frames": max_frames}
        assigned = {name: i % len(self._connections) for i, name in enumerate(wanted)}
        data = np.ascontiguousarray(log.data, dtype=float)
        for i, connection in enumerate(self._connections):
            share = [name for name, w in assigned.items() if w == i]
            if not share:
                continue
            try:
                connection.send({"names": share, "columns": log.columns, "shape": data.shape,
                                 "n_logged": log.n_logged, "ctx": ctx, "options": options})
                connection.send_bytes(memoryview(data).cast("B"))
            except OSError:  # a worker that died: its figures are drawn here (see render)
                pass
        received: dict[str, tuple] = {}

        def render(name: str) -> Mapping[str, bytes]:
            connection = self._connections[assigned[name]]
            try:
                while name not in received:
                    got, files, error = connection.recv()
                    received[got] = (files, error)
            except (EOFError, OSError):  # the worker is gone: draw it here
                return _local_plan(log, ctx, name, options)()
            files, error = received.pop(name)
            if error is not None:
                raise RuntimeError(error)
            return files

        return {name: partial(render, name) for name in wanted}

    def close(self, timeout_s: float = 1.0) -> None:
        """End the workers: they end by themselves once their pipes close (at once when idle); any still drawing
        after ``timeout_s`` (a figure no longer wanted after an interrupt) are killed."""
        for connection in self._connections:
            connection.close()
        self._connections = []
        if self._pid is None:
            return
        pid, self._pid = self._pid, None
        deadline = time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline:
                if os.waitpid(pid, os.WNOHANG)[0]:
                    return
                time.sleep(0.005)
            os.killpg(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ChildProcessError, ProcessLookupError):  # reaped, or gone, already
            pass

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _local_plan(log: Log, ctx: FigureContext, name: str, options: dict) -> Render:
    from uvms.viz.export import ANIMATION_NAME, figure_files

    if name == ANIMATION_NAME:
        return figure_files(log, ctx=ctx, animation=True, names=(), **options)[ANIMATION_NAME]
    return figure_files(log, ctx=ctx, animation=False, names=(name,), **options)[name]


# --- in the workers --------------------------------------------------------------------------------------------
def _first_worker(pipes: list) -> None:
    """Warm up, fork the other workers, serve the first pipe, then reap the others."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for here, _ in pipes:  # the main process's ends: once it has gone, recv sees EOF
        here.close()
    _warm()
    others = []
    for i in range(1, len(pipes)):
        pid = os.fork()
        if pid == 0:
            status = 1
            try:
                for j, (_, there) in enumerate(pipes):
                    if j != i:
                        there.close()
                _serve(pipes[i][1])
                status = 0
            finally:
                os._exit(status)
        others.append(pid)
    for _, there in pipes[1:]:
        there.close()
    _serve(pipes[0][1])
    for pid in others:
        os.waitpid(pid, 0)


def _serve(connection) -> None:
    """Draw the figures of each job and send back their files one by one, until the main process goes."""
    try:
        while True:
            job = connection.recv()
            data = np.frombuffer(connection.recv_bytes(), dtype=float).reshape(job["shape"])
            log = Log.of_array(job["columns"], data, job["n_logged"])
            for name in job["names"]:
                try:
                    files, error = _local_plan(log, job["ctx"], name, job["options"])(), None
                except Exception as exc:  # noqa: BLE001 - reported to the main process, which records it
                    files, error = None, f"{type(exc).__name__}: {exc}"
                connection.send((name, files, error))
    except (EOFError, OSError):  # the main process has gone, or closed us
        return


def _warm() -> None:
    """Import matplotlib and the figures, and draw one small figure (fonts, mathtext, Agg, PNG)."""
    import io

    from matplotlib.figure import Figure

    import uvms.viz.export  # noqa: F401  (the figures, the 3-D scene, the GIF writer)
    from uvms.viz.style import style

    with style():
        fig = Figure(figsize=(2.0, 1.5))
        ax = fig.add_subplot()
        ax.plot([0.0, 1.0], [0.0, 1.0], label=r"$\theta_{1}$")
        ax.legend()
        ax.set_xlabel("time $t$ [s]")
        fig.savefig(io.BytesIO(), format="png", dpi=60)

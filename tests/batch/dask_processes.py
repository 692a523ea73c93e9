"""A real distributed engine for the fault tests: Dask schedulers and workers as separate processes on 127.0.0.1.

Each process runs in its own session (so a kill reaches it and nothing else), reads and writes nothing but its log
and its scheduler file in the test's folder, and is killed at teardown. Every wait is bounded. The workers get this
process's environment (the same ``NUMBA_CACHE_DIR``, so they load the kernels this process compiled) and put the
uvms under test first on their path.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

import uvms

START_TIMEOUT_S = 60.0  # a scheduler file or a worker to appear (a worker imports distributed: a few seconds)
# if the test process dies before its teardown (killed by a timeout), its schedulers exit after this long idle and
# its workers after this long without a scheduler
ORPHAN_TIMEOUT = "120s"


@dataclass
class DaskProcess:
    """One scheduler or worker process: ``address`` for a scheduler, ``name`` for a worker."""

    proc: subprocess.Popen
    log: Path
    address: str | None = None
    name: str | None = None


class DaskProcesses:
    """Starts schedulers and workers, kills them (one by one, or all at teardown)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.started: list[DaskProcess] = []
        src = str(Path(uvms.__file__).resolve().parents[1])  # the uvms under test
        self.env = dict(os.environ, PYTHONPATH=os.pathsep.join([src, os.environ.get("PYTHONPATH", "")]))

    def _start(self, args: list[str], log_name: str) -> tuple[subprocess.Popen, Path]:
        log = self.folder / log_name
        with open(log, "w") as f:
            proc = subprocess.Popen([sys.executable, "-m", *args], stdout=f, stderr=subprocess.STDOUT,
                                    env=self.env, cwd=self.folder, start_new_session=True)
        return proc, log

    def scheduler(self) -> DaskProcess:
        """A scheduler on a free port of 127.0.0.1; returns once its address is known."""
        n = len(self.started)
        file = self.folder / f"scheduler-{n}.json"
        proc, log = self._start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                                 "--no-dashboard", "--dashboard-address", "127.0.0.1:0",  # its HTTP server too
                                 "--idle-timeout", ORPHAN_TIMEOUT, "--scheduler-file", str(file)],
                                f"scheduler-{n}.log")
        started = DaskProcess(proc, log)
        self.started.append(started)
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise RuntimeError(f"the scheduler exited ({proc.returncode}): {log.read_text()[-2000:]}")
            try:
                started.address = json.loads(file.read_text())["address"]
                return started
            except (OSError, ValueError, KeyError):
                time.sleep(0.05)
        raise TimeoutError(f"no scheduler address in {file} after {START_TIMEOUT_S} s: {log.read_text()[-2000:]}")

    def worker(self, scheduler: DaskProcess, name: str) -> DaskProcess:
        """A single-threaded worker without a nanny (killed, it stays dead). Wait for it with :func:`wait_for`."""
        proc, log = self._start(["distributed.cli.dask_worker", scheduler.address, "--name", name, "--nthreads", "1",
                                 "--no-nanny", "--no-dashboard", "--death-timeout", ORPHAN_TIMEOUT],
                                f"worker-{name}.log")
        started = DaskProcess(proc, log, name=name)
        self.started.append(started)
        return started

    def kill(self, process: DaskProcess) -> None:
        """SIGKILL the process (its own session only) and reap it."""
        if process.proc.poll() is None:
            try:
                os.killpg(process.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        process.proc.wait(timeout=10)

    def close(self) -> None:
        for process in self.started:
            self.kill(process)


def wait_for(client, names: list[str], timeout_s: float = START_TIMEOUT_S) -> dict[str, str]:
    """Wait until the workers called ``names`` have joined the client's scheduler; ``{name: address}``."""
    deadline = time.monotonic() + timeout_s
    while True:
        workers = client.scheduler_info(n_workers=-1)["workers"]
        by_name = {str(w["name"]): address for address, w in workers.items()}
        if all(n in by_name for n in names):
            return {n: by_name[n] for n in names}
        if time.monotonic() > deadline:
            raise TimeoutError(f"workers {names} did not join within {timeout_s} s (joined: {sorted(by_name)})")
        time.sleep(0.05)


def wait_until(condition, timeout_s: float, what: str, poll_s: float = 0.02):
    """Poll ``condition()`` until it is truthy (returned), or fail the test after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll_s)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")

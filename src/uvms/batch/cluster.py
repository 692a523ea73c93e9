"""The Dask side of a sweep: a client (a local cluster, or a scheduler by address) and the bounded wait for runs.

Every wait is bounded: connecting to a scheduler (``connect_timeout_s``), the first worker (``worker_timeout_s``),
and a sweep whose workers are all gone (the same bound). A failure of the infrastructure, a lost scheduler, a
task that lost its workers too often (``KilledWorker``), a cancelled future, is not a run's outcome: the run is
reported *undone* (with the reason), never written as a failed row, so a resume does it.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from uvms.errors import ConfigError, UVMSError

SCHEDULER_ALLOWED = "the address of a running Dask scheduler, e.g. tcp://host:8786"


class ClusterError(UVMSError):
    """The Dask cluster cannot run the sweep (no worker joined in time). Nothing ran; rerun the command later."""


@contextmanager
def dask_client(*, scheduler: str | None, workers: int | None, connect_timeout_s: float,
                worker_timeout_s: float) -> Iterator:
    """A Dask client with at least one worker: a ``LocalCluster`` of ``workers`` processes (default: one per
    core), or the scheduler at ``scheduler``. Closes what it opened.

    A scheduler that does not answer within ``connect_timeout_s`` is a ConfigError on ``--scheduler``; no worker
    within ``worker_timeout_s`` is a :class:`ClusterError`."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=connect_timeout_s, set_as_default=False)
        except ValueError as exc:  # not an address (unknown scheme, no port)
            raise ConfigError("--scheduler", f"{scheduler!r}: {exc}", SCHEDULER_ALLOWED) from None
        except OSError:  # refused, unknown host, no answer: distributed retries until the timeout
            raise ConfigError("--scheduler", f"no Dask scheduler answered at {scheduler} within "
                              f"{connect_timeout_s:g} s", f"{SCHEDULER_ALLOWED} (--connect-timeout-s to wait "
                              "longer)") from None
        where = f"the scheduler at {scheduler}"
    else:
        n = workers or os.cpu_count() or 1
        with _workers_ignore_ctrl_c():
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
        client = Client(cluster, set_as_default=False)
        where = "the local cluster"
    try:
        try:
            client.wait_for_workers(1, timeout=worker_timeout_s)
        except TimeoutError:
            hint = f"start workers with `dask worker {scheduler}`, or " if scheduler else ""
            raise ClusterError(f"no Dask worker joined {where} within {worker_timeout_s:g} s: {hint}wait longer "
                               "with --worker-timeout-s") from None
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@contextmanager
def _workers_ignore_ctrl_c() -> Iterator[None]:
    """Start the local workers with SIGINT ignored (they inherit it): Ctrl-C in a terminal reaches the whole
    process group, and the workers would die printing tracebacks, while this process, which owns them, stops them
    in order. (A Ctrl-C during these seconds of start-up is ignored; only the main thread can change it.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def run_tasks(client, tasks: Sequence, function: Callable, key: Callable, on_result: Callable, *,
              worker_timeout_s: float, poll_s: float = 0.5) -> dict[int, str]:
    """Run ``function(task)`` for every task under the Dask key ``key(task)``; call ``on_result(task, result)``
    as each one finishes. Returns the runs left undone, ``{index: why}``: their futures ended without a result
    (scheduler lost, ``KilledWorker``, cancelled), or the cluster had no worker for ``worker_timeout_s``."""
    from dask.distributed import wait

    with client.as_current():  # distributed.wait asks for "the current client": this one, in this thread
        futures = {client.submit(function, t, key=key(t), pure=False): t for t in tasks}
        pending = set(futures)
        undone: dict[int, str] = {}
        no_worker_since = None
        while pending:
            try:
                wait(pending, timeout=poll_s, return_when="FIRST_COMPLETED")
            except TimeoutError:
                pass
            except Exception:  # noqa: BLE001 - it raises for cancelled futures: they are sorted out below
                time.sleep(0.01)
            finished = [f for f in pending if f.done()]
            if not finished:  # nothing finished in poll_s: are there still workers to finish anything?
                if _has_workers(client, poll_s):
                    no_worker_since = None
                    continue
                no_worker_since = no_worker_since or time.monotonic()
                if time.monotonic() - no_worker_since < worker_timeout_s:
                    continue
                for future in pending:
                    undone[futures[future].index] = f"no Dask worker for {worker_timeout_s:g} s"
                break
            no_worker_since = None
            for future in finished:
                pending.discard(future)
                task = futures[future]
                try:
                    result = future.result(timeout=worker_timeout_s)
                except Exception as exc:  # noqa: BLE001 - the infrastructure failed, not the run
                    undone[task.index] = _reason(exc)
                    continue
                on_result(task, result)
    return undone


def _has_workers(client, timeout_s: float) -> bool:
    """Whether the scheduler has a worker; True when that cannot be asked (a lost scheduler cancels the futures,
    which ends the wait anyway)."""
    if client.status != "running":
        return True
    try:
        return bool(client.nthreads(callback_timeout=timeout_s))
    except Exception:  # noqa: BLE001
        return True


def _reason(exc: Exception) -> str:
    """One line: ``scheduler-connection-lost``, ``KilledWorker: ...``."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if "cancelled for reason: " in text:  # FutureCancelledError: "<key> cancelled for reason: <reason>."
        return text.split("cancelled for reason: ", 1)[1].rstrip(".")
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__

"""Interrupts (Ctrl-C = SIGINT, ``kill`` = SIGTERM) that end a run cleanly, wherever they come.

Python runs a signal handler at the next bytecode its main thread executes, and that bytecode may belong to a
callback from C code that does not expect an exception. numba's compiled functions are such code: to box each
array they return, they call back into Python (``numba.core.serialize._numba_unpickle``, for the array's type).
An interrupt that comes while a kernel runs is therefore raised inside that callback; numba returns its result
all the same, and CPython reports ``SystemError: CPUDispatcher(...) returned a result with an exception set``,
with the ``KeyboardInterrupt`` as its cause. Most of a run's wall time is spent in such kernels.

Hence two tools:

* :func:`hold_interrupts` holds SIGINT and SIGTERM for a block: a signal that comes meanwhile is only recorded
  (the handler returns normally, whatever code it runs in) and is delivered, to the handler that was in place,
  when the block ends, or, with ``at_safe_points=True``, at the next :func:`safe_point` in the block. The run
  folder writer holds them so that its files are never cut short; the engine's loop holds them with safe points
  between control periods and between slices of RK4 substeps, so an interrupt ends a run at a period boundary
  within a few tens of milliseconds.
* :func:`interrupt_of` finds the ``KeyboardInterrupt`` that an exception stands for (itself, or the cause of such
  a ``SystemError``), for the code that must run kernels without holding interrupts: the setup of a run, whose
  JIT compile can take tens of seconds and must stay interruptible.

:func:`terminate_as_interrupt` makes SIGTERM end a command as Ctrl-C does. Outside the main thread (where Python
runs no signal handler) all of this does nothing.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

INTERRUPT_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _Hold:
    """SIGINT and SIGTERM held: recorded by :meth:`_record`, delivered by :meth:`deliver`."""

    def __init__(self, at_safe_points: bool):
        self.at_safe_points = at_safe_points
        self.received: list[int] = []
        self.previous: dict[int, object] = {}

    def install(self) -> None:
        for signum in INTERRUPT_SIGNALS:
            if signal.getsignal(signum) is not None:  # None: a handler installed outside Python, left alone
                self.previous[signum] = signal.signal(signum, self._record)

    def restore(self) -> None:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)

    def deliver(self) -> None:
        """Raise the signals received so far, each once, to the handlers that were in place (so Ctrl-C raises
        ``KeyboardInterrupt`` here, and an unhandled SIGTERM ends the process here)."""
        pending = list(dict.fromkeys(self.received))
        self.received.clear()
        for signum in pending:
            signal.raise_signal(signum)  # runs the Python handler before it returns (PyErr_CheckSignals)

    def _record(self, signum, frame) -> None:
        self.received.append(signum)


_holds: list[_Hold] = []  # the active hold_interrupts blocks of the main thread, innermost last


@contextmanager
def hold_interrupts(*, at_safe_points: bool = False) -> Iterator[None]:
    """Hold SIGINT and SIGTERM for the block: a signal that comes meanwhile is delivered when the block ends, to
    the handler that was in place, so the block's work is never cut short. With ``at_safe_points``, it is
    delivered already at the next :func:`safe_point` called in the block (the block is then left by the
    handler's exception, ``KeyboardInterrupt`` for Ctrl-C)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    hold = _Hold(at_safe_points)
    hold.install()
    _holds.append(hold)
    try:
        yield
    finally:
        _holds.remove(hold)
        hold.restore()
        hold.deliver()


def safe_point() -> None:
    """Deliver the interrupts held so far, if the innermost :func:`hold_interrupts` block allows it
    (``at_safe_points``): a point where the caller can be left by an exception without losing or mixing
    anything. Costs a list look-up when nothing is held."""
    if _holds and _holds[-1].at_safe_points and _holds[-1].received:
        hold = _holds[-1]
        hold.restore()
        try:
            hold.deliver()
        finally:
            hold.install()


def interrupt_of(exc: BaseException) -> KeyboardInterrupt | None:
    """The ``KeyboardInterrupt`` that ``exc`` stands for: ``exc`` itself, or the first ``KeyboardInterrupt`` in
    the causes of a ``SystemError`` (raised by CPython when a signal handler raised inside a callback of C code
    that then returned a result, such as numba's boxing of a returned array); None for any other exception."""
    seen = 0
    while exc is not None and seen < 16:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        if not isinstance(exc, SystemError):
            return None
        exc, seen = exc.__cause__, seen + 1
    return None


class InterruptSignals:
    """The interrupt signals that came during a :func:`terminate_as_interrupt` block: ``received``, their names
    ("SIGTERM", "SIGINT") in order."""

    def __init__(self):
        self.received: list[str] = []

    def __repr__(self) -> str:
        return f"InterruptSignals(received={self.received!r})"


@contextmanager
def terminate_as_interrupt() -> Iterator[InterruptSignals]:
    """Within the block, SIGTERM raises ``KeyboardInterrupt`` in the main thread, as Ctrl-C (SIGINT) does, so that
    ``kill`` ends a run as cleanly as Ctrl-C; the old handlers are restored at the end. Yields the record of the
    signals received (SIGINT is recorded too). A signal whose handler is not the default one (ignored, or taken
    by the caller) is left alone; outside the main thread nothing changes."""
    record = InterruptSignals()
    if threading.current_thread() is not threading.main_thread():
        yield record
        return

    def interrupt(signum, frame):
        record.received.append(signal.Signals(signum).name)
        raise KeyboardInterrupt(signal.Signals(signum).name)

    previous = {}
    for signum, default in ((signal.SIGTERM, signal.SIG_DFL), (signal.SIGINT, signal.default_int_handler)):
        if signal.getsignal(signum) is default:
            previous[signum] = signal.signal(signum, interrupt)
    try:
        yield record
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)

"""Shared fixtures: the default vehicle (full and rigid), every packaged vehicle (``vehicle``, parametrized), a
seeded generator, ``random_state``; Ctrl-C raising ``KeyboardInterrupt`` in the test process however the run was
started.

The helpers that several test modules use live in ``tests/helpers.py`` (pytest puts this folder on
``sys.path``, so test modules import them with ``from helpers import ...``).
"""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from helpers import PACKAGED_VEHICLES, random_state  # noqa: F401  (random_state re-exported for tests that take it from here)

from uvms import load_vehicle


def pytest_report_header(config):
    """The BLAS kernel in use: results that pass through LAPACK differ in their last bits between kernels, which is
    why the suite compares them within tolerances (tests/README.md)."""
    return f"OpenBLAS kernel: {openblas_core()} (OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', 'unset')})"


def openblas_core() -> str:
    """The name of the kernel numpy's bundled OpenBLAS chose ("Haswell", "Zen", …), or "unknown"."""
    import ctypes
    import glob

    for path in glob.glob(os.path.join(os.path.dirname(np.__file__) + ".libs", "libscipy_openblas*")):
        try:
            corename = ctypes.CDLL(path).scipy_openblas_get_corename64_
        except (OSError, AttributeError):
            continue
        corename.restype = ctypes.c_char_p
        return corename().decode()
    return "unknown"


@pytest.fixture(scope="session", autouse=True)
def sigint_raises_keyboardinterrupt():
    """The tests that send this process SIGINT expect Python's ``KeyboardInterrupt`` handler. A run started in the
    background by a non-interactive shell (``nohup pytest … &``, a CI runner) inherits SIGINT ignored, and Python
    installs no handler then: set it for the session, and put back what was there."""
    previous = signal.getsignal(signal.SIGINT)
    if previous == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    if previous == signal.SIG_IGN:
        signal.signal(signal.SIGINT, previous)


@pytest.fixture(scope="session")
def aiauv():
    """The default AIAUV with every default effect: added mass, linear damping, restoring."""
    return load_vehicle("aiauv")


@pytest.fixture(scope="session")
def rigid_aiauv():
    """The AIAUV as a plain rigid multibody: no added mass, no damping, no gravity or buoyancy."""
    return load_vehicle("aiauv", added_mass=False, damping=False, restoring=False)


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture(scope="session", params=PACKAGED_VEHICLES)
def vehicle(request):
    """Each packaged vehicle with every default effect (a test taking it runs once per vehicle)."""
    return load_vehicle(request.param)


@pytest.fixture(scope="session")
def rigid_vehicle(vehicle):
    """``vehicle`` as a plain rigid multibody: no added mass, no damping, no gravity or buoyancy."""
    return vehicle.with_options(added_mass=False, damping=False, restoring=False)

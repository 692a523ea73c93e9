"""Shared fixtures: the default vehicle (full and rigid), every packaged vehicle (``vehicle``, parametrized), a
seeded generator, ``random_state``.

The helpers that several test modules use live in ``tests/helpers.py`` (pytest puts this folder on
``sys.path``, so test modules import them with ``from helpers import ...``).
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_state  # noqa: F401  (re-exported for tests that take it from here)

from uvms import load_vehicle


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


PACKAGED_VEHICLES = ("aiauv", "bluerov2-heavy-alpha5")
"""The packaged vehicles that the general property tests run on: the snake and the vehicle with an arm."""


@pytest.fixture(scope="session", params=PACKAGED_VEHICLES)
def vehicle(request):
    """Each packaged vehicle with every default effect (a test taking it runs once per vehicle)."""
    return load_vehicle(request.param)


@pytest.fixture(scope="session")
def rigid_vehicle(vehicle):
    """``vehicle`` as a plain rigid multibody: no added mass, no damping, no gravity or buoyancy."""
    return vehicle.with_options(added_mass=False, damping=False, restoring=False)

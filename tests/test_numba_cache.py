"""numba's cache: a second process loads the compiled kernels instead of compiling them again, from a directory
keyed by the hash of the uvms sources (so an edit anywhere starts a fresh cache)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

PROBE = """
import json
import numpy as np
from uvms import _numba_cache
empty = _numba_cache.cache_is_empty()
from uvms.dynamics import kernels
from uvms.model.vehicle import load_vehicle
model = load_vehicle("aiauv")
body, _, ints, _ = model.arrays
kernels.crba(body, ints, model.neutral_configuration())
stats = kernels.crba.stats
print(json.dumps({"hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values()),
                  "dir": str(_numba_cache.configure_cache()), "empty_before": empty,
                  "empty_after": _numba_cache.cache_is_empty()}))
"""


def _probe(cache_root) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_root))
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_second_process_loads_the_kernels_from_the_cache(tmp_path):
    first, second = _probe(tmp_path), _probe(tmp_path)
    assert first["misses"] == 1 and first["hits"] == 0  # compiled, and written to the cache
    assert second["hits"] == 1 and second["misses"] == 0  # loaded, not compiled again
    assert first["empty_before"] and not first["empty_after"] and not second["empty_before"]
    from uvms._numba_cache import source_hash

    assert first["dir"] == second["dir"] == str(tmp_path / f"uvms-{source_hash()}")
    assert any((tmp_path / f"uvms-{source_hash()}").rglob("*.nbi"))


RUN = """
import sys
import numpy as np
from uvms.scenarios.config import load_scenario
from uvms.scenarios.run import simulate
run = simulate(load_scenario(overrides=["simulation.duration_s=2"]))
np.save(sys.argv[1], run.trajectory.array())
"""


def test_a_run_gives_the_same_bits_whether_its_kernels_were_compiled_or_loaded(tmp_path):
    """Determinism across processes: the first run on an empty cache (compiling every kernel) and the next one
    (loading them) give bit-identical trajectories. With numba's fastmath reassociation on, the compiled chunk
    computed τ to different last bits than its cached copy."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    runs = []
    for name in ("compiled", "loaded"):
        out = tmp_path / f"{name}.npy"
        subprocess.run([sys.executable, "-c", RUN, str(out)], env=env, check=True, capture_output=True)
        runs.append(np.load(out))
    assert runs[0].shape == runs[1].shape and runs[0].shape[0] == 200
    assert np.array_equal(runs[0], runs[1], equal_nan=True)

"""numba's cache: a second process loads the compiled kernels instead of compiling them again, from a directory
keyed by the hash of the uvms sources (so an edit anywhere starts a fresh cache)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

PROBE = """
import json
import sys
import numpy as np
from uvms import _numba_cache
empty = _numba_cache.cache_is_empty()
from uvms.dynamics import kernels
from uvms.model.vehicle import load_vehicle
model = load_vehicle("aiauv")
body, _, ints, _ = model.arrays
M = kernels.crba(body, ints, model.neutral_configuration())
stats = kernels.crba.stats
print(json.dumps({"hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values()),
                  "M": M.tolist(), "registries": "numba.np.linalg" in sys.modules,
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
    assert second["M"] == first["M"]  # (it allocates its result: numba's runtime was initialized for it)
    assert first["registries"] and not second["registries"]  # a load needs none of the compiler's registries
    assert first["empty_before"] and not first["empty_after"] and not second["empty_before"]
    from uvms._numba_cache import source_hash

    assert first["dir"] == second["dir"] == str(tmp_path / f"uvms-{source_hash()}")
    assert any((tmp_path / f"uvms-{source_hash()}").rglob("*.nbi"))


def test_a_numba_whose_cache_differs_keeps_its_own_load(monkeypatch):
    from numba.core import caching

    from uvms._numba_cache import load_without_refresh

    ours = caching.Cache.load_overload
    assert ours._uvms and load_without_refresh()  # installed when uvms is imported; installing again is a no-op
    monkeypatch.setattr(caching.Cache, "load_overload", lambda self, sig, target_context: None)
    monkeypatch.delattr(caching.Cache, "_load_overload")
    assert not load_without_refresh()
    assert not getattr(caching.Cache.load_overload, "_uvms", False)


RUN = """
import sys
import numpy as np
from uvms.scenarios.config import load_scenario
from uvms.scenarios.run import simulate
run = simulate(load_scenario(overrides=["simulation.duration_s=2"]))
np.save(sys.argv[1], run.trajectory.array())
"""


def test_a_run_gives_the_same_bits_here_and_in_a_process_that_loads_the_cache(tmp_path):
    """Determinism across processes: this process's kernels and those a new process loads from the cache give
    bit-identical trajectories. On a session that starts on an empty cache, as CI's does, this process compiled
    them (the slow test below forces that anywhere, at the price of a whole cold compile)."""
    from uvms.scenarios.config import load_scenario
    from uvms.scenarios.run import simulate

    here = simulate(load_scenario(overrides=["simulation.duration_s=2"])).trajectory.array()
    out = tmp_path / "loaded.npy"
    subprocess.run([sys.executable, "-c", RUN, str(out)], env=dict(os.environ), check=True, capture_output=True)
    loaded = np.load(out)
    assert here.shape == loaded.shape and here.shape[0] == 200
    assert np.array_equal(here, loaded, equal_nan=True)


@pytest.mark.slow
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


def _import_uvms(cache_root) -> str:
    """Import uvms in a fresh process with ``NUMBA_CACHE_DIR=cache_root`` (which configures and prunes the cache);
    returns the cache folder it chose."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_root))
    code = "import uvms; from uvms import _numba_cache; print(_numba_cache.cache_dir())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


def test_pruning_never_touches_folders_that_uvms_did_not_create(tmp_path):
    """``NUMBA_CACHE_DIR`` shared with the user's own folders: ``uvms-thesis-data1…5`` (older than any cache, so
    first in line by age) all survive, contents included; of the caches that uvms created (marked), the most
    recent ones are kept and the oldest pruned. Before the marker, importing uvms deleted two of the user's folders."""
    from uvms._numba_cache import MARKER

    for i in range(1, 6):
        data = tmp_path / f"uvms-thesis-data{i}"
        (data / "raw").mkdir(parents=True)
        (data / "raw" / "run.csv").write_text(f"t,x\n0,{i}\n")
        os.utime(data, (1_000_000 + i, 1_000_000 + i))
    for i in range(5):  # old caches of other source versions, created (and marked) by uvms
        old = tmp_path / f"uvms-{i:016x}"
        old.mkdir()
        (old / MARKER).write_text("")
        os.utime(old, (2_000_000 + i, 2_000_000 + i))
    unmarked = tmp_path / f"uvms-{99:016x}"  # looks like a cache, but no marker: not provably ours
    unmarked.mkdir()
    os.utime(unmarked, (1_500_000, 1_500_000))

    used = _import_uvms(tmp_path)

    for i in range(1, 6):
        assert (tmp_path / f"uvms-thesis-data{i}" / "raw" / "run.csv").read_text() == f"t,x\n0,{i}\n"
    assert unmarked.is_dir()
    kept = sorted(p.name for p in tmp_path.glob("uvms-*") if (p / MARKER).is_file() and str(p) != used)
    assert kept == [f"uvms-{i:016x}" for i in (2, 3, 4)]  # n_keep = 4 with the one in use
    # the folder it created for this version is marked as uvms's, so a later version may prune it
    assert (tmp_path / used / MARKER).is_file()


def test_an_existing_cache_folder_is_not_marked(tmp_path):
    """A folder that was there before (an old unmarked cache, or the user's) is used but never claimed."""
    from uvms._numba_cache import MARKER, source_hash

    mine = tmp_path / f"uvms-{source_hash()}"
    mine.mkdir()
    assert _import_uvms(tmp_path) == str(mine)
    assert not (mine / MARKER).exists()


def _kernel_closure():
    """The uvms modules that define a kernel (``@jit``, ``njit``, an ``overload`` or a structref) and every uvms
    module they import, transitively, by their parsed import statements (parent packages included)."""
    import ast
    import re
    from pathlib import Path

    import uvms

    root = Path(uvms.__file__).resolve().parent
    modules = {}
    for path in root.rglob("*.py"):
        name = ".".join(("uvms",) + path.relative_to(root).with_suffix("").parts).removesuffix(".__init__")
        modules[name] = path

    def imported(path):
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("uvms"):
                out.add(node.module)
                out.update(f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in modules)
            elif isinstance(node, ast.Import):
                out.update(a.name for a in node.names if a.name.startswith("uvms"))
        return out

    kernel = re.compile(r"@jit\b|njit|@overload|structref")
    stack = [m for m, p in modules.items() if kernel.search(p.read_text())]
    closure: set[str] = set()
    while stack:
        name = stack.pop()
        if name in closure or name not in modules:
            continue
        closure.add(name)
        parts = name.split(".")
        stack.extend(".".join(parts[:i]) for i in range(1, len(parts)))
        stack.extend(imported(modules[name]))
    return closure, {name: path.relative_to(root).as_posix() for name, path in modules.items()}


def test_no_kernel_depends_on_a_module_whose_edits_keep_the_cache():
    """The cache key leaves out the Python-only modules; that is safe only while no kernel's module imports
    one of them (an edit there could otherwise change a compiled kernel and keep its stale cache)."""
    from uvms import _numba_cache

    closure, files = _kernel_closure()
    root = _numba_cache.kernel_sources()[0].parents[0]
    while root.name != "uvms":
        root = root.parent
    kept = {path.relative_to(root).as_posix() for path in _numba_cache.kernel_sources()}
    for name in closure:
        assert files[name] in kept, f"{name} ({files[name]}) is a kernel's source: take it out of PYTHON_ONLY"
    assert len(kept) < len(files)  # (the list leaves real modules out)

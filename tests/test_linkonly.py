"""Link-only compiles (uvms._linkonly): a compile that only compiled code calls is optimized IR without machine code,
its callers compute with it what they did, its cache entry is its IR, and its machine code is made on demand."""

from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys
import textwrap

import numba as nb
import numpy as np
from numba.core.environment import lookup_environment

from uvms import _linkonly
from uvms.spatial import INTERNAL_OPTIONS, Kernel

_MODULE = """
import numba as nb
import numpy as np
import uvms  # installs the link-only compiles and the cache of this version
from uvms.spatial import jit


@jit
def inner(a):
    b = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        b[i] = a[i] * a[i] + 1.0
    return b


@jit
def outer(a):
    return inner(a).sum()


@jit
def another_outer(a):
    return inner(a)[0] - 1.0


@nb.njit(cache=True)
def plain(a):  # called from Python: a compile with machine code
    return a * 2.0 + 1.0


@nb.njit(cache=True)
def plain_caller(a):  # compiled in a later process: it links plain's cached module
    return plain(a).sum()
"""


def _squares_plus_one(a):
    b = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        b[i] = a[i] * a[i] + 1.0
    return b


def _library(dispatcher):
    return dispatcher.overloads[dispatcher.signatures[0]].library


def _inner_and_caller(index):
    """A compile without wrappers (of :func:`_squares_plus_one`) and a Python-callable caller of it that returns
    its element ``index``, both compiled (on ones: 2.0)."""
    inner = nb.njit(**INTERNAL_OPTIONS)(_squares_plus_one)

    @nb.njit
    def caller(a):
        return inner(a)[index]

    assert caller(np.ones(index + 1)) == 2.0
    return inner, caller


def test_a_compile_that_only_compiled_code_calls_is_link_only_and_its_caller_computes_with_it():
    inner, caller = _inner_and_caller(2)
    assert _linkonly.is_link_only(_library(inner))  # no wrapper: nothing can call its machine code
    assert not _linkonly.is_link_only(_library(caller))  # Python calls it: machine code, the inner one's inlined


def test_the_environments_of_the_compiles_linked_into_a_module_are_set():
    inner, caller = _inner_and_caller(0)
    library = _library(caller)
    names = [v.name for v in library._final_module.global_variables if v.name.startswith("_ZN08NumbaEnv")]
    inner_env = inner.overloads[inner.signatures[0]].environment.env_name
    assert inner_env in names
    for name in names:
        address = library._codegen._engine.get_global_value_address(name)
        assert ctypes.c_void_p.from_address(address).value == id(lookup_environment(name))


def test_machine_code_is_made_when_its_address_is_asked_for():
    inner, _ = _inner_and_caller(1)
    library = _library(inner)
    assert _linkonly.is_link_only(library)
    name = inner.overloads[inner.signatures[0]].fndesc.llvm_func_name
    assert library.get_pointer_to_function(name) != 0
    assert not _linkonly.is_link_only(library)


def test_a_python_callable_compile_has_machine_code():
    twin = nb.njit(_squares_plus_one)
    assert np.array_equal(twin(np.arange(3.0)), np.arange(3.0) ** 2 + 1.0)
    assert not _linkonly.is_link_only(_library(twin))


def test_installing_twice_wraps_once():
    wrapped = nb.core.cpu.CPUContext.get_executable
    _linkonly._install()
    assert nb.core.cpu.CPUContext.get_executable is wrapped


def _probe(tmp_path, probe: str, which: str) -> dict:
    """The JSON that ``probe`` prints, run with ``which`` in a new process on the cache in ``tmp_path``, beside
    the module of :data:`_MODULE` (``linkonly_probe``)."""
    (tmp_path / "linkonly_probe.py").write_text(_MODULE)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    out = subprocess.run([sys.executable, "-c", probe, which], env=env, cwd=tmp_path, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_a_cached_link_only_compile_is_its_ir_and_a_new_caller_links_it(tmp_path):
    probe = textwrap.dedent("""
        import json, sys
        import numpy as np
        import linkonly_probe as m
        from uvms._linkonly import is_link_only

        fn = m.outer if sys.argv[1] == "first" else m.another_outer
        value = float(fn(np.arange(4.0)))
        inner = m.inner._inner
        kinds = [is_link_only(inner.overloads[sig].library) for sig in inner.signatures]
        print(json.dumps({"value": value, "hits": sum(inner.stats.cache_hits.values()),
                          "misses": sum(inner.stats.cache_misses.values()), "link_only": kinds}))
    """)
    def run(which):
        return _probe(tmp_path, probe, which)

    first = run("first")
    assert first == {"value": 18.0, "hits": 0, "misses": 1, "link_only": [True]}
    second = run("second")  # a caller not in the cache: it loads the inner compile's IR and links it
    assert second == {"value": 0.0, "hits": 1, "misses": 0, "link_only": [True]}
    entries = list((tmp_path / "cache").rglob("linkonly_probe.inner-*.nbc"))
    assert len(entries) == 1


def test_a_cached_compile_with_machine_code_parses_its_module_only_when_a_caller_links_it(tmp_path):
    probe = textwrap.dedent("""
        import json, sys
        import numpy as np
        import linkonly_probe as m

        a = np.arange(3.0)
        out = {"value": m.plain(a).tolist(), "misses": sum(m.plain.stats.cache_misses.values())}
        library = m.plain.overloads[m.plain.signatures[0]].library
        out["pending"] = getattr(library, "_uvms_linking_bitcode", None) is not None
        if sys.argv[1] == "second":
            out["caller"] = float(m.plain_caller(a))
            out["pending_after"] = library._uvms_linking_bitcode is not None
        print(json.dumps(out))
    """)
    def run(which):
        return _probe(tmp_path, probe, which)

    assert run("first") == {"value": [1.0, 3.0, 5.0], "misses": 1, "pending": False}  # compiled here
    # loaded: its machine code runs, its module is left unparsed until plain_caller's compile links it
    assert run("second") == {"value": [1.0, 3.0, 5.0], "misses": 0, "pending": True, "caller": 9.0,
                             "pending_after": False}


def test_the_kernels_compiled_for_jitted_callers_are_the_ones_made_link_only():
    kernel = Kernel(_squares_plus_one)

    @nb.njit
    def caller(a):
        return kernel(a)[2]

    assert caller(np.ones(3)) == 2.0
    assert _linkonly.is_link_only(_library(kernel._inner))
    assert np.array_equal(kernel(np.ones(2)), np.full(2, 2.0))  # Python's twin: with its machine code
    assert not _linkonly.is_link_only(_library(kernel.dispatcher))


def test_a_numba_without_the_functions_it_wraps_keeps_its_own_way(monkeypatch):
    class Context:  # a CPU context without get_executable
        pass

    library_class = nb.core.codegen.JITCodeLibrary
    before = dict(vars(library_class))
    monkeypatch.setattr(_linkonly.cpu, "CPUContext", Context)
    _linkonly._install()
    assert dict(vars(library_class)) == before and not hasattr(Context, "get_executable")


def test_a_cfunc_keeps_its_machine_code():
    @nb.cfunc("float64(float64)")
    def square_plus_one(x):
        return x * x + 1.0

    assert square_plus_one.ctypes(3.0) == 10.0
    assert not _linkonly.is_link_only(square_plus_one._library)

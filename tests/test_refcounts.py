"""Plain reference counts (uvms._refcounts): a registered kernel's module counts without atomic instructions, frees
what it allocates, computes what the atomic one does, and the compiled loop is one such kernel."""

from __future__ import annotations

import types

import numba as nb
import numpy as np
from llvmlite import binding as llvm
from numba.core.runtime import _nrt_python, rtsys

import uvms
from uvms import _refcounts


def _windows(a, n):
    """Arrays allocated, filled from views and passed to another kernel, n times: counts of every kind."""
    s = 0.0
    for i in range(n):
        b = np.empty(3)
        b[:] = a[i % 3:i % 3 + 3]
        s += _sum_plus_first(b, a[1:])
    return s


@nb.njit
def _sum_plus_first(b, c):
    return b.sum() + c[0]


def _twin(fn, name):
    twin = types.FunctionType(fn.__code__, fn.__globals__, name)
    twin.__qualname__ = name
    return twin


def _allocations():
    stats = rtsys.get_allocation_stats()
    return stats.mi_alloc, stats.mi_free


def test_a_registered_kernel_counts_plainly_computes_the_same_and_frees_what_it_allocates():
    plain, atomic = nb.njit(_twin(_windows, "_windows_plain")), nb.njit(_twin(_windows, "_windows_atomic"))
    _refcounts.plain_reference_counts(plain)
    a = np.arange(10.0)
    _nrt_python.memsys_enable_stats()
    alloc0, free0 = _allocations()
    assert plain(a, 1000) == atomic(a, 1000)
    alloc1, free1 = _allocations()
    assert alloc1 - alloc0 >= 2000 and alloc1 - alloc0 == free1 - free0  # every array it allocated was freed
    plain_ir = plain.overloads[plain.signatures[0]].library.get_llvm_str()
    atomic_ir = atomic.overloads[atomic.signatures[0]].library.get_llvm_str()
    assert "call void @NRT_incref(" not in plain_ir and "call void @NRT_decref(" not in plain_ir
    # a kernel that is not registered keeps numba's atomic counts
    assert "call void @NRT_decref(" in atomic_ir and _refcounts.PLAIN_DECREF not in atomic_ir


def test_a_module_without_counts_or_with_typed_pointers_is_left_as_it_is():
    no_counts = "define void @f(ptr %x) {\n  ret void\n}\n"
    assert _refcounts.plain_module_text(no_counts) == no_counts
    typed = ("define linkonce_odr void @NRT_incref(i8* %.1) {\n  ret void\n}\n"
             "define void @f(i8* %x) {\n  call void @NRT_incref(i8* %x)\n  ret void\n}\n")
    assert _refcounts.plain_module_text(typed) == typed


def test_a_module_that_only_declares_the_runtime_gains_the_destructors_declaration_and_reads_back():
    text = ("declare void @NRT_incref(ptr)\ndeclare void @NRT_decref(ptr)\n"
            "define void @f(ptr %x) {\n  call void @NRT_incref(ptr %x)\n  call void @NRT_decref(ptr %x)\n"
            "  ret void\n}\n")
    plain = _refcounts.plain_module_text(text)
    assert "declare void @NRT_MemInfo_call_dtor(ptr)" in plain and "call void @NRT_incref(" not in plain
    llvm.parse_assembly(plain).verify()
    assert plain.count("declare void @NRT_MemInfo_call_dtor(") == 1


def test_a_module_that_llvm_cannot_read_back_keeps_its_atomic_counts(monkeypatch):
    monkeypatch.setattr(_refcounts, "plain_module_text", lambda text: text + "\nnot llvm ir\n")
    kernel = nb.njit(_twin(_windows, "_windows_unreadable"))
    _refcounts.plain_reference_counts(kernel)
    a = np.arange(10.0)
    assert kernel(a, 10) == _windows(a, 10)
    assert "call void @NRT_decref(" in kernel.overloads[kernel.signatures[0]].library.get_llvm_str()


def test_the_compiled_loop_counts_plainly_and_leaks_nothing_period_after_period():
    from uvms.sim.loop import run_chunk

    assert _refcounts.is_registered(run_chunk)
    sim = uvms.Simulation.from_scenario("station-keeping")
    sim.run_for(0.5)
    _nrt_python.memsys_enable_stats()
    held = []
    for _ in range(3):  # the arrays held after 1 s more, then 1 s more again: the same (none leaks per period)
        sim.run_for(1.0)
        alloc, free = _allocations()
        held.append(alloc - free)
    assert held[1] == held[2], held

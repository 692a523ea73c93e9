"""Plain reference counts in the compiled loop: numba's array reference counts without atomic instructions.

numba counts the references to every array that compiled code allocates, passes to another kernel or takes out
of a record. Each count is a call to its runtime's ``NRT_incref`` or ``NRT_decref``, an atomic add on the array's
``MemInfo``: a locked instruction of about 7 ns on x86-64, and a period of the default run makes about 5000 of
them (``bench/period.py --refcounts``). Atomic counts are for code that runs without the GIL in several threads
at once. The loop's entry point (:func:`uvms.sim.loop.run_chunk`) never does: no uvms kernel releases the GIL,
so while it runs, no other thread can run Python or any compiled code that holds the GIL, and none can touch
the counts of its arrays (the arrays are the loop's own state, never shared with code that releases it).

So the compiled module of a kernel registered here (:func:`plain_reference_counts`) counts plainly: a load, an
add and a store, written as two functions of its own module (``uvms_plain_incref``, ``uvms_plain_decref``, which
free the array at zero as the runtime does) and inlined where the counts are made. The substitution is made on
the module after numba's final optimization, just before its machine code: numba's pruning of redundant count
pairs (which finds the runtime's functions by their names) has run unchanged, and every count left, in the kernel
and in all the code linked into its module (the kernels it calls, numba's own array functions), is made plain.
No other module changes. It changes no value the code computes, and the code is cached as any other. A numba
whose internals differ (no ``_optimize_final_module``) keeps the atomic counts: slower, never wrong. What it
gains is in docs/engine.md ("What a period costs").
"""

from __future__ import annotations

from llvmlite import binding as ll
from numba.core import codegen, itanium_mangler
from numba.core.runtime.nrtdynmod import _word_type

from uvms.spatial import Kernel

PLAIN_INCREF, PLAIN_DECREF = "uvms_plain_incref", "uvms_plain_decref"
COUNT_INTO: str | None = None
"""The name of an external 64-bit global that the plain counts also add 1 to, each operation (None: none).
A diagnostic: ``bench/period.py --refcounts`` counts the operations with it; code compiled with it can run only
in a process that defines the symbol."""

_PREFIXES: set[str] = set()  # the mangled names of the registered kernels, without their ABI tags
_WORD = str(_word_type)  # the MemInfo's count: a size_t


def plain_reference_counts(kernel) -> None:
    """Compile ``kernel`` (a uvms kernel, or a numba dispatcher) with plain reference counts (module docstring).
    Only for a kernel that always runs with the GIL held, and whose arrays no code that releases it shares."""
    _PREFIXES.update(_prefixes(kernel))
    _install()


def is_registered(kernel) -> bool:
    """Whether ``kernel`` compiles with plain reference counts (:func:`plain_reference_counts`)."""
    return _prefixes(kernel) <= _PREFIXES and getattr(codegen.CPUCodeLibrary._optimize_final_module,
                                                      "_uvms_plain", False)


def _prefixes(kernel) -> set[str]:
    """The starts of the mangled names of ``kernel``'s compiled functions, before numba's ABI tags: a uvms kernel
    (:class:`uvms.spatial.Kernel`) is compiled for Python callers under a name of its own (its ``dispatcher``)."""
    functions = [kernel.py_func]
    if isinstance(kernel, Kernel):
        functions.append(kernel.dispatcher.py_func)
    return {"_Z" + itanium_mangler.mangle_identifier(f"{f.__module__}.{f.__qualname__}")[:-1]  # _ZN4uvms3sim4...
            for f in functions}


def is_plain(library) -> bool:
    """Whether numba's code library ``library`` holds a registered kernel (its final module is made plain)."""
    return any(not f.is_declaration and f.name.startswith(prefix) and f.name[len(prefix):][:1] in ("B", "E")
               for f in library._final_module.functions for prefix in _PREFIXES)  # (B: numba's ABI tags)


def plain_module_text(text: str) -> str:
    """The LLVM IR ``text`` with every call of the runtime's atomic counts made a call of the plain ones, which
    it gains. Unchanged: a module without counts, or whose pointers are typed (an LLVM before opaque pointers)."""
    lines = text.splitlines()
    calls = 0
    for i, line in enumerate(lines):
        if line.startswith(("define", "declare")):
            if "@NRT_incref(" in line and "@NRT_incref(ptr" not in line:
                return text
            continue
        if "@NRT_incref(" in line or "@NRT_decref(" in line:
            lines[i] = line.replace("@NRT_incref(", f"@{PLAIN_INCREF}(").replace("@NRT_decref(", f"@{PLAIN_DECREF}(")
            calls += 1
    if calls == 0:
        return text
    if "@NRT_MemInfo_call_dtor(" not in text:  # (a valid module that mentions it declares or defines it)
        lines.append("declare void @NRT_MemInfo_call_dtor(ptr)")
    return "\n".join(lines) + "\n" + _plain_functions(declared=f"@{COUNT_INTO} =" in text) + "\n"


def _plain_functions(declared: bool = False) -> str:
    """The LLVM IR of the plain counts; ``declared``: the module declares :data:`COUNT_INTO` already."""
    w = _WORD
    at_zero = (f"  %zero = icmp eq {w} %n1, 0\n  br i1 %zero, label %free, label %done\n"
               "free:\n  call void @NRT_MemInfo_call_dtor(ptr %mi)\n")  # freed at zero, as the runtime does
    declare = f"@{COUNT_INTO} = external global i64\n" if COUNT_INTO is not None and not declared else ""
    return declare + _plain_function(PLAIN_INCREF, "add", "") + _plain_function(PLAIN_DECREF, "sub", at_zero)


def _plain_function(name: str, op: str, then: str) -> str:
    """One plain count: the MemInfo's count ``op`` 1, then the IR ``then`` (a null MemInfo is no array: nothing
    to count, as in the runtime), and :data:`COUNT_INTO` plus 1 when it is set."""
    w = _WORD
    count = "" if COUNT_INTO is None else (f"  %c = load i64, ptr @{COUNT_INTO}, align 8\n  %c1 = add i64 %c, 1\n"
                                           f"  store i64 %c1, ptr @{COUNT_INTO}, align 8\n")
    return (f"\ndefine internal void @{name}(ptr %mi) alwaysinline {{\n"
            "entry:\n  %null = icmp eq ptr %mi, null\n  br i1 %null, label %done, label %count\n"
            f"count:\n{count}  %n = load {w}, ptr %mi\n  %n1 = {op} {w} %n, 1\n  store {w} %n1, ptr %mi\n"
            f"{then}  br label %done\ndone:\n  ret void\n}}\n")


def _inline_counts(module, target_machine) -> None:
    """Inline the plain counts into their callers (LLVM's always-inliner alone: it visits only their calls). An
    llvmlite without the new pass manager (or a numba without its target machine) leaves them calls."""
    if target_machine is None:
        return
    try:
        builder = ll.create_pass_builder(target_machine, ll.create_pipeline_tuning_options())
        passes = ll.create_new_module_pass_manager()
        passes.add_always_inliner_pass()
    except AttributeError:
        return
    passes.run(module, builder)


def _install() -> None:
    """Wrap numba's final optimization of a library once: after it, a registered kernel's module is made plain."""
    library_class = codegen.CPUCodeLibrary
    original = getattr(library_class, "_optimize_final_module", None)
    if original is None or getattr(original, "_uvms_plain", False):
        return

    def optimize_final_module(self):
        original(self)
        if _PREFIXES and is_plain(self):
            try:
                module = ll.parse_assembly(plain_module_text(str(self._final_module)))
                module.verify()
            except RuntimeError:  # (LLVM's IR reads differently here: the module keeps its atomic counts)
                return
            module.name = self._final_module.name
            _inline_counts(module, getattr(self._codegen, "_tm", None))
            self._final_module = module

    optimize_final_module._uvms_plain = True
    library_class._optimize_final_module = optimize_final_module

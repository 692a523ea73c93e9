"""Machine code only for the compiles that Python calls: a compile that only compiled code calls stays LLVM IR.

numba makes each compile into machine code as soon as it is lowered. Before that it links the modules of the
kernels it calls into its own and runs LLVM's optimizer over the whole: every compile optimizes, and makes
machine code of, the whole tree of kernels below it. A kernel that only compiled code calls (one compiled
without numba's wrappers, the one Python calls and the C-callable one: :class:`uvms.spatial.Kernel`'s compile
for jitted callers) never runs that machine code, and its optimized module is only linked into its callers,
which optimize it again. So the code at the bottom of a tree of depth d was optimized and made into machine
code d times over.

Here such a compile is *link-only*: its module (numba's per-function passes run on it as before) is linked
into its callers' modules, and only a module with machine code (one that Python calls) is optimized, once, in
full, with all the code linked into it. A link-only compile is not added to numba's JIT. Its machine code is
made, optimized as numba would, if anything asks for the address of one of its functions (nothing in uvms
does). Its cache entry is its module (kind :data:`LINK_ONLY`), which a later compile of a caller links as it
would link a fresh one. When a module with machine code is added to the JIT, the environments of the compiles
linked into it are set, as numba sets them when it loads such a module from its cache (their own modules, which
held them before, are never added).

A compile with machine code is cached as numba caches it (its object code, and its module for linking into
others), with the names of the symbols it defines beside them (kind :data:`MACHINE_CODE`). Loaded, its object
code goes to the JIT and its symbols are registered from those names; its module for linking, the whole tree's
IR for ``run_chunk`` (about a third of a second to parse), is parsed only if a compile links it.

The optimizer sees a kernel's code once, inlined where it is called, instead of optimized on its own first, so
the machine code may round some results differently in the last bit (contraction into fused multiply-adds is
the only freedom it has, ``uvms.spatial``): the default run's logged numbers moved by at most 3e-12. A numba
whose internals differ (no ``get_executable`` on its CPU context, no ``_finalize_final_module`` on its code
library, or another of the functions wrapped here) keeps its own way: slower to compile, never wrong. What it
gains is in docs/engine.md ("Compile cost and the cache").
"""

from __future__ import annotations

from llvmlite import binding as ll
from numba import _dynfunc
from numba.core import codegen, cpu
from numba.core.environment import lookup_environment

LINK_ONLY = "uvms-link-only"
"""The kind of a link-only compile's cache entry: its module (LLVM bitcode), linked as a fresh one's."""

MACHINE_CODE = "uvms-object"
"""The kind of a compile with machine code's cache entry: numba's (object code, module for linking) and the
names of the symbols it defines."""

_ENV_PREFIX = "_ZN08NumbaEnv"  # numba's environment globals


def is_link_only(library) -> bool:
    """Whether numba's code library ``library`` is link-only (its module only linked into others, no machine
    code)."""
    return getattr(library, "_uvms_link_only", False)


def _has_wrapper(library, fndesc) -> bool:
    """Whether the compile of ``fndesc`` in ``library`` defines a wrapper that Python or C could call. (A compile
    with only the C-callable one, as numba's overloads and ``cfunc`` have, keeps its machine code: a ``cfunc``
    asks for its address whenever it is compiled or loaded, and would otherwise make it anew at every load.)"""
    for name in (fndesc.llvm_cpython_wrapper_name, fndesc.llvm_cfunc_wrapper_name):
        try:
            if not library.get_function(name).is_declaration:
                return True
        except NameError:
            continue
    return False


def _set_linked_environments(library) -> None:
    """Point the environment globals of every compile linked into ``library`` (now in the JIT) at their
    environments, as numba does for a module it loads from its cache."""
    for variable in library._final_module.global_variables:
        if variable.name.startswith(_ENV_PREFIX):
            env = lookup_environment(variable.name)
            if env is not None:
                library.codegen.set_env(variable.name, env)


def _defined_names(module) -> tuple[str, ...]:
    """The names of the functions and globals that ``module`` defines (what numba's JIT registers on a load)."""
    return tuple(value.name for values in (module.functions, module.global_variables) for value in values
                 if not value.is_declaration)


def _install() -> None:
    """Wrap numba's CPU context and code library once (module docstring)."""
    context_class, library_class, jit_class = cpu.CPUContext, codegen.JITCodeLibrary, codegen.JITCPUCodegen
    originals = [getattr(owner, name, None) for owner, name in (
        (context_class, "get_executable"), (codegen.CPUCodeLibrary, "_optimize_final_module"),
        (library_class, "_finalize_final_module"), (library_class, "get_pointer_to_function"),
        (library_class, "serialize_using_object_code"), (library_class, "_unserialize"), (jit_class, "set_env"),
        (codegen.CPUCodeLibrary, "_get_module_for_linking"), (library_class, "_set_compiled_object"),
        (library_class, "enable_object_caching"), (codegen.JitEngine, "_load_defined_symbols"))]
    if None in originals or getattr(originals[0], "_uvms", False):
        return
    get_executable, optimize, finalize_module, get_pointer, serialize, unserialize, set_environment, \
        module_for_linking = originals[:8]

    def executable(self, library, fndesc, env):
        if not library._finalized and not _has_wrapper(library, fndesc):
            library._uvms_link_only = True
        if not is_link_only(library):
            cfunc = get_executable(self, library, fndesc, env)
            _set_linked_environments(library)
            return cfunc
        library._ensure_finalized()  # (its address is 0, as numba's is for a compile without wrappers)
        return _dynfunc.make_function(fndesc.lookup_module(), fndesc.qualname.split(".")[-1],
                                      f"compiled wrapper for {fndesc.qualname!r}", 0, env, (library,))

    def optimize_final_module(self):
        if not is_link_only(self):  # (a link-only module is optimized in full in each module it is linked into)
            optimize(self)

    def finalize_final_module(self):
        if not is_link_only(self):
            return finalize_module(self)
        self._finalize_dynamic_globals()
        self._verify_declare_only_symbols()
        self._finalized = True

    def pointer_to_function(self, name):
        if is_link_only(self):  # machine code asked for after all: made now, as numba would have made it
            self._uvms_link_only = False
            optimize(self)
            finalize_module(self)
            _set_linked_environments(self)
        return get_pointer(self, name)

    def serialize_using_object_code(self):
        if is_link_only(self):
            return self.name, LINK_ONLY, self._final_module.as_bitcode()
        name, kind, data = serialize(self)
        if kind != "object":
            return name, kind, data
        return name, MACHINE_CODE, (*data, _defined_names(self._get_module_for_linking()))

    def unserialize_library(cls, codegen_, state):
        name, kind, data = state
        if kind not in (LINK_ONLY, MACHINE_CODE):
            return unserialize.__func__(cls, codegen_, state)
        self = codegen_.create_library(name)
        if kind == LINK_ONLY:
            self._final_module = ll.parse_bitcode(data)
            self._uvms_link_only = True
            self._finalize_final_module()
            return self
        object_code, self._uvms_linking_bitcode, defined = data
        self.enable_object_caching()
        self._set_compiled_object(object_code)
        self._finalize_final_module()
        codegen_._engine._defined_symbols.update(defined)
        return self

    def get_module_for_linking(self):
        bitcode = getattr(self, "_uvms_linking_bitcode", None)
        if bitcode is not None:  # (a compile with machine code loaded from the cache: linked after all)
            self._shared_module, self._uvms_linking_bitcode = ll.parse_bitcode(bitcode), None
        return module_for_linking(self)

    def set_env(self, env_name, env):
        if self._engine.is_symbol_defined(env_name):  # (not a link-only compile's: it has no address)
            set_environment(self, env_name, env)

    executable._uvms = True
    context_class.get_executable = executable
    codegen.CPUCodeLibrary._optimize_final_module = optimize_final_module
    library_class._finalize_final_module = finalize_final_module
    library_class.get_pointer_to_function = pointer_to_function
    library_class.serialize_using_object_code = serialize_using_object_code
    library_class._unserialize = classmethod(unserialize_library)
    codegen.CPUCodeLibrary._get_module_for_linking = get_module_for_linking
    jit_class.set_env = set_env


_install()

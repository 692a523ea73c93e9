"""Named, typed records: the constant parameters of the loop's parts and everything that changes during a run.

A record is a ``collections.namedtuple`` of arrays, numbers and other records. numba types it field by field, so a
jitted stage reads ``params.frame`` and ``state.q`` by name, never by position, and a field that is ``None`` is a
part that is absent: the stages test it (``if params is None``) on an argument, which numba prunes when it
compiles, so the compiled loop of a run contains the code of the large parts that run has and no other (a default
docking run compiles no hull-distance task, no baseline and no plain hierarchy). A small part (the actuators' lag,
the observer, the insertion's ramp and probe) is instead always a record, absent by a value its stage tests at run
time: every combination of parts is a loop of its own to compile, and a few lines of unused code cost less than
one more loop.

Records are built once, in Python. What changes during a run lives in arrays (a stage writes into them in place;
numbers that change are arrays of one element), so that :func:`copy_record` is a snapshot of the whole state and
:func:`restore_record` puts one back without changing which arrays the parts hold.
"""

from __future__ import annotations

import inspect
import sys
from collections import namedtuple

import numpy as np
from numba.core import types
from numba.extending import overload

from uvms.spatial import INTERNAL_OPTIONS, inlined


def record(name: str, fields: str, doc: str) -> type:
    """A record type ``name`` with the space-separated ``fields`` and its docstring ``doc`` (which says what each
    field holds, with units). It belongs to the calling module, which must bind it to ``name`` (numba's cache
    finds a record type by its module and name)."""
    cls = namedtuple(name, fields.split(), module=sys._getframe(1).f_globals["__name__"])
    cls.__doc__ = doc
    return cls


def by_type(choose, *, inline: bool = False):
    """A kernel whose implementation ``choose(*argument_types)`` picks (a Python function of the kernel's
    arguments, compiled for them) from the types of its arguments, when its jitted caller is compiled. The
    decorated function names the kernel and documents it. Such a kernel is called from compiled code only.

    ``inline``: the implementation is inlined into its caller, once typed (a guard of a few lines, which then
    costs nothing where the part is absent: a compiled call costs a reference count for every array of the
    records it is passed, and the loop's records hold dozens).

    numba prunes ``if part is None:`` only when the part *is* None: for a part that is present it compiles both
    branches, so a kernel that tests for an absent part compiles the absent case's code as well. This compiles
    the one case the types call for, as one library (one level of the tree of compiled code: numba optimizes the
    whole tree below a library again for each library above it), cached like a kernel: each implementation is a
    module-level function, and another caller of the same types loads it."""

    def decorate(func):
        def kernel(*args):
            raise TypeError(f"{func.__qualname__} is called from compiled code only")

        kernel.__name__, kernel.__qualname__, kernel.__module__ = func.__name__, func.__qualname__, func.__module__
        kernel.__doc__ = func.__doc__
        overload(kernel, strict=False, jit_options=INTERNAL_OPTIONS, inline="always" if inline else "never")(choose)
        return kernel

    return decorate


def by_part(argument: str, absent, *, inline: bool = False):
    """A kernel (:func:`by_type`) that is the decorated function when ``argument`` is a record and ``absent`` (a
    function of the same arguments) when it is None; ``inline``: see :func:`by_type`."""

    def decorate(func):
        index = list(inspect.signature(func).parameters).index(argument)
        return by_type(lambda *arg_types: absent if is_none(arg_types[index]) else func, inline=inline)(func)

    return decorate


def is_none(numba_type) -> bool:
    """Whether a numba type is None's (an absent part)."""
    return isinstance(numba_type, types.NoneType)


def field_type(record_type, name: str):
    """The numba type of field ``name`` of a record's numba type."""
    return record_type.types[record_type.instance_class._fields.index(name)]


def is_record(value) -> bool:
    return isinstance(value, tuple) and hasattr(value, "_fields")


def copy_record(value):
    """A deep copy: every array of the record (and of its records) copied; numbers and None as they are."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if is_record(value):
        return type(value)(*(copy_record(v) for v in value))
    if isinstance(value, tuple):
        return tuple(copy_record(v) for v in value)
    return value


def restore_record(target, source) -> None:
    """Copy the arrays of ``source`` into those of ``target`` (records of the same type), in place."""
    if isinstance(target, np.ndarray):
        np.copyto(target, source)
        return
    if isinstance(target, tuple):
        if len(target) != len(source):
            raise ValueError("the snapshot is not of this state (a different shape)")
        for a, b in zip(target, source):
            if a is None:
                if b is not None:
                    raise ValueError("the snapshot is not of this state (a part that this state lacks)")
                continue
            restore_record(a, b)


# Copies between a part's arrays in compiled code, element by element and inlined into the caller: a slice
# assignment (``dst[:] = src``) builds a view of each side and checks their overlap, reference counts and all, which
# costs several times the copy itself for the loop's small arrays.
@inlined
def copy_vector(dst, src):
    """dst[:] = src (1-D arrays of one length)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@inlined
def copy_matrix(dst, src):
    """dst[:, :] = src (2-D arrays of one shape)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]

"""Named, typed records: the constant parameters of the loop's parts and everything that changes during a run.

A record is a ``collections.namedtuple`` of arrays, numbers and other records. numba types it field by field, so
a jitted stage reads ``params.frame`` and ``state.q`` by name, never by position, and a field that is ``None`` is
a part that is absent: the stages test it (``if params is None``) on an argument, which numba prunes when it
compiles, so the compiled loop of a run contains the code of the parts that run has and no other (a default
docking run compiles no hull, baseline, ramp or observer code).

Records are built once, in Python. What changes during a run lives in arrays (a stage writes into them in
place; numbers that change are arrays of one element), so that :func:`copy_record` is a snapshot of the whole
state and :func:`restore_record` puts one back without changing which arrays the parts hold.
"""

from __future__ import annotations

import inspect
import sys
from collections import namedtuple

import numpy as np
from numba.core import types
from numba.extending import overload


def record(name: str, fields: str, doc: str) -> type:
    """A record type ``name`` with the space-separated ``fields`` and its docstring ``doc`` (which says what each
    field holds, with units). It belongs to the calling module, which must bind it to ``name`` (numba's cache
    finds a record type by its module and name)."""
    cls = namedtuple(name, fields.split(), module=sys._getframe(1).f_globals["__name__"])
    cls.__doc__ = doc
    return cls


def by_part(argument: str, absent):
    """A kernel that is the decorated function when ``argument`` is a record and ``absent`` (a function of the
    same arguments) when it is None, chosen by the argument's type when its jitted caller is compiled.

    numba prunes ``if part is None:`` only when the part *is* None: for a part that is present it compiles both
    branches, so a kernel that tests for an absent part compiles the absent case's code as well. This compiles
    the one case the types call for. Such a kernel is called from compiled code only."""

    def decorate(func):
        index = list(inspect.signature(func).parameters).index(argument)

        def kernel(*args):
            raise TypeError(f"{func.__qualname__} is called from compiled code only")

        kernel.__name__, kernel.__qualname__, kernel.__module__ = func.__name__, func.__qualname__, func.__module__
        kernel.__doc__ = func.__doc__

        def choose(*arg_types):
            return absent if isinstance(arg_types[index], types.NoneType) else func

        overload(kernel, strict=False, jit_options={"fastmath": {"contract"}, "error_model": "numpy"})(choose)
        return kernel

    return decorate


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


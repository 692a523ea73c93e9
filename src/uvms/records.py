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

import sys
from collections import namedtuple

import numpy as np


def record(name: str, fields: str, doc: str) -> type:
    """A record type ``name`` with the space-separated ``fields`` and its docstring ``doc`` (which says what each
    field holds, with units). It belongs to the calling module, which must bind it to ``name`` (numba's cache
    finds a record type by its module and name)."""
    cls = namedtuple(name, fields.split(), module=sys._getframe(1).f_globals["__name__"])
    cls.__doc__ = doc
    return cls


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


"""Many ROS 2 messages of one shape, serialized at once: the CDR bytes of a template with the numbers of every row
written in with numpy.

A topic of a run has one message per logged row, and all of them have the same shape: the same frame ids, the
same number of transforms or joints, only the numbers differ. In CDR (the OMG's Common Data Representation,
ROS 2's wire format) such messages have the same length and every number sits at the same byte offset, so
:class:`FixedLayout` serializes the message once with rosbags (the template), finds where each named number
goes, and fills (n_rows, length) bytes from columns: a TFMessage of nine transforms takes 2 µs a row instead of
the 130 µs of building and serializing it, and the bytes are exactly those rosbags writes.

A *builder* is a function ``build(v) -> message`` that makes the message from ``v.f8(name)``, ``v.i4(name)``,
``v.u4(name)`` and ``v.u1(name)`` (float64, int32, uint32, uint8/bool fields); it is called a few times with
different probe values, so it must ask for the same names in the same order each time and take everything
else (strings, sequence lengths) from its closure. A name asked for twice (a header stamp in every transform)
is one column written at each place.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping

import numpy as np

_DTYPES = {"f8": np.dtype("<f8"), "i4": np.dtype("<i4"), "u4": np.dtype("<u4"), "u1": np.dtype("u1")}
# probe values whose bytes are all non-zero, so that a probe changes exactly the bytes of its field
_PROBES = {"f8": struct.unpack("<d", bytes(range(1, 9)))[0], "i4": 0x04030201, "u4": 0x04030201, "u1": 1}


class _Values:
    """What a builder reads its numbers from: 0 for every name, the probe value for ``probe``; records the names
    and their kinds."""

    def __init__(self, probe: str | None = None):
        self.probe = probe
        self.kinds: dict[str, str] = {}

    def _value(self, name: str, kind: str):
        known = self.kinds.setdefault(name, kind)
        if known != kind:
            raise TypeError(f"slot {name!r} asked for as {kind} and as {known}")
        if name == self.probe:
            return bool(_PROBES[kind]) if kind == "u1" else _PROBES[kind]
        return False if kind == "u1" else (0.0 if kind == "f8" else 0)

    def f8(self, name: str) -> float:
        return self._value(name, "f8")

    def i4(self, name: str) -> int:
        return self._value(name, "i4")

    def u4(self, name: str) -> int:
        return self._value(name, "u4")

    def u1(self, name: str):
        return self._value(name, "u1")


class FixedLayout:
    """The CDR layout of the messages ``build`` makes (type ``msgtype`` of ``typestore``): the template bytes and,
    for every name, its kind and byte offsets. :meth:`encode` gives the bytes of many messages."""

    def __init__(self, typestore, msgtype: str, build: Callable[[_Values], object]):
        self.msgtype = msgtype
        self._typestore = typestore
        self._build = build
        values = _Values()
        self.template = np.frombuffer(self._serialize(build(values)), dtype=np.uint8)
        self.kinds = dict(values.kinds)
        self.offsets: dict[str, list[int]] = {}
        for name, kind in self.kinds.items():
            probed = np.frombuffer(self._serialize(build(_Values(name))), dtype=np.uint8)
            if probed.shape != self.template.shape:
                raise ValueError(f"{msgtype}: the field {name!r} changes the message's length (not a fixed layout)")
            changed = np.flatnonzero(probed != self.template)
            width = _DTYPES[kind].itemsize
            if len(changed) == 0 or len(changed) % width or np.any(changed.reshape(-1, width)
                                                                  != changed.reshape(-1, width)[:, :1]
                                                                  + np.arange(width)):
                raise ValueError(f"{msgtype}: cannot place the field {name!r} ({kind})")
            self.offsets[name] = changed.reshape(-1, width)[:, 0].tolist()

    def _serialize(self, message) -> bytes:
        return bytes(self._typestore.serialize_cdr(message, self.msgtype))

    @property
    def size(self) -> int:
        """The length of one message in bytes."""
        return len(self.template)

    def encode(self, columns: Mapping[str, np.ndarray], n: int | None = None) -> np.ndarray:
        """(n, size) uint8: row i is the CDR of the message with ``columns[name][i]`` for every name (a scalar is
        the same in every row; every name of the builder must be given)."""
        missing = set(self.kinds) - set(columns)
        if missing:
            raise KeyError(f"{self.msgtype}: no values for {sorted(missing)}")
        if n is None:
            n = max((len(np.atleast_1d(c)) for c in columns.values()), default=1)
        out = np.tile(self.template, (n, 1))
        for name, kind in self.kinds.items():
            dtype = _DTYPES[kind]
            values = np.broadcast_to(np.asarray(columns[name]).astype(dtype), (n,))
            raw = np.ascontiguousarray(values).view(np.uint8).reshape(n, dtype.itemsize)
            for offset in self.offsets[name]:
                out[:, offset:offset + dtype.itemsize] = raw
        return out

    def message(self, values: Mapping[str, float]):
        """The message itself (built by rosbags' classes) for one row of values: for checks and tests."""

        class _Row(_Values):
            def _value(self, name, kind):
                value = values[name]
                return bool(value) if kind == "u1" else float(value) if kind == "f8" else int(value)

        return self._build(_Row())

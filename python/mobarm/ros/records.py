# SPDX-License-Identifier: BSD-3-Clause
"""A run's records as the messages take them: the chunk of records, and the template of a fixed-layout message."""
from __future__ import annotations

from typing import Any

import numpy as np



#: Records encoded at a time: bounded memory (about 50 MB of messages) whatever the run's length.
CHUNK_RECORDS = 1 << 15
# The signals a run's messages are made of.
_RECORD_SIGNALS = ("time", "pose", "twist", "joint_angle", "wheel_angle", "wheel_speed", "elbow", "wheel_reference",
                   "joint_reference", "mode")


class _Records:
    """A run's signals for some of its records, as arrays."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self.__dict__.update(arrays)

    @classmethod
    def of(cls, result: Any, rows: slice = slice(None)) -> "_Records":
        return cls({name: np.asarray(getattr(result, name))[rows] for name in _RECORD_SIGNALS})


class _Template:
    """The CDR bytes of a message type whose layout is the same for every message (fixed names,
    array sizes and frame ids): one message serialised by rosbags with a distinct sentinel in each
    numeric slot, each slot's offset found from its sentinel; then N messages are N copies with
    their numbers written into the slots by numpy, bit for bit what rosbags would write."""

    def __init__(self, store: Any, kind: str, build) -> None:
        import struct

        self.slots: dict[str, tuple[int, str]] = {}
        patterns: dict[str, tuple[bytes, str]] = {}

        def slot(name: str, dtype: str = "<f8") -> Any:
            i = len(patterns) + 1
            if dtype == "<f8":  # a finite double no run produces: exponent 0x7e5, the index in the mantissa
                bits = struct.pack("<Q", 0x7E5A_0000_0000_0000 | (i << 20) | 0xA5C3)
                patterns[name] = (bits, dtype)
                return struct.unpack("<d", bits)[0]
            value = (0x5A00_0000 if dtype == "<i4" else 0x3A00_0000) + 0x0101 * i  # sec, nanosec (< 1e9)
            patterns[name] = (struct.pack({"<i4": "<i", "<u4": "<I"}[dtype], value), dtype)
            return value

        message = build(slot)
        self.kind = kind
        self.bytes = np.frombuffer(bytes(store.serialize_cdr(message, kind)), dtype=np.uint8)
        raw = self.bytes.tobytes()
        for name, (bits, dtype) in patterns.items():
            at = raw.find(bits)
            if at < 0 or raw.find(bits, at + 1) >= 0:
                raise AssertionError(f"{kind}: slot {name} not found once in its CDR template")
            self.slots[name] = (at, dtype)

    def encode(self, values: dict[str, np.ndarray], n: int) -> np.ndarray:
        """(n, size) bytes: message k with slot s = values[s][k]."""
        out = np.tile(self.bytes, (n, 1))
        for name, (at, dtype) in self.slots.items():
            column = np.ascontiguousarray(np.broadcast_to(values[name], (n,)), dtype=dtype)
            out[:, at:at + column.itemsize] = column.view(np.uint8).reshape(n, column.itemsize)
        return out

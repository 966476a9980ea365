"""A message layout whose numbers change and whose strings and sequence lengths do not, as CDR bytes.

Converting a Python message to rmw's C struct and back costs tens of microseconds per message (a JointState builds
39 name strings each time; profile in README "Timing of the node graph"), while the bytes on the wire differ from
one tick to the next only in the stamps and the float64 values. A layout is learnt once, from rclpy's own
serialiser: `build(stamp, values)` (an ordinary to_msg converter) is called with sentinel numbers, the message is
serialised, and the offsets of the sentinels in the bytes are the slots. Then

- `encode(stamp, values)` writes the slots of a copy of that image: the bytes `serialize_message(build(...))`
  would give, for `Publisher.publish(bytes)`;
- `decode(data)` reads the slots back from a message with exactly that layout (same length, every other byte
  equal), and returns None for any other message: the caller takes the generic path (deserialize_message).

A converter that computes with its values instead of copying them, or whose sentinel bytes are not unique in the
image, is refused with ValueError when the layout is built.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence

import numpy as np
from rclpy.serialization import serialize_message

_SENTINEL_STAMP_S = 16_909_060.123456789  # sec 0x01020304: no byte of it is zero
_BYTE_ORDER = {0: ">", 1: "<"}  # CDR encapsulation byte 1: 0 big, 1 little endian (XCDR1, as rmw_fastrtps writes)
_PRIMITIVE_SIZE = {"boolean": 1, "octet": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
                   "int32": 4, "uint32": 4, "float": 4, "int64": 8, "uint64": 8, "double": 8}


def _sentinels(n: int) -> np.ndarray:
    """n distinct doubles whose 8 bytes are not ASCII text and not small integers."""
    return -np.pi * 1e-250 * (1.0 + np.arange(n) / 7.0)


class CdrLayout:
    def __init__(self, build: Callable[[float, np.ndarray], object], n_values: int) -> None:
        image = serialize_message(build(_SENTINEL_STAMP_S, _sentinels(n_values)))
        if len(image) < 4 or image[1] not in _BYTE_ORDER:
            raise ValueError(f"not a CDR image ({len(image)} bytes)")
        order = _BYTE_ORDER[image[1]]
        self._double = np.dtype(f"{order}f8")
        self._stamp = struct.Struct(f"{order}iI")
        stamp_offsets = _occurrences(image, self._stamp.pack(*sec_nanosec(_SENTINEL_STAMP_S)))
        value_offsets = []
        for value in _sentinels(n_values).astype(self._double):
            found = _occurrences(image, value.tobytes())
            if len(found) != 1:
                raise ValueError(f"value slot found {len(found)} times in the image: the converter does not copy "
                                 "its values, or their bytes are not unique")
            value_offsets.append(found[0])
        slots = [range(o, o + 8) for o in [*stamp_offsets, *value_offsets]]
        padding = _padding(build(_SENTINEL_STAMP_S, _sentinels(n_values)), len(image))  # arbitrary bytes there
        image = image[:len(padding)]
        taken = padding.copy()
        for slot in slots:
            if taken[slot.start:slot.stop].any():
                raise ValueError("overlapping slots in the image")
            taken[slot.start:slot.stop] = True
        self.size = len(image)
        self._image = bytes(np.where(padding, 0, np.frombuffer(image, dtype=np.uint8)).astype(np.uint8))
        self._stamp_offsets = stamp_offsets
        # Every double of XCDR1 is 8-aligned after the 4-byte encapsulation header, so the values are elements of
        # one float64 view from byte 4 on, and decode compares the fixed bytes as masked 64-bit words: a fancy index
        # over every byte and np.array_equal cost ~2x as much per message (the scenario driver decodes ~4000 a sim s)
        if any((offset - 4) % 8 for offset in value_offsets):
            raise ValueError("a value slot is not 8-aligned after the encapsulation header")
        self._doubles = (self.size - 4) // 8
        self._value_index = (np.array(value_offsets, dtype=np.intp) - 4) // 8
        mask = np.where(taken, 0, 0xFF).astype(np.uint8).tobytes()
        fixed = bytes(a & b for a, b in zip(image, mask))
        self._words = self.size // 8
        self._word_mask = np.frombuffer(mask, dtype=np.uint64, count=self._words)
        self._word_fixed = fixed[:8 * self._words]
        self._tail_mask = int.from_bytes(mask[8 * self._words:], "little")
        self._tail_fixed = int.from_bytes(fixed[8 * self._words:], "little")

    def encode(self, stamp_s: float, values: np.ndarray | Sequence[float]) -> bytes:
        buffer = bytearray(self._image)
        np.frombuffer(buffer, dtype=self._double, count=self._doubles, offset=4)[self._value_index] = values
        stamp = sec_nanosec(stamp_s)
        for offset in self._stamp_offsets:
            self._stamp.pack_into(buffer, offset, *stamp)
        return bytes(buffer)

    def decode(self, data: bytes) -> tuple[float | None, np.ndarray] | None:
        """(header stamp [s] or None without one, values (n,)) of a message with this layout, else None.

        Every string length and sequence count is among the bytes compared, so a message whose first `size`
        bytes match has exactly this layout; what follows them is not part of the message."""
        if len(data) < self.size:
            return None
        words = np.frombuffer(data, dtype=np.uint64, count=self._words)
        if np.bitwise_and(words, self._word_mask).tobytes() != self._word_fixed:
            return None
        tail = int.from_bytes(data[8 * self._words:self.size], "little")
        if tail & self._tail_mask != self._tail_fixed:
            return None
        stamp_s = None
        if self._stamp_offsets:
            sec, nanosec = self._stamp.unpack_from(data, self._stamp_offsets[0])
            stamp_s = sec + 1e-9 * nanosec
        doubles = np.frombuffer(data, dtype=self._double, count=self._doubles, offset=4)
        return stamp_s, doubles[self._value_index].astype(float, copy=False)


def sec_nanosec(stamp_s: float) -> tuple[int, int]:
    """builtin_interfaces/Time (sec, nanosec) of a stamp [s], rounded to the nanosecond."""
    total_ns = int(round(stamp_s * 1e9))
    return total_ns // 1_000_000_000, total_ns % 1_000_000_000


def _padding(msg: object, size: int) -> np.ndarray:
    """(size,) True at the alignment bytes of `msg`'s XCDR1 image (Fast CDR leaves whatever was in memory there)."""
    padding = np.zeros(size, dtype=bool)
    position = 4  # after the encapsulation header; alignment counts from here

    def align(n: int) -> None:
        nonlocal position
        gap = -(position - 4) % n
        padding[position:position + gap] = True
        position += gap

    def field(kind: str, value: object) -> None:
        nonlocal position
        if kind in _PRIMITIVE_SIZE:
            align(_PRIMITIVE_SIZE[kind])
            position += _PRIMITIVE_SIZE[kind]
        elif kind == "string":
            align(4)
            position += 4 + len(str(value).encode()) + 1
        elif kind.startswith("sequence<"):
            align(4)
            position += 4
            elements(kind[len("sequence<"):-1].split(",")[0].strip(), value)
        elif kind.endswith("]"):
            elements(kind[:kind.index("[")], value)
        elif "/" in kind:
            message(value)
        else:
            raise ValueError(f"no CDR layout for field type {kind}")

    def elements(kind: str, values: object) -> None:
        for value in values:  # type: ignore[attr-defined]
            field(kind, value)

    def message(value: object) -> None:
        for name, kind in value.get_fields_and_field_types().items():  # type: ignore[attr-defined]
            field(kind, getattr(value, name))

    message(msg)
    if position > size:
        raise ValueError(f"the XCDR1 walk ends at byte {position}, the image has {size}")
    return padding[:position]  # rclpy's serialiser may leave a few bytes of its buffer estimate after the end


def _occurrences(image: bytes, pattern: bytes) -> list[int]:
    found, start = [], image.find(pattern)
    while start >= 0:
        found.append(start)
        start = image.find(pattern, start + 1)
    return found

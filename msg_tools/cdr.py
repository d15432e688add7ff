"""The serialized (CDR) form of the lockstep messages: what rclpy publishes and takes as ``bytes``.

rclpy publishes a ``bytes`` object as it is (``Publisher.publish``) and hands a subscription created with
``raw=True`` the serialized message. That skips, for every message, the construction of the Python message (its
field setters check every value) and rclpy's conversion between it and the C struct: most of the cost of a
publish, and more on the taking side for a DiagnosticArray of nested statuses. The lockstep nodes therefore write
and read the four messages of a step (``/scan``, ``/goal``, ``/fuzzy_q/step`` and the ``TwistStamped`` of ``/cmd_vel``)
in this form; on the
wire they are the same standard messages, so any other ROS 2 tool reads them as usual.

Format: the 4-byte encapsulation header (``00 01 00 00``: plain CDR, little endian, what Fast DDS and Cyclone DDS
write for ROS 2 messages; ``00 00 00 00``, big endian, is read too), then the fields in declaration order, each
primitive aligned to its size relative to the end of the header; a string is a uint32 length (with its NUL), its
UTF-8 bytes and the NUL; a sequence a uint32 count and its elements. Padding is written as zeros. The readers return
plain field tuples for :mod:`msg_tools.conversions` to validate; a buffer that is truncated, has another
encapsulation, holds counts beyond its end or a string that is not NUL-terminated UTF-8 raises
:class:`MalformedMessageError` (a :class:`~fuzzy_q_ros.errors.FuzzyQError`). ``test/ros/test_cdr.py`` checks both
directions against ``rclpy.serialization``.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError

HEADER_LE = b"\x00\x01\x00\x00"
HEADER_BE = b"\x00\x00\x00\x00"
_ORIGIN = len(HEADER_LE)
_SCAN_FLOATS = struct.Struct("<7f")
_TWIST = struct.Struct("<6d")
_STAMP = struct.Struct("<iI")
_U32 = {"<": struct.Struct("<I"), ">": struct.Struct(">I")}
_struct = functools.lru_cache(maxsize=None)(struct.Struct)


class MalformedMessageError(FuzzyQError):
    """A buffer that is not the serialized form of the message type it was read as."""


class ScanFields(NamedTuple):
    """A ``sensor_msgs/LaserScan``: ``ranges`` and ``intensities`` are read-only float32 views of the buffer."""

    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    angle_min: float
    angle_max: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    intensities: np.ndarray


class TwistStampedFields(NamedTuple):
    """A ``geometry_msgs/TwistStamped``: its header and the (3,) ``linear`` and (3,) ``angular`` vectors."""

    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    linear: tuple[float, float, float]
    angular: tuple[float, float, float]


class KeyValueFields(NamedTuple):
    """A ``diagnostic_msgs/KeyValue``."""

    key: str
    value: str


class StatusFields(NamedTuple):
    """A ``diagnostic_msgs/DiagnosticStatus``; ``values`` are ``(key, value)`` pairs (:class:`KeyValueFields` when
    read)."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: Sequence[tuple[str, str]]


class DiagnosticArrayFields(NamedTuple):
    """A ``diagnostic_msgs/DiagnosticArray``."""

    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    status: tuple[StatusFields, ...]


class _Writer:
    """A serialized message being built (alignment counts from the end of the encapsulation header)."""

    __slots__ = ("buffer",)

    def __init__(self) -> None:
        self.buffer = bytearray(HEADER_LE)

    def align(self, size: int) -> None:
        self.buffer += bytes(-(len(self.buffer) - _ORIGIN) % size)

    def u32(self, value: int) -> None:
        self.align(4)
        self.buffer += _U32["<"].pack(value)

    def strings(self, texts: Sequence[str]) -> None:
        buffer, pack = self.buffer, _U32["<"].pack
        for text in texts:
            data = text.encode()
            buffer += bytes(-(len(buffer) - _ORIGIN) % 4)
            buffer += pack(len(data) + 1)
            buffer += data
            buffer.append(0)

    def stamp_and_frame(self, stamp_sec: int, stamp_nanosec: int, frame_id: str) -> None:
        self.buffer += _STAMP.pack(stamp_sec, stamp_nanosec)
        self.strings((frame_id,))


def laser_scan(fields: ScanFields) -> bytes:
    """A LaserScan, serialized; ``ranges`` and ``intensities`` are (K,) and (0,) or (K,) float32-convertible."""
    writer = _Writer()
    writer.stamp_and_frame(fields.stamp_sec, fields.stamp_nanosec, fields.frame_id)
    writer.align(4)
    writer.buffer += _SCAN_FLOATS.pack(*fields[3:10])
    for values in (fields.ranges, fields.intensities):
        data = np.ascontiguousarray(values, dtype="<f4")
        writer.u32(data.size)
        writer.buffer += data.tobytes()
    return bytes(writer.buffer)


def twist_stamped(stamp_sec: int, stamp_nanosec: int, frame_id: str, linear: Sequence[float],
                  angular: Sequence[float]) -> bytes:
    """A ``geometry_msgs/TwistStamped``, serialized (the Twist's doubles aligned to 8 after the header)."""
    writer = _Writer()
    writer.stamp_and_frame(stamp_sec, stamp_nanosec, frame_id)
    writer.align(8)
    writer.buffer += _TWIST.pack(*linear, *angular)
    return bytes(writer.buffer)


def diagnostic_array(stamp_sec: int, stamp_nanosec: int, frame_id: str, status: Sequence[StatusFields]) -> bytes:
    """A ``diagnostic_msgs/DiagnosticArray``, serialized."""
    writer = _Writer()
    writer.stamp_and_frame(stamp_sec, stamp_nanosec, frame_id)
    writer.u32(len(status))
    for item in status:
        writer.buffer.append(item.level)
        writer.strings((item.name, item.message, item.hardware_id))
        writer.u32(len(item.values))
        writer.strings([text for pair in item.values for text in pair])
    return bytes(writer.buffer)


class _Reader:
    """A cursor over one serialized message (positions are buffer offsets; alignment counts from the header)."""

    __slots__ = ("data", "end", "order", "pos", "u32")

    def __init__(self, data: bytes, kind: str) -> None:
        head = bytes(data[:_ORIGIN])
        if head == HEADER_LE:
            self.order = "<"
        elif head == HEADER_BE:
            self.order = ">"
        else:
            header = head.hex(" ") or "missing"
            raise MalformedMessageError(f"{kind}: not a plain CDR message (encapsulation header {header})")
        self.u32 = _U32[self.order].unpack_from
        self.data = data
        self.end = len(data)
        self.pos = _ORIGIN

    def _truncated(self) -> MalformedMessageError:
        return MalformedMessageError(f"message truncated at byte {self.pos} of {self.end}")

    def unpack(self, fmt: str, size: int) -> tuple:
        """The primitives of ``fmt``, the first aligned to ``size`` (the rest need no padding)."""
        self.pos += -(self.pos - _ORIGIN) % size
        layout = _struct(self.order + fmt)
        if self.pos + layout.size > self.end:
            raise self._truncated()
        values = layout.unpack_from(self.data, self.pos)
        self.pos += layout.size
        return values

    def count(self, element_size: int) -> int:
        """A sequence length, checked against the bytes left (each element takes at least ``element_size``)."""
        pos = self.pos + (-(self.pos - _ORIGIN) % 4)
        if pos + 4 > self.end:
            raise self._truncated()
        (n,) = self.u32(self.data, pos)
        self.pos = pos + 4
        if n * element_size > self.end - self.pos:
            left = self.end - self.pos
            raise MalformedMessageError(f"a sequence of {n} elements does not fit in the {left} bytes left")
        return n

    def strings(self, n: int) -> list[str]:
        """``n`` consecutive strings."""
        data, pos, end, u32, texts = self.data, self.pos, self.end, self.u32, []
        for _ in range(n):
            pos += -(pos - _ORIGIN) % 4
            if pos + 4 > end:
                self.pos = pos
                raise self._truncated()
            (size,) = u32(data, pos)
            pos += 4
            stop = pos + size
            if size == 0 or stop > end or data[stop - 1] != 0:
                raise MalformedMessageError(f"the string at byte {pos - 4} is not NUL-terminated within the message")
            try:
                texts.append(data[pos:stop - 1].decode())
            except UnicodeDecodeError as error:
                raise MalformedMessageError(f"the string at byte {pos - 4} is not UTF-8: {error}") from None
            pos = stop
        self.pos = pos
        return texts

    def floats(self) -> np.ndarray:
        n = self.count(4)
        values = np.frombuffer(self.data, dtype=self.order + "f4", count=n, offset=self.pos)
        self.pos += 4 * n
        return values

    def stamp_and_frame(self) -> tuple[int, int, str]:
        sec, nanosec = self.unpack("iI", 4)
        return sec, nanosec, self.strings(1)[0]


def read_laser_scan(data: bytes) -> ScanFields:
    """A serialized LaserScan as its fields (module docstring for what is rejected)."""
    reader = _Reader(data, "LaserScan")
    sec, nanosec, frame_id = reader.stamp_and_frame()
    angles_and_limits = reader.unpack("7f", 4)
    ranges = reader.floats()
    intensities = reader.floats()
    return ScanFields(sec, nanosec, frame_id, *angles_and_limits, ranges, intensities)


def read_twist_stamped(data: bytes) -> TwistStampedFields:
    """A serialized TwistStamped as its fields."""
    reader = _Reader(data, "TwistStamped")
    sec, nanosec, frame_id = reader.stamp_and_frame()
    values = reader.unpack("6d", 8)
    return TwistStampedFields(sec, nanosec, frame_id, values[:3], values[3:])


def read_diagnostic_array(data: bytes, max_statuses: int | None = None,
                          max_values: int | None = None) -> DiagnosticArrayFields:
    """A serialized DiagnosticArray as its fields; with ``max_statuses``, an array of more statuses is refused from
    its count, before any status is read, and with ``max_values`` a status of more key-values from its count, before
    they are read (a hostile array costs O(1) to refuse)."""
    reader = _Reader(data, "DiagnosticArray")
    sec, nanosec, frame_id = reader.stamp_and_frame()
    count = reader.count(1)
    if max_statuses is not None and count > max_statuses:
        raise MalformedMessageError(f"a DiagnosticArray of {count} statuses (at most {max_statuses} are read)")
    status = []
    for _ in range(count):
        (level,) = reader.unpack("B", 1)
        name, message, hardware_id = reader.strings(3)
        pairs = reader.count(8)
        if max_values is not None and pairs > max_values:
            raise MalformedMessageError(f"a DiagnosticStatus of {pairs} values (at most {max_values} are read)")
        texts = reader.strings(2 * pairs)
        values = tuple(map(KeyValueFields, texts[::2], texts[1::2]))
        status.append(StatusFields(level, name, message, hardware_id, values))
    return DiagnosticArrayFields(sec, nanosec, frame_id, tuple(status))

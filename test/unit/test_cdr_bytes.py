"""msg_tools.cdr on bytes alone: big-endian buffers, arbitrary bytes and malformed buffers (no rclpy; the
round trips against rclpy's own serialization are in test/ros/test_cdr.py)."""

from __future__ import annotations

import contextlib
import math
import struct
from collections.abc import Callable

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools import cdr


def test_big_endian_buffers_are_read(same_floats: Callable[[object, object], bool]) -> None:
    values = (1.5, -2.0, 0.0, 0.0, 0.0, 0.25)
    command = cdr.read_twist_stamped(cdr.HEADER_BE + struct.pack(">iII", 4, 9, 1) + b"\x00" + bytes(3)
                                     + struct.pack(">6d", *values))
    assert command == cdr.TwistStampedFields(4, 9, "", values[:3], values[3:])
    frame = b"map\x00"
    data = (cdr.HEADER_BE + struct.pack(">iII", 3, 7, len(frame)) + frame + struct.pack(">7f", *range(7))
            + struct.pack(">I2f", 2, 1.0, math.inf) + struct.pack(">I", 0))
    fields = cdr.read_laser_scan(data)
    assert (fields.stamp_sec, fields.stamp_nanosec, fields.frame_id) == (3, 7, "map")
    assert fields[3:10] == tuple(float(i) for i in range(7))
    assert same_floats(fields.ranges, [1.0, math.inf]) and fields.intensities.size == 0


@given(st.binary(max_size=120))
def test_arbitrary_bytes_raise_only_fuzzy_q_errors(data: bytes) -> None:
    for read in (cdr.read_laser_scan, cdr.read_diagnostic_array, cdr.read_twist_stamped):
        for candidate in (data, cdr.HEADER_LE + data):
            with contextlib.suppress(FuzzyQError):
                read(candidate)


def test_malformed_buffers_name_the_reason() -> None:
    with pytest.raises(cdr.MalformedMessageError, match="not a plain CDR message"):
        cdr.read_twist_stamped(b"\x00\x07\x00\x00" + bytes(64))
    with pytest.raises(FuzzyQError, match=r"not a plain CDR message .*missing"):
        cdr.read_laser_scan(b"")
    frame_without_nul = cdr.HEADER_LE + struct.pack("<iII", 0, 0, 2) + b"ab"
    with pytest.raises(FuzzyQError, match="not NUL-terminated"):
        cdr.read_laser_scan(frame_without_nul + bytes(40))
    huge_count = cdr.HEADER_LE + struct.pack("<iII", 0, 0, 1) + b"\x00" + bytes(3) + bytes(28) + struct.pack(
        "<I", 10**6)
    with pytest.raises(FuzzyQError, match="sequence of 1000000 elements does not fit"):
        cdr.read_laser_scan(huge_count)
    not_utf8 = cdr.HEADER_LE + struct.pack("<iII", 0, 0, 2) + b"\xff\x00"
    with pytest.raises(FuzzyQError, match="not UTF-8"):
        cdr.read_diagnostic_array(not_utf8 + bytes(8))

"""msg_tools.cdr against rclpy's own serialization (the oracle), both ways, and every truncation of a serialized
message."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import LaserScan

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools import cdr
from msg_tools import conversions as cv

texts = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=12)
"""ROS strings: UTF-8 C strings, so no NUL (rclpy cuts a Python string at its first one) and no lone surrogate."""
float32s = st.floats(width=32)
float32_arrays = arrays(np.float32, st.integers(0, 20), elements=float32s)
stamps = st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(0, 2**32 - 1))


@st.composite
def laser_scans(draw: st.DrawFn) -> LaserScan:
    msg = LaserScan()
    msg.header.stamp.sec, msg.header.stamp.nanosec = draw(stamps)
    msg.header.frame_id = draw(texts)
    for name in ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time", "range_min",
                 "range_max"):
        setattr(msg, name, draw(float32s))
    msg.ranges = draw(float32_arrays).tolist()
    msg.intensities = draw(float32_arrays).tolist()
    return msg


@st.composite
def diagnostic_arrays(draw: st.DrawFn) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = draw(stamps)
    msg.header.frame_id = draw(texts)
    msg.status = [
        DiagnosticStatus(level=bytes((draw(st.integers(0, 255)),)), name=draw(texts), message=draw(texts),
                         hardware_id=draw(texts),
                         values=[KeyValue(key=draw(texts), value=draw(texts)) for _ in range(draw(st.integers(0, 4)))])
        for _ in range(draw(st.integers(0, 3)))
    ]
    return msg


ScanCheck = Callable[[cdr.ScanFields, LaserScan], None]


@pytest.fixture(scope="module")
def assert_scan_fields(same_floats: Callable[[object, object], bool]) -> ScanCheck:
    """An assertion that the fields hold the message's header and every float field as float32 holds it."""
    def check(fields: cdr.ScanFields, msg: LaserScan) -> None:
        assert (fields.stamp_sec, fields.stamp_nanosec, fields.frame_id) == (
            msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id)
        for name in ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time", "range_min",
                     "range_max", "ranges", "intensities"):
            assert same_floats(getattr(fields, name), getattr(msg, name)), name
    return check


@given(laser_scans())
def test_laser_scan_reads_what_rclpy_writes(assert_scan_fields: ScanCheck, msg: LaserScan) -> None:
    assert_scan_fields(cdr.read_laser_scan(serialize_message(msg)), msg)


@given(laser_scans())
def test_rclpy_reads_the_laser_scan_written(assert_scan_fields: ScanCheck, msg: LaserScan) -> None:
    fields = cv.scan_fields(msg)
    data = cdr.laser_scan(fields)
    assert len(data) == len(serialize_message(msg))
    assert_scan_fields(fields, deserialize_message(data, LaserScan))


def status_tuple(status: object) -> tuple:
    level = status.level if isinstance(status.level, int) else status.level[0]
    return level, status.name, status.message, status.hardware_id, [(kv.key, kv.value) for kv in status.values]


@given(diagnostic_arrays())
def test_diagnostic_array_both_ways(msg: DiagnosticArray) -> None:
    fields = cdr.read_diagnostic_array(serialize_message(msg))
    assert (fields.stamp_sec, fields.stamp_nanosec, fields.frame_id) == (
        msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id)
    assert [status_tuple(s) for s in fields.status] == [status_tuple(s) for s in msg.status]
    data = cdr.diagnostic_array(fields.stamp_sec, fields.stamp_nanosec, fields.frame_id, fields.status)
    assert len(data) == len(serialize_message(msg))
    assert deserialize_message(data, DiagnosticArray) == msg


@given(st.tuples(*[st.floats()] * 6), st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1),
       st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12))
def test_twist_stamped_both_ways(values: tuple, sec: int, nanosec: int, frame: str) -> None:
    msg = deserialize_message(cdr.twist_stamped(sec, nanosec, frame, values[:3], values[3:]), TwistStamped)
    twist = msg.twist
    read = (twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y, twist.angular.z)
    assert np.array_equal(read, values, equal_nan=True)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (sec, nanosec, frame)
    fields = cdr.read_twist_stamped(serialize_message(msg))
    assert np.array_equal(fields.linear + fields.angular, values, equal_nan=True)
    assert (fields.stamp_sec, fields.stamp_nanosec, fields.frame_id) == (sec, nanosec, frame)


@pytest.mark.parametrize("kind", ["scan", "array", "twist"])
def test_every_truncation_is_rejected(kind: str) -> None:
    msg, read = {
        "scan": (cv.encode_scan(np.ones(4), angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=2.0,
                                stamp_ns=5), cdr.read_laser_scan),
        "array": (cv.encode_step(cv.StepStatus("goal", 3, 9, 1.0, True, False, 5)), cdr.read_diagnostic_array),
        "twist": (cv.encode_command((1.0, 2.0, 3.0), 5), cdr.read_twist_stamped),
    }[kind]
    data = serialize_message(msg)
    read(data)
    for end in range(len(data)):
        with pytest.raises(cdr.MalformedMessageError):
            read(data[:end])


@given(arrays(np.float64, st.integers(1, 32), elements=st.floats(0.0, 5.0) | st.just(math.inf)),
       st.integers(0, cv.MAX_STAMP_NS), st.floats(-math.pi, math.pi), st.floats(0.0, 20.0))
def test_serialized_step_messages_equal_the_encoded_ones(ranges: np.ndarray, stamp_ns: int, bearing: float,
                                                          distance: float) -> None:
    angle_min, increment = cv.ring_angles(ranges.size)
    kw = dict(angle_min=angle_min, angle_increment=increment, range_min=0.1, range_max=4.0, stamp_ns=stamp_ns,
              scan_time=0.05)
    assert deserialize_message(cv.serialize_scan(ranges, **kw), LaserScan) == deserialize_message(
        serialize_message(cv.encode_scan(ranges, **kw)), LaserScan)
    goal = dict(range_max=11.3, stamp_ns=stamp_ns)
    assert deserialize_message(cv.serialize_goal(bearing, distance, **goal), LaserScan) == deserialize_message(
        serialize_message(cv.encode_goal(bearing, distance, **goal)), LaserScan)
    status = cv.StepStatus("running", 4, 7, -0.25, False, False, stamp_ns)
    assert deserialize_message(cv.serialize_step(status), DiagnosticArray) == cv.encode_step(status)
    assert cv.decode_step(cv.serialize_step(status)) == status
    assert deserialize_message(cv.serialize_command((bearing, distance, 0.5), stamp_ns), TwistStamped) == \
        cv.encode_command((bearing, distance, 0.5), stamp_ns)


def test_decoders_give_the_same_result_and_reasons_for_bytes_and_messages() -> None:
    scan = cv.encode_scan(np.array([1.0, math.nan, 9.0]), angle_min=0.0, angle_increment=0.5, range_min=0.0,
                          range_max=4.0, stamp_ns=3)
    for a, b in zip(cv.decode_scan(scan), cv.decode_scan(serialize_message(scan)), strict=True):
        assert np.array_equal(a, b)
    bad_scan = cv.encode_scan(np.ones(3), angle_min=0.0, angle_increment=0.5, range_min=0.0, range_max=4.0,
                              stamp_ns=3)
    bad_scan.angle_max = 3.0
    no_beam = LaserScan()
    bad_step = cv.encode_step(cv.StepStatus("running", 1, 2, 0.5, False, False, 0))
    bad_step.status[0].values[2].value = "nan"
    for decode, msg in ((cv.decode_scan, bad_scan), (cv.decode_goal, no_beam), (cv.decode_step, bad_step)):
        with pytest.raises(FuzzyQError) as from_message:
            decode(msg)
        with pytest.raises(FuzzyQError) as from_bytes:
            decode(serialize_message(msg))
        assert str(from_bytes.value) == str(from_message.value)

"""``/scan`` and ``/goal``: the ring of range readings and the goal, both as ``sensor_msgs/LaserScan``.

One decoder of a LaserScan, :func:`decode_laser_scan`, makes every scan a :class:`Scan`: any robot's ``/scan`` for
the policy node (any beam count, any angles) and, through :func:`decode_scan`, the simulator's ring for the learner
and the recording. It refuses what no LaserScan may be (no beams or too many, non-finite ``angle_min`` or
``angle_increment``, a zero increment with several beams, limits that are not ``0 <= range_min < range_max``) and
reads the beams by the one REP 117 rule of :func:`msg_tools.beams.read_beams` (``+inf``: no return, read as
``range_max``; ``-inf``: too close, read as ``range_min``; ``NaN`` and finite values outside the limits: not
measurements, never read as a distance). So ``Scan.ranges`` is always finite, in ``[range_min, range_max]``;
``returned`` says which beams saw something and ``measured`` which are measurements at all. :func:`decode_scan` adds
what the simulator's scan also is, and a robot's driver need not be: the expected beam count, an intensity count of
0 or K and an ``angle_max`` that is ``angle_min + (K-1)·angle_increment``.

The goal is a one-beam LaserScan: its angle is the bearing, its range the distance.
"""

from __future__ import annotations

import array
import functools
import math
from typing import Any, NamedTuple

import numpy as np
from builtin_interfaces.msg import Time
from numpy.typing import ArrayLike
from sensor_msgs.msg import LaserScan

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools import cdr
from msg_tools.beams import read_beams
from msg_tools.conversions.stamps import parts_to_ns, stamp_parts
from msg_tools.conversions.topics import ROBOT_FRAME

_ANGLE_TOLERANCE = 1e-4
MAX_BEAMS = 65_536
"""Most beams a scan may have (a 0.01° lidar has 36,000): a larger one is refused before its beams are read."""
MAX_RING_BEAMS = 4096
"""Most beams the simulator's ring scan has (the top of the sim's and the learner's ``num_rays`` range,
:mod:`msg_tools.parameters`): :func:`decode_scan` refuses a larger one from its count, before any check reads its
beams or a reader keeps it."""
_NO_INTENSITIES = np.zeros(0, dtype=np.float32)


class Scan(NamedTuple):
    """A decoded LaserScan (REP 117 rules in the module docstring).

    ``ranges`` (K,) float64 m, finite, in ``[range_min, range_max]`` (no return -> ``range_max``); ``returned``
    (K,) bool, True where the beam hit something; ``measured`` (K,) bool, False where the value is not a measurement
    (``NaN``, a finite value outside the limits); beam i points at ``angle_min + i * angle_increment`` (rad) in
    ``frame_id`` (the robot frame for the simulator's scans), stamped ``stamp_ns``.
    """

    ranges: np.ndarray
    returned: np.ndarray
    measured: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    stamp_ns: int
    frame_id: str
    scan_time: float = 0.0
    """Seconds between two scans as the sender declares it (the sim's ``control_period``; 0: not given)."""

    @property
    def angles(self) -> np.ndarray:
        """(K,) beam angles in rad, robot frame (read-only, shared by the scans of one geometry)."""
        return beam_angles(self.angle_min, self.angle_increment, len(self.ranges))


@functools.lru_cache(maxsize=16)
def beam_angles(angle_min: float, angle_increment: float, beams: int) -> np.ndarray:
    """(beams,) read-only angles ``angle_min + i * angle_increment`` (rad), cached per geometry (every scan of a
    sensor has the same one, so the learner does not rebuild them every step)."""
    angles = angle_min + angle_increment * np.arange(beams)
    angles.flags.writeable = False
    return angles


def ring_angles(beams: int) -> tuple[float, float]:
    """``(angle_min, angle_increment)`` of the contract's ring of ``beams`` rays: ``-pi`` and ``2 pi / beams``."""
    if beams < 1:
        raise FuzzyQError(f"a ring scan needs at least one beam, got {beams}")
    return -math.pi, 2.0 * math.pi / beams


def ring_scan_fields(ranges: ArrayLike, *, angle_min: float, angle_increment: float, range_min: float,
                     range_max: float, stamp_ns: int, scan_time: float = 0.0,
                     frame_id: str = ROBOT_FRAME) -> cdr.ScanFields:
    """The fields of the LaserScan of (K,) ranges in m (``+inf`` for no return, REP 117); ``angle_max`` follows
    from K. Non-1-D or empty ranges, or a stamp outside ``[0, MAX_STAMP_NS]`` -> FuzzyQError.

    :func:`encode_scan` and :func:`serialize_scan` take these arguments and differ only in the form they return.
    """
    values = np.asarray(ranges, dtype=np.float32)
    if values.ndim != 1 or values.size == 0:
        raise FuzzyQError(f"scan ranges must be a non-empty 1-D array, got shape {values.shape}")
    angle_max = angle_min + angle_increment * (values.size - 1)
    return cdr.ScanFields(*stamp_parts(stamp_ns), frame_id, angle_min, angle_max, angle_increment, 0.0, scan_time,
                          range_min, range_max, values, _NO_INTENSITIES)


def scan_message(fields: cdr.ScanFields) -> LaserScan:
    """The LaserScan of ``fields`` (the inverse of :func:`scan_fields` for a message)."""
    msg = LaserScan()
    msg.header.stamp = Time(sec=fields.stamp_sec, nanosec=fields.stamp_nanosec)
    msg.header.frame_id = fields.frame_id
    msg.angle_min = float(fields.angle_min)
    msg.angle_max = float(fields.angle_max)
    msg.angle_increment = float(fields.angle_increment)
    msg.time_increment = float(fields.time_increment)
    msg.scan_time = float(fields.scan_time)
    msg.range_min = float(fields.range_min)
    msg.range_max = float(fields.range_max)
    msg.ranges = array.array("f", np.asarray(fields.ranges, dtype=np.float32).tobytes())
    msg.intensities = array.array("f", np.asarray(fields.intensities, dtype=np.float32).tobytes())
    return msg


def encode_scan(ranges: ArrayLike, **geometry: Any) -> LaserScan:
    """The LaserScan of :func:`ring_scan_fields` (same arguments)."""
    return scan_message(ring_scan_fields(ranges, **geometry))


def serialize_scan(ranges: ArrayLike, **geometry: Any) -> bytes:
    """The serialized LaserScan that :func:`encode_scan` builds from the same arguments."""
    return cdr.laser_scan(ring_scan_fields(ranges, **geometry))


def scan_fields(msg: LaserScan | bytes | cdr.ScanFields) -> cdr.ScanFields:
    """The fields of a LaserScan, from the message, its serialized form or the fields themselves (malformed bytes,
    any other type -> FuzzyQError)."""
    if isinstance(msg, cdr.ScanFields):
        return msg
    if isinstance(msg, bytes):
        return cdr.read_laser_scan(msg)
    if not isinstance(msg, LaserScan):
        raise FuzzyQError(f"expected a sensor_msgs/LaserScan, got {type(msg).__name__}")
    stamp = msg.header.stamp
    return cdr.ScanFields(stamp.sec, stamp.nanosec, msg.header.frame_id, msg.angle_min, msg.angle_max,
                          msg.angle_increment, msg.time_increment, msg.scan_time, msg.range_min, msg.range_max,
                          np.frombuffer(msg.ranges, dtype=np.float32),
                          np.frombuffer(msg.intensities, dtype=np.float32))


def decode_laser_scan(msg: LaserScan | bytes | cdr.ScanFields) -> Scan:
    """Any LaserScan (message, serialized, or its :func:`scan_fields`) as a :class:`Scan`: the checks every
    LaserScan must pass and the REP 117 beam rule (module docstring), for any beam count and angles; ``angle_max``
    and the intensities are not read. Not a LaserScan, no beams or more than :data:`MAX_BEAMS`, non-finite
    ``angle_min`` or ``angle_increment``, a zero increment with several beams, limits that are not
    ``0 <= range_min < range_max`` (finite) -> FuzzyQError."""
    fields = scan_fields(msg)
    beams = fields.ranges.size
    if beams == 0:
        raise FuzzyQError("scan has no beams")
    if beams > MAX_BEAMS:
        raise FuzzyQError(f"scan has {beams} beams, expected at most {MAX_BEAMS}")
    angle_min, increment = float(fields.angle_min), float(fields.angle_increment)
    if not (math.isfinite(angle_min) and math.isfinite(increment)):
        raise FuzzyQError(f"scan angles must be finite, got angle_min {angle_min}, angle_increment {increment}")
    if beams > 1 and increment == 0.0:
        raise FuzzyQError(f"scan of {beams} beams has angle_increment 0")
    range_min, range_max = float(fields.range_min), float(fields.range_max)
    if not (math.isfinite(range_min) and math.isfinite(range_max) and 0.0 <= range_min < range_max):
        raise FuzzyQError(f"scan limits must satisfy 0 <= range_min < range_max (finite), got {range_min}, {range_max}")
    readings = read_beams(fields.ranges, range_min, range_max)
    scan_time = float(fields.scan_time)
    return Scan(*readings, angle_min, increment, range_min, range_max,
                parts_to_ns(fields.stamp_sec, fields.stamp_nanosec), fields.frame_id,
                scan_time if math.isfinite(scan_time) else 0.0)


def decode_scan(msg: LaserScan | bytes | cdr.ScanFields, expected_beams: int | None = None) -> Scan:
    """The simulator's ring scan (message, serialized, or its :func:`scan_fields`) as a :class:`Scan`:
    :func:`decode_laser_scan` after the checks of a scan the simulator sent (module docstring). More than
    :data:`MAX_RING_BEAMS` beams, a beam count other than ``expected_beams`` (when given), an intensity count other
    than 0 or K, a non-finite ``angle_max`` or one that is not ``angle_min + (K-1)·angle_increment`` (within 1e-4
    rad), or what :func:`decode_laser_scan` refuses -> FuzzyQError."""
    fields = scan_fields(msg)
    beams = fields.ranges.size
    if beams > MAX_RING_BEAMS:
        raise FuzzyQError(f"scan has {beams} beams, the simulator's ring scan at most {MAX_RING_BEAMS}")
    if expected_beams is not None and beams != expected_beams:
        raise FuzzyQError(f"scan has {beams} beams, expected {expected_beams}")
    if fields.intensities.size not in (0, beams):
        raise FuzzyQError(f"scan has {fields.intensities.size} intensities for {beams} beams (must be 0 or equal)")
    angle_min, angle_max, increment = fields.angle_min, fields.angle_max, fields.angle_increment
    if not (math.isfinite(angle_min) and math.isfinite(angle_max) and math.isfinite(increment)):
        raise FuzzyQError(f"scan angles must be finite, got min {angle_min}, max {angle_max}, increment {increment}")
    if abs(angle_min + increment * (beams - 1) - angle_max) > _ANGLE_TOLERANCE:
        raise FuzzyQError(
            f"scan angle_max {angle_max} != angle_min {angle_min} + {beams - 1} * angle_increment {increment}"
        )
    return decode_laser_scan(fields)


class Goal(NamedTuple):
    """The goal in the robot frame: ``bearing`` rad in [-pi, pi), ``distance`` m >= 0."""

    bearing: float
    distance: float
    stamp_ns: int


def _goal_scan(bearing: float, distance: float, range_max: float, stamp_ns: int, frame_id: str) -> cdr.ScanFields:
    """The fields of the one-beam goal scan :func:`encode_goal` and :func:`serialize_goal` describe (checked)."""
    if not (math.isfinite(bearing) and math.isfinite(distance) and distance >= 0.0):
        raise FuzzyQError(f"goal bearing must be finite and distance finite >= 0, got {bearing}, {distance}")
    bearing = float(bearing)
    return cdr.ScanFields(*stamp_parts(stamp_ns), frame_id, bearing, bearing, 0.0, 0.0, 0.0, 0.0, range_max,
                          np.array((distance,), dtype=np.float32), _NO_INTENSITIES)


def encode_goal(
    bearing: float, distance: float, *, range_max: float, stamp_ns: int, frame_id: str = ROBOT_FRAME
) -> LaserScan:
    """The goal as a one-beam LaserScan: ``angle_min = angle_max = bearing``, ``ranges[0] = distance``."""
    return scan_message(_goal_scan(bearing, distance, range_max, stamp_ns, frame_id))


def serialize_goal(
    bearing: float, distance: float, *, range_max: float, stamp_ns: int, frame_id: str = ROBOT_FRAME
) -> bytes:
    """The serialized LaserScan that :func:`encode_goal` builds from the same arguments."""
    return cdr.laser_scan(_goal_scan(bearing, distance, range_max, stamp_ns, frame_id))


def decode_goal(msg: LaserScan | bytes | cdr.ScanFields) -> Goal:
    """A one-beam goal LaserScan (message, serialized, or its :func:`scan_fields`) as a :class:`Goal`; no beam,
    several beams, non-finite -> FuzzyQError."""
    fields = scan_fields(msg)
    if fields.ranges.size != 1:
        raise FuzzyQError(f"goal message must have exactly one beam, got {fields.ranges.size}")
    bearing, distance = fields.angle_min, float(fields.ranges[0])
    if not math.isfinite(bearing) or fields.angle_max != bearing or fields.angle_increment != 0.0:
        raise FuzzyQError(
            f"goal bearing must be finite with angle_max = angle_min and angle_increment 0, got "
            f"{bearing}, {fields.angle_max}, {fields.angle_increment}"
        )
    if not (math.isfinite(distance) and distance >= 0.0):
        raise FuzzyQError(f"goal distance must be finite and >= 0, got {distance}")
    return Goal(bearing, distance, parts_to_ns(fields.stamp_sec, fields.stamp_nanosec))

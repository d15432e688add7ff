"""The learner's inputs of one step, decoded and checked: a message that does not decode is *malformed*; one that
decodes but cannot be used raises :class:`UnusableMessageError` with the reason it is counted under."""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import LaserScan

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.agent import TaskObservation
from fuzzy_q_ros.task import REWARD_LIMIT
from msg_tools import cdr
from msg_tools import conversions as cv
from msg_tools.beams import read_beams

_STAMP = struct.Struct("<iI")
_STAMP_OFFSET = len(cdr.HEADER_LE)
_GEOMETRY_OFFSET = _STAMP_OFFSET + _STAMP.size


@dataclass(slots=True)
class PendingStep:
    """The messages of one step that have arrived so far, and the agent's observation of it once its scan and
    goal are in (made from the agent's state ``observed_from``, so it is used only if no step came between)."""

    scan: cv.Scan | None = None
    goal: cv.Goal | None = None
    status: cv.StepStatus | None = None
    observed_from: np.ndarray | None = None
    observation: TaskObservation | None = None


class UnusableMessageError(FuzzyQError):
    """A message that decodes but cannot be used, with the ``reason`` it is counted under."""

    def __init__(self, reason: str, detail: object) -> None:
        super().__init__(str(detail))
        self.reason = reason


def decode_goal(msg: LaserScan | bytes) -> cv.Goal:
    """A ``/goal`` with its one beam (a goal with none is rejected as ``no beam``)."""
    fields = cv.scan_fields(msg)
    try:
        return cv.decode_goal(fields)
    except FuzzyQError as error:
        if fields.ranges.size == 0:
            raise UnusableMessageError("no beam", error) from None
        raise


def decode_status(msg: DiagnosticArray | bytes) -> cv.StepStatus:
    """A ``/fuzzy_q/step`` whose reward is within :data:`~fuzzy_q_ros.task.REWARD_LIMIT` in magnitude (beyond
    it: ``reward out of range``; no world of a valid configuration gives one, and eq. 7 would carry it into Q)."""
    status = cv.decode_step(msg)
    if abs(status.reward) > REWARD_LIMIT:
        raise UnusableMessageError("reward out of range", f"|reward| {status.reward!r} > {REWARD_LIMIT}")
    return status


def decode_scan(msg: LaserScan | bytes, beams: int) -> cv.Scan:
    """A ``/scan`` of ``beams`` beams, each a measurement (``wrong length``, ``not a measurement``).

    The beams are read by the REP 117 rule every decoder shares (:func:`msg_tools.beams.read_beams`). Refusing a
    scan with a beam that is not a measurement (``NaN``, a finite value outside the limits) is a check of the message,
    not a second beam rule: the lockstep simulator measures every beam, so such a scan is not the one its world
    saw, and the state of the step cannot be built without guessing that beam; the step is counted and skipped."""
    fields = cv.scan_fields(msg)
    if fields.ranges.size != beams:
        raise UnusableMessageError("wrong length", f"{fields.ranges.size} beams, expected {beams}")
    return _measured(cv.decode_scan(fields))


def _measured(scan: cv.Scan) -> cv.Scan:
    """``scan`` if every beam is a measurement, else ``not a measurement``."""
    if not scan.measured.all():
        raise UnusableMessageError("not a measurement", f"beams {np.flatnonzero(~scan.measured).tolist()} are NaN "
                                                        "or outside the scan's limits")
    return scan


class ScanDecoder:
    """:func:`decode_scan` for one sender's ring, doing per scan only the work of what changes from scan to scan.

    The serialized scans of one simulator differ only in their stamp and ranges: everything between the stamp and
    the ranges (frame, angles, limits, beam count) and what follows them (no intensities) is the same bytes every
    step. So when a scan's bytes are those of the last scan decoded in full at all of those places (one comparison
    of some 60 bytes), the checks of those fields passed already and give the same result: only the stamp is read
    and the ranges by :func:`~msg_tools.beams.read_beams`, and the :class:`~msg_tools.conversions.Scan` is that of
    the full decoder. Any other scan (a message, another geometry, intensities, big-endian bytes) is decoded in full
    and, if it is accepted, becomes the reference."""

    __slots__ = ("_beams", "_geometry", "_ranges_at", "_reference", "_size", "_tail")

    def __init__(self, beams: int) -> None:
        self._beams = beams
        self._reference: cv.Scan | None = None
        self._geometry = self._tail = b""
        self._size = self._ranges_at = 0

    def __call__(self, msg: LaserScan | bytes) -> cv.Scan:
        reference = self._reference
        if (reference is not None and isinstance(msg, bytes) and len(msg) == self._size
                and msg[:_STAMP_OFFSET] == cdr.HEADER_LE
                and msg[_GEOMETRY_OFFSET:self._ranges_at] == self._geometry
                and msg[self._ranges_at + 4 * self._beams:] == self._tail):
            sec, nanosec = _STAMP.unpack_from(msg, _STAMP_OFFSET)
            ranges = np.frombuffer(msg, dtype="<f4", count=self._beams, offset=self._ranges_at)
            readings = read_beams(ranges, reference.range_min, reference.range_max)
            return _measured(reference._replace(ranges=readings.ranges, returned=readings.returned,
                                                measured=readings.measured,
                                                stamp_ns=cv.parts_to_ns(sec, nanosec)))
        scan = decode_scan(msg, self._beams)
        if isinstance(msg, bytes) and msg[:_STAMP_OFFSET] == cdr.HEADER_LE and scan.ranges.size == self._beams:
            fields = cdr.read_laser_scan(msg)
            if fields.intensities.size == 0:
                self._size = len(msg)
                self._ranges_at = len(msg) - 4 - 4 * self._beams
                self._geometry = msg[_GEOMETRY_OFFSET:self._ranges_at]
                self._tail = msg[self._ranges_at + 4 * self._beams:]
                self._reference = scan
        return scan

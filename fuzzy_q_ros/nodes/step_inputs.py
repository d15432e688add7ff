"""The learner's inputs of one step, decoded and checked: a message that does not decode is *malformed*; one that
decodes but cannot be used raises :class:`UnusableMessageError` with the reason it is counted under."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import LaserScan

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.agent import TaskObservation
from fuzzy_q_ros.task import REWARD_LIMIT
from msg_tools import conversions as cv


@dataclass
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
    scan = cv.decode_scan(fields)
    if not scan.measured.all():
        raise UnusableMessageError("not a measurement", f"beams {np.flatnonzero(~scan.measured).tolist()} are NaN "
                                                        "or outside the scan's limits")
    return scan

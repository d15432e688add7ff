"""Hostile sizes cost O(1) to refuse: a ``/fuzzy_q/step`` array of 30,000 statuses (960 KB; twenty of them once
stalled training for ~10 s, 0.66 s of learner CPU each) and a step status of 30,000 values are refused from their
serialized counts before any status or value is read; a ``/fuzzy_q/scan_sampled`` of 10^6 beams (once accepted by
the monitor, 440 MB RSS) or of more beams than the simulator's ring scan has is refused from its beam count."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools import cdr
from msg_tools import conversions as cv

pytestmark = pytest.mark.ros

STEP = cv.StepStatus("running", 3, 7, -0.5, False, False, 1_000_000)
STEP_VALUES = (("episode", "3"), ("step", "7"), ("reward", "-0.5"), ("terminated", "0"), ("truncated", "0"))


def seconds(call: Callable[[], object], repeat: int = 5) -> float:
    """The fastest of ``repeat`` timed calls of ``call``, which must raise FuzzyQError or return."""
    best = float("inf")
    for _ in range(repeat):
        started = time.perf_counter()
        with contextlib.suppress(FuzzyQError):
            call()
        best = min(best, time.perf_counter() - started)
    return best


def test_a_huge_step_array_is_refused_from_its_count() -> None:
    statuses = tuple(cdr.StatusFields(0, cv.STEP_STATUS_NAME, "running", "", STEP_VALUES) for _ in range(30_000))
    hostile = cdr.diagnostic_array(0, 1_000_000, "", statuses)
    assert len(hostile) > 900_000
    with pytest.raises(FuzzyQError, match="30000 statuses"):
        cv.decode_step(hostile)
    normal = cv.serialize_step(STEP)
    assert cv.decode_step(normal) == STEP
    assert seconds(lambda: cv.decode_step(hostile)) < 20 * seconds(lambda: cv.decode_step(normal)) + 1e-3


def test_a_step_status_of_huge_values_is_refused_from_its_count() -> None:
    values = STEP_VALUES + tuple((f"k{i}", "0") for i in range(30_000))
    hostile = cdr.diagnostic_array(0, 1_000_000, "", (cdr.StatusFields(0, cv.STEP_STATUS_NAME, "running", "",
                                                                        values),))
    with pytest.raises(FuzzyQError, match="30005 values"):
        cv.decode_step(hostile)
    message = cv.encode_step(STEP)
    message.status[0].values = [*message.status[0].values, *message.status[0].values[:1]]
    with pytest.raises(FuzzyQError, match="got 6 values"):
        cv.decode_step(message)
    assert seconds(lambda: cv.decode_step(hostile)) < 20 * seconds(lambda: cv.decode_step(cv.serialize_step(STEP))) \
        + 1e-3


@pytest.mark.parametrize("beams", [cv.MAX_RING_BEAMS + 1, 1_000_000])
def test_a_sampled_scan_of_more_beams_than_the_ring_has_is_refused_from_its_count(beams: int) -> None:
    increment = 2 * np.pi / beams
    hostile = cv.serialize_scan(np.full(beams, 1.0), angle_min=-np.pi, angle_increment=increment, range_min=0.0,
                                range_max=3.5, stamp_ns=5)
    with pytest.raises(FuzzyQError, match=f"scan has {beams} beams, the simulator's ring scan at most"):
        cv.decode_scan(hostile)
    ring = cv.serialize_scan(np.full(cv.MAX_RING_BEAMS, 1.0), angle_min=-np.pi,
                             angle_increment=2 * np.pi / cv.MAX_RING_BEAMS, range_min=0.0, range_max=3.5, stamp_ns=5)
    assert cv.decode_scan(ring).ranges.size == cv.MAX_RING_BEAMS


def test_the_monitor_refuses_a_million_beam_scan_without_decoding_it(ros_context: object, tmp_path: Path) -> None:
    """The monitor's /fuzzy_q/scan_sampled subscription takes the serialized message: the count is read first."""
    from rclpy.parameter import Parameter

    from fuzzy_q_ros.nodes.monitor_node import MonitorNode

    node = MonitorNode(context=ros_context, parameter_overrides=[
        Parameter("recording_path", value=str(tmp_path / "m.rrd"))])
    try:
        hostile = cv.serialize_scan(np.full(1_000_000, 1.0), angle_min=-np.pi, angle_increment=2 * np.pi / 1e6,
                                    range_min=0.0, range_max=3.5, stamp_ns=5)
        node.on_scan(hostile)
        assert node.accepted[cv.SCAN_SAMPLED_TOPIC] == 0 and node.scans.at(5) is None
        node.on_scan(cv.serialize_scan(np.full(16, 1.0), angle_min=-np.pi, angle_increment=np.pi / 8, range_min=0.0,
                                       range_max=3.5, stamp_ns=6))
        assert node.accepted[cv.SCAN_SAMPLED_TOPIC] == 1
    finally:
        node.destroy_node()

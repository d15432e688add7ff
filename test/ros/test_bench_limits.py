"""`bench graph`'s bare rclpy limits run: the ping-pong and the same-messages lockstep each answer every round trip
(no timing is asserted)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fuzzy_q_ros.benchmarks import graph
from msg_tools import conversions as cv


@pytest.mark.parametrize("kind", ["pingpong", "lockstep"])
def test_limit_answers_every_roundtrip(kind: str, tmp_path: Path) -> None:
    rate = graph.pingpong(50, tmp_path, kind=kind)
    assert math.isfinite(rate) and rate > 0


def test_step_messages_are_the_sims() -> None:
    scan, goal, step = graph.step_messages()
    assert cv.decode_scan(scan, 16).ranges.size == 16
    assert cv.decode_goal(goal).distance == 1.5
    assert cv.decode_step(step).outcome == "running"

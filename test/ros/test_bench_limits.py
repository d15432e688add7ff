"""`bench graph`'s bare rclpy limits run: the ping-pong and the same-messages lockstep each answer every round trip
(no timing is asserted)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fuzzy_q_ros.benchmarks import graph


@pytest.mark.parametrize("kind", ["pingpong", "lockstep"])
def test_limit_answers_every_roundtrip(kind: str, tmp_path: Path) -> None:
    rate = graph.pingpong(50, tmp_path, kind=kind)
    assert math.isfinite(rate) and rate > 0


def test_step_messages_are_the_sims() -> None:
    scan, goal, step = graph.step_messages()
    assert len(scan.ranges) == 16 and len(goal.ranges) == 1
    assert step.status[0].name == "sim_node/step" and len(step.status[0].values) == 5

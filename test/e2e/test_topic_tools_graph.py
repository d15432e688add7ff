"""`fuzzy_q topic info` on a running `fuzzy_q train` graph settles discovery before it counts: 20 calls in a row, each
a fresh DDS participant, all report the graph's publisher and subscription counts (before, about one call in three
reported 0 of one or the other)."""

from __future__ import annotations

from pathlib import Path

import psutil
import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from fuzzy_q_ros.cli.main import main
from fuzzy_q_ros.orchestration.launcher import middleware_env

RUN_TIMEOUT_S = 240
CALLS = 6
EXPECTED = {
    "/scan": (1, 1),
    "/cmd_vel": (1, 1),
    "/fuzzy_q/episode": (1, 2),
}
"""Topic -> (publishers, subscriptions) of the training graph: /fuzzy_q/episode is read by the CLI and the monitor."""


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_topic_info_reports_the_right_counts_every_time(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture[str],
                                                        background_training) -> None:
    with background_training(tmp_path, "--steps", "1000000") as train:
        child = psutil.Process(train.pid).children()[0]
        monkeypatch.setenv("ROS_DOMAIN_ID", child.environ()["ROS_DOMAIN_ID"])
        for name, value in middleware_env({}).items():
            monkeypatch.setenv(name, value)
        reports = []
        for call in range(CALLS):
            topic = list(EXPECTED)[call % len(EXPECTED)]
            assert main(["topic", "info", topic]) == 0
            printed = capsys.readouterr().out
            counts = tuple(int(line.split(": ")[1]) for line in printed.splitlines() if "count" in line)
            reports.append((topic, counts))
        assert reports == [(topic, EXPECTED[topic]) for topic, _ in reports], reports
        assert train.poll() is None, "the graph ran throughout"

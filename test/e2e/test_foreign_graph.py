"""Another graph on the domain `fuzzy_q train` picked: a process it did not start publishes statuses under the
graph's node names on ``/diagnostics`` (negative and inflated counters, an array of 5,000 statuses) for the whole
run. None of them reaches a counter of the summary; each is counted in ``ignored_messages``."""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

import psutil
import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from fuzzy_q_ros.orchestration.launcher import NODE_MODULES

STEPS = 3000
RUN_TIMEOUT_S = 180


def domain_of(train: psutil.Popen, timeout: float = 60.0) -> int:
    """The ROS_DOMAIN_ID of the graph ``train`` started (read from its monitor's environment)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for child in psutil.Process(train.pid).children():
            if NODE_MODULES["monitor_node"] in child.cmdline():
                return int(child.environ()["ROS_DOMAIN_ID"])
        time.sleep(0.1)
    raise AssertionError("the monitor did not start")


class ForgedStatuses:
    """On ``/diagnostics`` of ``domain`` at 20 Hz until stopped: ``sim_node`` with ``steps: -5``, ``sim_node`` with
    ``commands: 9`` and plausible-looking steps, ``learner_node`` past its budget, and once a second one array of
    5,000 ``monitor_node`` statuses."""

    def __init__(self, domain: int) -> None:
        self.domain = domain
        self.stop = threading.Event()
        self.sent = 0

    def __enter__(self) -> ForgedStatuses:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        def status(name: str, **values: int) -> DiagnosticStatus:
            return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node("sim_node", context=self.context)
        publisher = self.node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        small = [DiagnosticArray(status=[status("sim_node", steps=-5)]),
                 DiagnosticArray(status=[status("sim_node", commands=9, steps=10**9)]),
                 DiagnosticArray(status=[status("learner_node", transitions=10**9, budget_reached=1)])]
        flood = DiagnosticArray(status=[status("monitor_node", **{"rejected /scan": 10**6})] * 5000)

        def publish() -> None:
            tick = 0
            while not self.stop.wait(0.05):
                for message in small:
                    publisher.publish(message)
                if tick % 20 == 0:
                    publisher.publish(flood)
                tick += 1
                self.sent += 1

        self.thread = threading.Thread(target=publish, daemon=True)
        self.thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        import rclpy

        self.stop.set()
        self.thread.join()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_statuses_of_another_graph_under_our_names_reach_no_counter(
        tmp_path: Path, fuzzy_q_background: Callable[..., psutil.Popen]) -> None:
    train = fuzzy_q_background("train", "--out", tmp_path, "--steps", STEPS, "--seed", 3, "--eval-episodes", 0,
                               "--json")
    with ForgedStatuses(domain_of(train)) as forger:
        stdout, stderr = train.communicate(timeout=RUN_TIMEOUT_S)
    assert train.returncode == 0, stderr[-3000:]
    assert forger.sent > 20, "the forger published during the run"
    summary = json.loads(stdout.strip().splitlines()[-1])
    sim, learner, monitor = (summary["counters"][name] for name in ("sim_node", "learner_node", "monitor_node"))
    assert summary["transitions_match"] is True
    assert sim["steps"] == learner["transitions"] >= STEPS
    assert sim["commands"] >= sim["steps"], sim
    assert monitor.get("rejected /scan", 0) < 10**6, monitor
    assert all(value >= 0 for counters in summary["counters"].values() for value in counters.values())
    ignored = summary["ignored_messages"]
    assert ignored.get("/diagnostics: foreign status", 0) >= 3, ignored
    assert ignored.get("/diagnostics: malformed or oversized array", 0) >= 1, ignored
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["counters"] == summary["counters"]

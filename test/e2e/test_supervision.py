"""Supervision of `fuzzy_q train` on the real graph: kill -9 of each node in turn during a run (the monitor is
restarted into a new recording and training completes; the sim or the learner is restarted from the checkpoint with
``--restarts``), SIGINT and SIGTERM (summary.json with the status, exit codes 130 and 143), a dead node without
``--restarts`` (exit 2, status failed), and a foreign DiagnosticArray on the run's domain, which is ignored."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import psutil
import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from fuzzy_q_ros.core.checkpoint import load_learner
from fuzzy_q_ros.orchestration.launcher import NODE_MODULES

RERUN = str(Path(sys.executable).with_name("rerun"))
RUN_TIMEOUT_S = 180
STEPS = 4000
"""A few seconds of training at the lockstep rate of a 2-core machine: long enough to kill a node in the middle."""


StartTrain = Callable[..., subprocess.Popen[str]]


@pytest.fixture
def start_train(fuzzy_q_background: Callable[..., subprocess.Popen[str]]) -> StartTrain:
    """``start_train(OUT, ARGS…)``: `fuzzy_q train` with a short budget and a checkpoint every 0.5 s, running in the
    background (stdout and stderr piped), so that each test names only what it does to the run."""
    def start(out: Path, *args: str) -> subprocess.Popen[str]:
        return fuzzy_q_background("train", "--out", out, "--steps", str(STEPS), "--seed", "5", "--eval-episodes", "0",
                                  "--checkpoint-seconds", "0.5", "--json", *args)
    return start


def node_process(train: subprocess.Popen, name: str, timeout: float = 60.0) -> psutil.Process:
    """The process of node ``name`` started by ``train``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for child in psutil.Process(train.pid).children():
            if NODE_MODULES[name] in child.cmdline():
                return child
        time.sleep(0.1)
    raise AssertionError(f"{name} did not start")


def wait_for_checkpoint(out: Path, train: subprocess.Popen, timeout: float = 90.0) -> None:
    """Wait until the run's learner wrote its first checkpoint (training is under way)."""
    deadline = time.monotonic() + timeout
    while not (out / "checkpoint.npz").is_file():
        assert train.poll() is None, train.communicate()[1][-3000:]
        assert time.monotonic() < deadline, "no checkpoint was written"
        time.sleep(0.05)


def finish(train: subprocess.Popen) -> tuple[int, dict, str]:
    """Wait for the run: its exit code, the summary it printed, its stderr."""
    stdout, stderr = train.communicate(timeout=RUN_TIMEOUT_S)
    lines = stdout.strip().splitlines()
    assert len(lines) == 1, (stdout, stderr[-3000:])
    return train.returncode, json.loads(lines[0]), stderr


def verify_recording(path: Path) -> None:
    verify = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, (path, verify.stderr[-2000:])


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_a_killed_monitor_is_restarted_into_a_new_recording_and_foreign_diagnostics_are_ignored(
        tmp_path: Path, start_train: StartTrain) -> None:
    train = start_train(tmp_path, "--live-viewer")
    monitor = node_process(train, "monitor_node")
    domain = int(monitor.environ()["ROS_DOMAIN_ID"])
    wait_for_checkpoint(tmp_path, train)
    viewers = monitor.children()
    assert viewers, "the live viewer runs beside the monitor"
    with ForeignDiagnostics(domain):
        monitor.send_signal(signal.SIGKILL)
        code, summary, stderr = finish(train)
    assert not [viewer for viewer in viewers if viewer.is_running() and viewer.status() != psutil.STATUS_ZOMBIE], \
        "the killed monitor's web viewer was stopped"
    assert code == 0, stderr[-3000:]
    assert summary["status"] == "complete"
    assert "monitor_node died (killed by SIGKILL)" in stderr
    death, repair = summary["restarts"]
    assert death["node"] == "monitor_node" and death["ended"] == "killed by SIGKILL"
    assert repair == {"node": "monitor_node", "recording": "fuzzy_q.rrd",
                      "action": "fuzzy_q.rrd repaired (its complete chunks rewritten with a footer)"}
    assert summary["transitions_match"] is True
    assert summary["totals"]["steps"] >= STEPS
    assert summary["files"]["recordings"] == ["fuzzy_q.rrd", "fuzzy_q.1.rrd"]
    for name in summary["files"]["recordings"]:
        verify_recording(tmp_path / name)
    assert summary["ignored_messages"].get("/diagnostics: foreign status", 0) > 0, summary["ignored_messages"]


class ForeignDiagnostics:
    """A battery status ("12.6 V") on ``/diagnostics`` of ``domain`` at 20 Hz from this process, while the block
    runs (loopback discovery only)."""

    def __init__(self, domain: int) -> None:
        self.domain = domain

    def __enter__(self) -> ForeignDiagnostics:
        import threading

        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node("battery", context=self.context)
        publisher = self.node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        message = DiagnosticArray(status=[DiagnosticStatus(name="battery", message="ok", values=[
            KeyValue(key="voltage", value="12.6 V")])])
        self.stop = threading.Event()

        def publish() -> None:
            while not self.stop.wait(0.05):
                publisher.publish(message)

        self.thread = threading.Thread(target=publish, daemon=True)
        self.thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop.set()
        self.thread.join()
        self.node.destroy_node()
        import rclpy

        rclpy.try_shutdown(context=self.context)


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
@pytest.mark.parametrize("victim", ["learner_node", "sim_node"])
def test_a_killed_sim_or_learner_is_restarted_from_the_checkpoint(victim: str, tmp_path: Path,
                                                                  start_train: StartTrain) -> None:
    train = start_train(tmp_path, "--restarts", "2")
    process = node_process(train, victim)
    wait_for_checkpoint(tmp_path, train)
    process.send_signal(signal.SIGKILL)
    code, summary, stderr = finish(train)
    assert code == 0, stderr[-3000:]
    assert summary["status"] == "complete"
    [event] = summary["restarts"]
    assert event["node"] == victim and event["ended"] == "killed by SIGKILL" and event["restart"] == 1
    assert event["global_step"] > 0, "the restart resumed from a checkpoint, not from scratch"
    assert summary["segments"] == 2
    assert summary["transitions_match"] is True
    learner = summary["counters"]["learner_node"]
    assert learner["global_step"] == event["global_step"] + learner["transitions"]
    assert summary["totals"]["steps"] == learner["global_step"] >= STEPS
    assert load_learner(tmp_path / "checkpoint.npz").global_step == learner["global_step"]
    curve = json.loads((tmp_path / "summary.json").read_text())["curve"]
    assert [point["global_step"] for point in curve] == sorted(point["global_step"] for point in curve)
    assert {point["segment"] for point in curve} <= {0, 1} and curve[-1]["segment"] == 1
    verify_recording(tmp_path / "fuzzy_q.rrd")


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_a_killed_learner_without_restarts_fails_with_exit_2_and_a_summary(tmp_path: Path,
                                                                           start_train: StartTrain) -> None:
    train = start_train(tmp_path)
    learner = node_process(train, "learner_node")
    wait_for_checkpoint(tmp_path, train)
    learner.send_signal(signal.SIGKILL)
    code, summary, stderr = finish(train)
    assert code == 2
    assert "learner_node ended while the graph was running (killed by SIGKILL)" in stderr
    assert "Traceback" not in stderr
    assert summary["status"] == "failed" and "learner_node" in summary["error"]
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
@pytest.mark.parametrize(("signum", "status", "exit_code"), [
    (signal.SIGINT, "interrupted", 130),
    (signal.SIGTERM, "terminated", 143),
])
def test_a_signal_stops_the_run_with_a_summary_and_the_conventional_exit_code(
        signum: int, status: str, exit_code: int, tmp_path: Path, start_train: StartTrain) -> None:
    train = start_train(tmp_path)
    wait_for_checkpoint(tmp_path, train)
    time.sleep(1.5)
    nodes = psutil.Process(train.pid).children()
    train.send_signal(signum)
    code, summary, stderr = finish(train)
    assert code == exit_code, stderr[-3000:]
    assert summary["status"] == status
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == status
    assert summary["counters"]["learner_node"]["transitions"] > 0
    assert not [node for node in nodes if node.is_running() and node.status() != psutil.STATUS_ZOMBIE], \
        "every node was stopped"
    load_learner(tmp_path / "checkpoint.npz")


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S)
def test_a_node_that_refuses_its_parameters_is_not_restarted(tmp_path: Path) -> None:
    from fuzzy_q_ros.orchestration.graph_run import run_graph
    from fuzzy_q_ros.orchestration.launcher import NodeExitedError

    parameters = {"monitor_node": {"recording_path": str(tmp_path / "m.rrd"), "web_viewer_port": 70000},
                  "sim_node": {"mode": "lockstep"}, "learner_node": {"checkpoint_out": "", "max_episodes": 1}}
    began = time.monotonic()
    with pytest.raises(NodeExitedError, match=r"^monitor_node refused its configuration \(exit code 2\)"):
        run_graph(tmp_path, parameters, restarts=3)
    assert time.monotonic() - began < 30, "no restarts, no wait for the stall time-out"

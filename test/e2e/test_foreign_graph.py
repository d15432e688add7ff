"""Another graph on the domain `fuzzy_q train` picked: a process it did not start publishes statuses under the
graph's node names on ``/diagnostics`` (negative and inflated counters, an array of 5,000 statuses) for the whole
run. None of them reaches a counter of the summary; each is counted in ``ignored_messages``. A node already on the
domain before the start (it takes no domain lock) makes the run move to another free domain, or with ``--domain``
refuse to start."""

from __future__ import annotations

import contextlib
import json
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import psutil
import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from fuzzy_q_ros.benchmarks._hostile import ForgedStatuses
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.orchestration.launcher import NODE_MODULES
from fuzzy_q_ros.orchestration.private_node import DISCOVERY_WAIT_VARIABLE
from fuzzy_q_ros.orchestration.ros_domain import DomainLease, lock_path, reserve_domain

STEPS = 3000
RUN_TIMEOUT_S = 180
SHORT_STEPS = 300
"""The budget of a run that only has to start, on whichever domain it ends up."""
REFUSAL_S = 20.0
"""Wall time within which a refused start ends (the CLI's start-up and one discovery wait)."""


@pytest.fixture
def real_discovery_wait(monkeypatch: pytest.MonkeyPatch) -> None:
    """The domain tests put a foreign node on a domain: their trainings look for it as long as a user's do."""
    monkeypatch.delenv(DISCOVERY_WAIT_VARIABLE, raising=False)


def domain_of(train: psutil.Popen, timeout: float = 60.0) -> int:
    """The ROS_DOMAIN_ID of the graph ``train`` started (read from its monitor's environment)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for child in psutil.Process(train.pid).children():
            if NODE_MODULES["monitor_node"] in child.cmdline():
                return int(child.environ()["ROS_DOMAIN_ID"])
        time.sleep(0.1)
    raise AssertionError("the monitor did not start")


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
    assert ForgedStatuses.counted(summary["counters"]) == []
    ignored = summary["ignored_messages"]
    assert ignored.get("/diagnostics: foreign status", 0) >= 3, ignored
    assert ignored.get("/diagnostics: malformed or oversized array", 0) >= 1, ignored
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["counters"] == summary["counters"]


@contextlib.contextmanager
def node_on(domain: int, name: str, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """A plain rclpy node ``name`` of this process on ``domain`` (loopback discovery, no domain lock): a ROS 2 graph
    that was not started by fuzzy_q."""
    import rclpy

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node(name, context=context)
    try:
        yield
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def a_free_domain() -> int:
    """A domain no fuzzy_q run holds now (reserved and given back)."""
    lease = reserve_domain()
    lease.release()
    return lease.domain_id


@pytest.mark.timeout(120)
def test_train_on_an_asked_domain_another_node_is_on_is_refused_before_any_node_starts(
        tmp_path: Path, fuzzy_q: Callable[..., subprocess.CompletedProcess[str]],
        monkeypatch: pytest.MonkeyPatch, real_discovery_wait: None) -> None:
    domain = a_free_domain()
    with node_on(domain, "sensor_driver", monkeypatch):
        began = time.monotonic()
        done = fuzzy_q("train", "--domain", domain, "--out", tmp_path, "--steps", SHORT_STEPS, "--eval-episodes", 0)
        took = time.monotonic() - began
    assert done.returncode == 2, done.stderr[-3000:]
    assert (f"ROS_DOMAIN_ID {domain} has nodes this run did not start (/sensor_driver): another ROS 2 graph is on "
            "it") in done.stderr, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    assert took < REFUSAL_S
    assert not list(tmp_path.glob("*.log")), "no node was started"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "has nodes this run did not start" in summary["error"]


def holds(process: psutil.Process, lock: Path) -> bool:
    """Whether ``process`` has the lock file ``lock`` open (it holds that domain: a lock it did not get is closed at
    once)."""
    return any(Path(opened.path) == lock for opened in process.open_files())


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_train_moves_off_a_domain_another_node_is_on(
        tmp_path: Path, fuzzy_q_background: Callable[..., psutil.Popen], monkeypatch: pytest.MonkeyPatch,
        real_discovery_wait: None) -> None:
    """Every other domain is held while the run picks its first, so that it can only pick the occupied one; the
    others are given back once it holds it, and it must go to one of them before it starts a node."""
    held: list[DomainLease] = []
    try:
        with contextlib.suppress(FuzzyQError):
            while True:
                held.append(reserve_domain())
        occupied = held.pop()
        occupied.release()
        with node_on(occupied.domain_id, "sim_node", monkeypatch):
            train = fuzzy_q_background("train", "--out", tmp_path, "--steps", SHORT_STEPS, "--seed", 3,
                                       "--eval-episodes", 0, "--json")
            deadline = time.monotonic() + 60.0
            while not holds(psutil.Process(train.pid), lock_path(occupied.domain_id)):
                assert train.poll() is None and time.monotonic() < deadline, train.communicate()[1][-3000:]
                time.sleep(0.02)
            for lease in held:
                lease.release()
            held.clear()
            stdout, stderr = train.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        for lease in held:
            lease.release()
    assert train.returncode == 0, stderr[-3000:]
    assert (f"fuzzy_q train: ROS_DOMAIN_ID {occupied.domain_id} has nodes this run did not start (/sim_node); "
            "moving to another free domain") in stderr
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["domain_moves"] == [{"domain_id": occupied.domain_id, "foreign_nodes": 1, "named": ["/sim_node"]}]
    assert summary["domain_id"] != occupied.domain_id
    assert summary["status"] == "complete" and summary["transitions_match"] is True
    assert json.loads((tmp_path / "summary.json").read_text())["domain_moves"] == summary["domain_moves"]

"""The launcher over real node processes: a child's death reported with its log, a clean SIGINT stop, children
isolated on the private domain they were given, the Fast DDS profile they get, and their CPU placement."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest

from fuzzy_q_ros.orchestration.launcher import (
    FASTDDS_PROFILE,
    Graph,
    NodeExitedError,
    NodeSpec,
    config_dir,
    middleware_env,
)
from fuzzy_q_ros.orchestration.ros_domain import reserve_domain

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.task import Future  # noqa: E402

from msg_tools import conversions as cv  # noqa: E402


@pytest.mark.ros
@pytest.mark.slow
def test_a_child_that_dies_is_reported_and_the_others_stopped(tmp_path: Path) -> None:
    lease = reserve_domain()
    graph = Graph(
        [NodeSpec.of("monitor_node", recording_path=str(tmp_path / "monitor.rrd"), serve_web_viewer=False),
         NodeSpec.of("sim_node", mode="warp")],
        tmp_path,
        lease.env(),
    )
    graph.start()
    try:
        sim = next(child for child in graph.children if child.spec.name == "sim_node")
        sim.process.wait(timeout=60)
        with pytest.raises(NodeExitedError) as raised:
            graph.check()
    finally:
        graph.stop()
        lease.release()
    message = str(raised.value)
    assert message.startswith("sim_node ended while the graph was running (exit code 2)")
    assert "parameter mode must be one of" in message
    assert str(tmp_path / "sim_node.log") in message
    monitor = next(child for child in graph.children if child.spec.name == "monitor_node")
    assert monitor.process.returncode is not None, "the surviving node was left running"


def _diagnostics_from(context: object, names: set[str], timeout: float) -> set[str]:
    """The names of the nodes whose /diagnostics reached a node on ``context`` within ``timeout`` s."""
    node = rclpy.create_node("launcher_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    seen: set[str] = set()
    done: Future = Future(executor=executor)

    def on_diagnostics(msg: DiagnosticArray) -> None:
        seen.update(status.name for status in msg.status)
        if names <= seen and not done.done():
            done.set_result(True)

    node.create_subscription(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, on_diagnostics, cv.DIAGNOSTICS_QOS)
    try:
        executor.spin_until_future_complete(done, timeout_sec=timeout)
    finally:
        executor.shutdown()
        node.destroy_node()
    return seen


@pytest.mark.ros
@pytest.mark.slow
def test_children_live_on_their_private_domain_and_stop_cleanly(ros_context: object, tmp_path: Path) -> None:
    lease = reserve_domain()
    session_domain = ros_context.get_domain_id()
    assert lease.domain_id != session_domain
    recording = tmp_path / "run.rrd"
    graph = Graph([NodeSpec.of("sim_node"), NodeSpec.of("monitor_node", recording_path=str(recording))], tmp_path,
                  lease.env())
    private = rclpy.context.Context()
    rclpy.init(context=private, domain_id=lease.domain_id)
    try:
        graph.start()
        assert _diagnostics_from(private, {"sim_node", "monitor_node"}, 60.0) >= {"sim_node", "monitor_node"}
        assert not _diagnostics_from(ros_context, {"sim_node"}, 2.5) & {"sim_node", "monitor_node"}
        for pid in graph.pids().values():
            environ = dict(
                entry.split("=", 1) for entry in Path(f"/proc/{pid}/environ").read_text().split("\0") if "=" in entry
            )
            assert environ.get("ROS_DOMAIN_ID") == str(lease.domain_id), sorted(environ)
            assert environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT", "the loopback profile decides"
            assert environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(config_dir() / FASTDDS_PROFILE)
        graph.check()
        codes = graph.stop_checked()
    finally:
        graph.stop()
        rclpy.try_shutdown(context=private)
        lease.release()
    assert codes == {"sim_node": 0, "monitor_node": 0}
    assert recording.stat().st_size > 0
    assert "recording to" in (tmp_path / "monitor_node.log").read_text()


PUBLISH_ONCE = """
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("profile_probe")
node.create_publisher(String, "/profile_probe", 10).publish(String())
node.destroy_node()
rclpy.shutdown()
"""


def fastdds_output(profile: Path) -> str:
    """What Fast DDS prints while a process with ``profile`` as its default XML profile file publishes once."""
    import subprocess

    env = {**os.environ, **reserve_domain().env(), "FASTRTPS_DEFAULT_PROFILES_FILE": str(profile)}
    env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
    done = subprocess.run([sys.executable, "-c", PUBLISH_ONCE], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout + done.stderr


def test_the_fastdds_profile_is_given_to_children_and_parses(tmp_path: Path) -> None:
    profile = config_dir() / FASTDDS_PROFILE
    assert middleware_env({}) == {"FASTRTPS_DEFAULT_PROFILES_FILE": str(profile),
                                  "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}
    assert "XMLPARSER" not in fastdds_output(profile)
    broken = tmp_path / "broken.xml"
    broken.write_text(profile.read_text().replace("disable_heartbeat_piggyback", "disable_heartbeat_piggybak"))
    assert "XMLPARSER Error" in re.sub(r"\x1b\[[0-9;]*m", "", fastdds_output(broken)), "the parse check can fail"


def test_a_graph_places_its_children_and_every_thread_they_start(tmp_path: Path) -> None:
    import time

    cpu = max(os.sched_getaffinity(0))
    peer = NodeSpec("peer", "fuzzy_q_ros.benchmarks._pingpong_node")
    with Graph([peer], tmp_path, reserve_domain().env(), {"peer": {cpu}}) as graph:
        tasks = Path(f"/proc/{graph.pids()['peer']}/task")
        deadline = time.monotonic() + 30.0
        while len(list(tasks.iterdir())) < 4 and time.monotonic() < deadline:
            graph.check()
            time.sleep(0.1)
        threads = [int(task.name) for task in tasks.iterdir()]
        assert len(threads) >= 4, "rclpy and Fast DDS start their threads"
        assert all(os.sched_getaffinity(tid) == {cpu} for tid in threads)
        assert all(os.sched_getscheduler(tid) == os.SCHED_BATCH for tid in threads)
    assert os.sched_getscheduler(0) != os.SCHED_BATCH, "the launcher itself keeps its policy"

"""monitor_node in its own process over real DDS: fed the contract's messages, it writes a .rrd holding them,
counts malformed input in /diagnostics and keeps running."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from msg_tools import conversions as cv  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
RERUN = str(Path(sys.executable).with_name("rerun"))
STEPS = 12


def test_monitor_records_what_it_is_fed(ros_context: object, tmp_path: Path) -> None:
    path = tmp_path / "monitor.rrd"
    monitor = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fuzzy_q_ros.nodes.monitor_node",
            "--ros-args",
            "-p",
            f"recording_path:={path}",
            "-p",
            "arena_every_n_steps:=3",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    node = rclpy.create_node("monitor_feeder", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    counters: Future = Future()

    def on_diagnostics(msg: DiagnosticArray) -> None:
        status = cv.decode_counters(msg).get("monitor_node", {})
        settled = (status.get("logged episodes") == 3 and status.get("logged reductions") == 1
                   and status.get("rejected /fuzzy_q/pose") == 1 and status.get("logged robot_frames", 0) >= 1)
        if settled and not counters.done():
            counters.set_result(status)

    try:
        node.create_subscription(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, on_diagnostics, cv.DIAGNOSTICS_QOS)
        pubs = {
            "arena": node.create_publisher(MarkerArray, cv.ARENA_TOPIC, cv.ARENA_QOS),
            "pose": node.create_publisher(PoseStamped, cv.POSE_TOPIC, cv.STATE_QOS),
            "scan": node.create_publisher(LaserScan, cv.SCAN_SAMPLED_TOPIC, cv.STATE_QOS),
            "episode": node.create_publisher(DiagnosticArray, cv.EPISODE_TOPIC, cv.STATE_QOS),
            "sv": node.create_publisher(Float64MultiArray, cv.SINGULAR_VALUES_TOPIC, cv.STATE_QOS),
            "reduction": node.create_publisher(DiagnosticArray, cv.REDUCTION_TOPIC, cv.STATE_QOS),
        }
        matched: Future = Future()

        def check_matched() -> None:
            if not matched.done() and all(p.get_subscription_count() for p in pubs.values()):
                matched.set_result(True)

        node.create_timer(0.05, check_matched)
        executor.spin_until_future_complete(matched, timeout_sec=30.0)
        assert matched.done(), "monitor_node did not subscribe to every topic within 30 s"
        arena = cv.Arena(
            np.array([[1.0, 2.0, 0.5]]),
            np.zeros((0, 5)),
            np.array([[0.0, 4.0, 4.0, 0.05, 0.0]]),
            np.array([3.0, 3.0]),
            0.3,
            0.5,
        )
        pubs["arena"].publish(cv.encode_arena(arena, 0))
        angle_min, increment = cv.ring_angles(16)
        for step in range(STEPS):
            stamp = step * 100_000_000
            pubs["scan"].publish(
                cv.encode_scan(
                    np.full(16, 2.0),
                    angle_min=angle_min,
                    angle_increment=increment,
                    range_min=0.0,
                    range_max=4.0,
                    stamp_ns=stamp,
                )
            )
            pubs["pose"].publish(cv.encode_pose(0.1 * step, 0.0, 0.0, stamp))
        malformed = cv.encode_pose(0.0, 0.0, 0.0, STEPS * 100_000_000)
        malformed.pose.position.x = float("nan")
        pubs["pose"].publish(malformed)
        pubs["sv"].publish(Float64MultiArray(data=[1.0, 2.0]))
        for episode in range(3):
            result = cv.EpisodeResult(episode, "goal", 0.5, 20, 0.5, 0.25, 0.25, 0.1, 20 * episode)
            pubs["episode"].publish(cv.encode_episodes([result], episode * 10**9))
        pubs["sv"].publish(cv.encode_singular_values([np.array([3.0, 1.0]), np.array([2.0])]))
        pubs["reduction"].publish(cv.encode_reduction(cv.ReductionInfo((2, 1), 0.1, 100, 10, (3, 1)), 10**9))
        executor.spin_until_future_complete(counters, timeout_sec=30.0)
        assert counters.done(), "monitor_node never reported the expected counters on /diagnostics"
        status = counters.result()
        assert status["rejected /fuzzy_q/pose"] == 1
        assert status["rejected /fuzzy_q/singular_values"] == 1
        assert monitor.poll() is None, "monitor_node died on malformed input"
    finally:
        executor.shutdown()
        node.destroy_node()
        monitor.send_signal(signal.SIGINT)
        _, stderr = monitor.communicate(timeout=30)
    assert monitor.returncode == 0, stderr
    assert subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, timeout=60).returncode == 0
    printed = subprocess.run([RERUN, "rrd", "print", str(path)], capture_output=True, text=True, timeout=60).stdout
    entities = set(re.findall(r" - (/\S+) - data columns", printed))
    expected = {
        "/episode/return",
        "/rates/success",
        "/singular_values/latest/mode0",
        "/singular_values/latest/mode1",
        "/singular_values/history/mode0",
        "/reduction/error_bound",
        "/arena/walls",
        "/arena/obstacles/cylinders",
        "/arena/goal",
        "/arena/robot",
        "/arena/rays",
        "/arena/trail",
        "/arena/robot/goal_direction",
    }
    assert expected <= entities, expected - entities


def test_singular_values_land_on_sim_time(ros_context: object, tmp_path: Path) -> None:
    from rclpy.parameter import Parameter

    from fuzzy_q_ros.nodes.monitor_node import MonitorNode

    node = MonitorNode(context=ros_context, parameter_overrides=[
        Parameter("recording_path", value=str(tmp_path / "sv.rrd"))])
    logged = []
    try:
        node.recording.log_singular_values = lambda stamp_ns, modes, episode=None: logged.append(stamp_ns)
        node.on_pose(cv.encode_pose(1.0, 2.0, 0.0, 7 * 10**8))
        node.on_singular_values(cv.encode_singular_values([np.array([3.0, 1.0])]))
        node.on_episode(cv.encode_episodes([cv.EpisodeResult(4, "goal", 0.5, 20, 0.5, 0.25, 0.25, 0.1, 80)], 9 * 10**8))
        node.on_singular_values(cv.encode_singular_values([np.array([2.0, 1.0])]))
    finally:
        node.destroy_node()
    assert logged == [7 * 10**8, 9 * 10**8], "singular values must carry the newest sim-time stamp, not wall time"


def test_the_goal_direction_points_at_the_goal_of_the_steps_episode(ros_context: object, tmp_path: Path) -> None:
    from rclpy.parameter import Parameter

    from fuzzy_q_ros.nodes.monitor_node import MonitorNode

    node = MonitorNode(context=ros_context, parameter_overrides=[
        Parameter("recording_path", value=str(tmp_path / "goal.rrd")), Parameter("arena_every_n_steps", value=1)])
    drawn = []
    try:
        node.recording.log_robot = lambda stamp_ns, goal=None, **_: drawn.append((stamp_ns, goal))
        walls = np.array([[0.0, 4.0, 4.0, 0.05, 0.0]])
        for reset_ns, goal in ((0, (3.0, 3.0)), (10**9, (-2.0, 1.0))):
            node.on_arena(cv.encode_arena(cv.Arena(np.zeros((0, 3)), np.zeros((0, 5)), walls, np.array(goal), 0.3,
                                                   0.5), reset_ns))
        for stamp_ns in (5 * 10**8, 10**9, 2 * 10**9):
            node.on_pose(cv.encode_pose(0.0, 0.0, 0.0, stamp_ns))
            node.log_robot(node.pending, None)
    finally:
        node.destroy_node()
    assert drawn == [(5 * 10**8, (3.0, 3.0)), (10**9, (-2.0, 1.0)), (2 * 10**9, (-2.0, 1.0))]


@settings(deadline=None)
@given(st.lists(st.integers(0, 10**4), max_size=150), st.integers(-1, 10**4 + 1))
def test_recent_keeps_the_last_stamps_and_finds_the_newest_until_a_step(stamps: list[int], step: int) -> None:
    from fuzzy_q_ros.nodes.monitor_node import RECENT, Recent

    recent: Recent[int] = Recent()
    kept: dict[int, int] = {}
    for k, stamp in enumerate(stamps):
        recent.put(stamp, k)
        kept[stamp] = k
        if len(kept) > RECENT:
            del kept[next(iter(kept))]
    assert all(recent.at(stamp) == k for stamp, k in kept.items())
    assert all(recent.at(stamp) is None for stamp in set(stamps) - kept.keys())
    earlier = [stamp for stamp in kept if stamp <= step]
    assert recent.newest_until(step) == (kept[max(earlier)] if earlier else None)

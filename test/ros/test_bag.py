"""`fuzzy_q bag record` / `bag info` over real DDS: a test node publishes known numbers of messages on three topics
(a LaserScan, a Twist and a latched DiagnosticArray), two recorders (named topics, and -a) record them; rosbags'
reader finds exactly those counts per topic and the messages' contents; `fuzzy_q bag info --json` reports them;
`rerun mcap convert` turns the bag's .mcap into a recording that `rerun rrd verify` loads; bad arguments are
refused naming the problem."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
pytest.importorskip("rosbags", reason="rosbags is not installed: install the `bag` extra")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from msg_tools import standard as st  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
COUNTS = {"/test_bag/scan": 120, "/test_bag/cmd_vel": 57, "/test_bag/episode": 13}
RERUN = Path(sys.executable).parent / "rerun"
FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]


def qos(latched: bool = False) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def test_recorded_counts_and_contents_read_back_exactly(ros_context: object, tmp_path: Path, fuzzy_q: FuzzyQ,
                                                         fuzzy_q_background: Callable[..., subprocess.Popen[str]]
                                                         ) -> None:
    named, everything = tmp_path / "named", tmp_path / "all"
    recorders = [fuzzy_q_background("bag", "record", "-o", named, *COUNTS),
                 fuzzy_q_background("bag", "record", "-a", "-o", everything)]
    node = rclpy.create_node("bag_source", context=ros_context)
    executor = rclpy.executors.SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    publishers = {"/test_bag/scan": node.create_publisher(LaserScan, "/test_bag/scan", qos()),
                  "/test_bag/cmd_vel": node.create_publisher(Twist, "/test_bag/cmd_vel", qos()),
                  "/test_bag/episode": node.create_publisher(DiagnosticArray, "/test_bag/episode", qos(True))}
    try:
        end = node.get_clock().now().nanoseconds + 30 * 10**9
        while not all(p.get_subscription_count() >= 2 for p in publishers.values()):
            assert node.get_clock().now().nanoseconds < end, "the recorders never subscribed"
            assert all(r.poll() is None for r in recorders), [r.communicate() for r in recorders]
            executor.spin_once(timeout_sec=0.05)
        for i in range(COUNTS["/test_bag/scan"]):
            publishers["/test_bag/scan"].publish(st.encode_laser_scan(
                np.full(360, 1.0 + i / 100), angle_min=0.0, angle_increment=2 * math.pi / 360, range_min=0.1,
                range_max=3.5, stamp_ns=i))
        for i in range(COUNTS["/test_bag/cmd_vel"]):
            publishers["/test_bag/cmd_vel"].publish(st.encode_twist((0.01 * i, 0.0, -0.02 * i)))
        for i in range(COUNTS["/test_bag/episode"]):
            publishers["/test_bag/episode"].publish(DiagnosticArray(status=[DiagnosticStatus(name=f"e{i}")]))
        for publisher in publishers.values():
            assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
    finally:
        for recorder in recorders:
            recorder.send_signal(signal.SIGINT)
        outputs = [recorder.communicate(timeout=30) for recorder in recorders]
        executor.shutdown()
        node.destroy_node()
    for recorder, (out, err) in zip(recorders, outputs, strict=True):
        assert recorder.returncode == 0, err
        for topic, count in COUNTS.items():
            assert f"  {topic}: {count}\n" in out
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for bag in (named, everything):
        with Reader(bag) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections if c.topic in COUNTS}
            assert counts == COUNTS
            last = {}
            for connection, timestamp, data in reader.messages():
                if connection.topic in COUNTS:
                    last[connection.topic] = typestore.deserialize_cdr(data, connection.msgtype)
                    assert timestamp > 1.7e18, "receipt time since the epoch"
        assert np.allclose(last["/test_bag/scan"].ranges, 2.19, atol=1e-6)
        assert last["/test_bag/scan"].header.stamp.nanosec == 119
        assert last["/test_bag/cmd_vel"].angular.z == pytest.approx(-1.12)
        assert last["/test_bag/episode"].status[0].name == "e12"
    with Reader(named) as reader:
        assert {c.topic for c in reader.connections} == set(COUNTS), "named topics only"
    info = fuzzy_q("bag", "info", named, "--json", timeout=60)
    assert info.returncode == 0, info.stderr
    report = json.loads(info.stdout)
    assert report["storage"] == "mcap" and report["messages"] == sum(COUNTS.values())
    assert {t["name"]: t["count"] for t in report["topics"]} == COUNTS
    assert {t["name"]: t["type"] for t in report["topics"]}["/test_bag/scan"] == "sensor_msgs/msg/LaserScan"
    (mcap,) = named.glob("*.mcap")
    converted = tmp_path / "named.rrd"
    convert = subprocess.run([str(RERUN), "mcap", "convert", str(mcap), "-o", str(converted)], capture_output=True,
                             text=True, timeout=120)
    assert convert.returncode == 0, convert.stderr
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(converted)], capture_output=True, text=True,
                            timeout=120)
    assert verify.returncode == 0, verify.stderr
    for topic in COUNTS:
        assert topic in convert.stderr, "rerun lists every topic as an entity"


def test_bad_arguments_are_refused(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    existing = tmp_path / "existing"
    existing.mkdir()
    for args, named in ((["record", "-o", str(tmp_path / "x")], "either -a or the topics"),
                        (["record", "-a", "/scan", "-o", str(tmp_path / "y")], "either -a or the topics"),
                        (["record", "-a", "-o", str(existing)], "exists already"),
                        (["record", "-a", "--duration", "0", "-o", str(tmp_path / "z")], "--duration"),
                        (["info", str(existing)], "no metadata.yaml")):
        result = fuzzy_q("bag", *args, timeout=60)
        assert result.returncode == 2, result.stderr
        assert named in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_duration_stops_the_recorder(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    bag = tmp_path / "short"
    result = fuzzy_q("bag", "record", "-o", bag, "--duration", "0.5", "/nobody_publishes_this", timeout=60)
    assert result.returncode == 0, result.stderr
    assert "0 messages" in result.stdout
    with Reader(bag) as reader:
        assert reader.message_count == 0

"""`fuzzy_q topic` over real DDS: a publisher in another process is listed, described, echoed and timed."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Iterator

import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from msg_tools.topic_tools import RateWindow, message_to_yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow]
FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]
PUBLISHER = """
import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import LaserScan
from msg_tools import conversions as cv
rclpy.init()
node = rclpy.create_node("probe_scan_publisher")
pub = node.create_publisher(LaserScan, "/probe/scan", cv.STATE_QOS)
msg = cv.encode_scan([1.5, 2.0, float("inf")], angle_min=-3.0, angle_increment=2.0, range_min=0.0, range_max=4.0,
                     stamp_ns=1_500_000_000)
node.create_timer(0.02, lambda: pub.publish(msg))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


@pytest.fixture(scope="module")
def publisher(ros_domain: dict[str, str]) -> Iterator[None]:
    process = subprocess.Popen([sys.executable, "-c", PUBLISHER])
    yield
    process.terminate()
    process.wait(timeout=10)


def test_list_and_info_see_the_publisher(publisher: None, fuzzy_q: FuzzyQ) -> None:
    listed = fuzzy_q("topic", "list", "-t", "--spin-time", "2")
    assert "/probe/scan [sensor_msgs/msg/LaserScan]" in listed.stdout.splitlines(), listed.stderr
    described = fuzzy_q("topic", "info", "/probe/scan", "--timeout", "20")
    assert described.returncode == 0, described.stderr
    assert described.stdout.splitlines() == [
        "Type: sensor_msgs/msg/LaserScan",
        "Publisher count: 1",
        "Subscription count: 0",
    ]


def test_echo_once_prints_yaml_and_a_separator(publisher: None, fuzzy_q: FuzzyQ) -> None:
    echoed = fuzzy_q("topic", "echo", "/probe/scan", "--once", "--timeout", "20")
    assert echoed.returncode == 0, echoed.stderr
    lines = echoed.stdout.splitlines()
    assert lines[-1] == "---"
    assert lines.count("---") == 1
    assert "    sec: 1" in lines and "    nanosec: 500000000" in lines
    assert "ranges:" in lines and "- 1.5" in lines and "- .inf" in lines


def test_hz_reports_the_publishing_rate(publisher: None, fuzzy_q: FuzzyQ) -> None:
    timed = fuzzy_q("topic", "hz", "/probe/scan", "--reports", "2", "--timeout", "20")
    assert timed.returncode == 0, timed.stderr
    last = timed.stdout.strip().splitlines()[-2:]
    assert last[0].startswith("average rate: ")
    assert 25.0 < float(last[0].split()[-1]) < 75.0
    assert last[1].startswith("\tmin: ") and " std dev: " in last[1] and " window: " in last[1]


@pytest.mark.parametrize(
    ("args", "reason"),
    [
        (("info", "/no/such/topic", "--timeout", "1"), "does not appear to be published"),
        (("echo", "/bad//name", "--timeout", "1"), "invalid topic name"),
        (("hz", "/x", "--window", "1", "--timeout", "0"), "does not appear"),
    ],
)
def test_errors_exit_2_with_the_reason(args: tuple[str, ...], reason: str, fuzzy_q: FuzzyQ) -> None:
    result = fuzzy_q("topic", *args)
    assert result.returncode == 2
    assert reason in result.stderr
    assert "Traceback" not in result.stderr


def test_rate_window_statistics() -> None:
    window = RateWindow(3)
    assert window.report() is None
    for arrival in (0.0, 0.1, 0.3, 0.4):
        window.add(arrival)
    assert window.report() == "average rate: 6.667\n\tmin: 0.100s max: 0.200s std dev: 0.05000s window: 3"


def test_message_to_yaml_truncates_long_arrays() -> None:
    from std_msgs.msg import Float64MultiArray

    text = message_to_yaml(Float64MultiArray(data=[0.5] * 200))
    assert text.count("- 0.5") == 128
    assert "- '...'" in text

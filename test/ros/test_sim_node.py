"""sim_node over real DDS in a separate process: lockstep counts, stamp pairing, /clock, rejection, bad parameters."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.task import Future  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from fuzzy_q_ros.errors import FuzzyQError  # noqa: E402
from msg_tools import cdr  # noqa: E402
from msg_tools import conversions as cv  # noqa: E402
from sim_node.node import SimNode  # noqa: E402

pytestmark = pytest.mark.ros
CONFIG = Path(__file__).resolve().parents[2] / "config" / "sim_node.yaml"
PERIOD_NS = 100_000_000
TIMEOUT_S = 30.0


class Probe:
    """Subscribes to the sim's topics in a test-owned node and resolves futures when a condition holds."""

    def __init__(self, context: object) -> None:
        self.node = rclpy.create_node("sim_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.messages: dict[str, list] = {name: [] for name in ("scan", "goal", "step", "pose", "clock", "diag")}
        self._waiters: list[tuple[Callable[[], bool], Future]] = []
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        for name, kind, topic, qos in (
            ("scan", LaserScan, cv.SCAN_TOPIC, cv.STATE_QOS),
            ("goal", LaserScan, cv.GOAL_TOPIC, cv.STATE_QOS),
            ("step", DiagnosticArray, cv.STEP_TOPIC, cv.STATE_QOS),
            ("pose", PoseStamped, cv.POSE_TOPIC, cv.STATE_QOS),
            ("clock", Clock, cv.CLOCK_TOPIC, reliable),
            ("diag", DiagnosticArray, cv.DIAGNOSTICS_TOPIC, reliable),
        ):
            self.node.create_subscription(kind, topic, lambda msg, name=name: self._on(name, msg), qos)
        self.commands = self.node.create_publisher(TwistStamped, cv.CMD_VEL_TOPIC, cv.COMMAND_QOS)

    def _on(self, name: str, msg: object) -> None:
        self.messages[name].append(msg)
        for predicate, future in self._waiters:
            if not future.done() and predicate():
                future.set_result(True)

    def wait(self, predicate: Callable[[], bool], what: str) -> None:
        future = Future()
        self._waiters.append((predicate, future))
        if predicate():
            future.set_result(True)
        self.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT_S)
        self._waiters.remove((predicate, future))
        counts = {name: len(messages) for name, messages in self.messages.items()}
        assert future.done(), f"timed out after {TIMEOUT_S} s waiting for {what}; received {counts}"

    def wait_matched(self) -> None:
        deadline = time.monotonic() + TIMEOUT_S
        while self.commands.get_subscription_count() == 0:
            assert time.monotonic() < deadline, "sim_node never subscribed to /cmd_vel"
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def twist(vx: float, stamp_ns: int, vy: float = 0.0) -> TwistStamped:
    """A command answering the observation stamped ``stamp_ns`` (built field by field: NaN allowed)."""
    msg = TwistStamped()
    msg.header.stamp = cv.ns_to_stamp(stamp_ns)
    msg.twist.linear.x, msg.twist.linear.y = vx, vy
    return msg


def answer(node: SimNode, vx: float) -> TwistStamped:
    """The command that answers the in-process sim's current observation."""
    return twist(vx, node.step_counter * PERIOD_NS)


@pytest.mark.slow
def test_lockstep_over_dds_pairs_every_step_and_rejects_non_finite(ros_context: object) -> None:
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_node.node", "--ros-args", "--params-file", str(CONFIG),
         "-p", "layout:=corridor", "-p", "seed:=5", "-p", "random_start_yaw:=false", "-p", "pose_every_n_steps:=1"],
        stderr=subprocess.PIPE, text=True,
    )
    probe = Probe(ros_context)
    n = 20
    try:
        probe.wait(lambda: all(probe.messages[name] for name in ("scan", "goal", "step", "pose")),
                   "the first (latched) observation on every state topic")
        probe.wait_matched()
        for i in range(n):
            probe.commands.publish(twist(0.1, i * PERIOD_NS))
            # like a learner, wait for every message of the step: a sample lost under load is then repaired by
            # DDS from the writer's KEEP_LAST history before the next step pushes it out
            probe.wait(lambda i=i: all(len(probe.messages[name]) >= i + 2 for name in ("scan", "goal", "step", "pose")),
                       f"the messages of command {i + 1}")
        scans = [cv.decode_scan(m, expected_beams=16) for m in probe.messages["scan"]]
        assert len(scans) == n + 1, "exactly one scan per command after the first observation"
        assert [s.stamp_ns for s in scans] == [k * PERIOD_NS for k in range(n + 1)]
        goals = {g.stamp_ns: g for g in map(cv.decode_goal, probe.messages["goal"])}
        steps = {s.stamp_ns: s for s in map(cv.decode_step, probe.messages["step"])}
        assert set(goals) == set(steps) == {s.stamp_ns for s in scans}
        assert steps[0].outcome == "reset" and steps[0].step == 0 and steps[0].reward == 0.0
        for k in range(1, n + 1):
            status = steps[k * PERIOD_NS]
            assert (status.outcome, status.episode, status.step) == ("running", 0, k)
            assert status.reward == pytest.approx(0.1 * (goals[(k - 1) * PERIOD_NS].distance
                                                         - goals[k * PERIOD_NS].distance) - 0.002, abs=1e-6)
        assert scans[0].angle_min == pytest.approx(-math.pi) and scans[0].range_max == pytest.approx(4.0)
        probe.wait(lambda: probe.messages["clock"] and
                   cv.stamp_to_ns(probe.messages["clock"][-1].clock) == n * PERIOD_NS, "/clock at N periods")

        probe.commands.publish(twist(0.1, (n - 1) * PERIOD_NS))
        probe.commands.publish(twist(0.1, (n + 5) * PERIOD_NS))
        probe.commands.publish(twist(math.nan, n * PERIOD_NS))
        probe.wait(lambda: len(probe.messages["pose"]) >= n + 2, "the step of the rejected command")
        held, before = (cv.decode_pose(p) for p in probe.messages["pose"][-1:-3:-1])
        assert held.pose[:2] == before.pose[:2] and held.stamp_ns == (n + 1) * PERIOD_NS

        def counters() -> dict[str, int]:
            return cv.decode_counters(probe.messages["diag"][-1]).get("sim_node", {}) if probe.messages["diag"] else {}

        probe.wait(lambda: counters().get("rejected_non_finite") == 1, "/diagnostics counting the rejection")
        assert counters()["commands"] == n + 3 and counters()["steps"] == n + 1 and counters()["clamped"] == 0
        assert (counters()["rejected_duplicate"], counters()["rejected_future"]) == (1, 1), \
            "a second answer to an observation and one to an observation not published yet step nothing"
    finally:
        probe.close()
        sim.terminate()
        _, stderr = sim.communicate(timeout=15)
    assert "rejected /cmd_vel" in stderr


@pytest.mark.parametrize(
    ("argument", "name"), [("num_rays:=0", "num_rays"), ("mode:=sideways", "mode"), ("max_speed:=fast", "max_speed")]
)
def test_invalid_parameter_exits_non_zero_naming_it(argument: str, name: str) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "sim_node.node", "--ros-args", "-p", argument],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert f"parameter {name}" in done.stderr and "Traceback" not in done.stderr


def test_command_after_terminal_step_starts_the_next_episode(ros_context: object) -> None:
    overrides = [Parameter(name, value=value) for name, value in (("step_limit", 2), ("layout", "empty"),
                                                                  ("max_speed", 1.0))]
    node = SimNode(context=ros_context, parameter_overrides=overrides)
    try:
        first = node.world.episode_seed
        node.on_command(answer(node, 5.0))
        node.on_command(answer(node, 0.0))
        assert node.counters["timeout"] == 1 and node.counters["clamped"] == 1 and node.counters["steps"] == 2
        assert node.world.episode == 1 and node.world.episode_seed != first, "the next episode is prepared at once"
        assert node.counters["episodes"] == 1, "but it starts only with the next command"
        node.on_command(answer(node, 0.3))
        assert node.world.episode == 1 and node.world.step_index == 0
        assert node.step_counter == 3 and node.counters["steps"] == 2 and node.counters["episodes"] == 2
    finally:
        node.destroy_node()


def test_a_malformed_serialized_command_is_counted_apart_from_a_non_finite_one(ros_context: object) -> None:
    overrides = [Parameter("layout", value="empty")]
    node = SimNode(context=ros_context, parameter_overrides=overrides)
    try:
        start = node.world.position
        node.on_command(cv.serialize_command((0.5, 0.0, 0.0), 0)[:20])
        assert node.step_counter == 0, "a command whose stamp cannot be read answers no observation"
        node.on_command(cdr.twist_stamped(0, 0, "", (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0)))
        node.on_command(cdr.twist_stamped(0, PERIOD_NS, "", (1e308, 0.0, 0.0), (0.0, 0.0, 0.0)))
        assert node.world.position == start, "both refused velocities stepped at zero velocity"
        node.on_command(cv.serialize_command((0.5, 0.0, 0.0), 2 * PERIOD_NS))
        assert node.world.position != start
        assert (node.counters["rejected_malformed"], node.counters["rejected_non_finite"],
                node.counters["rejected_out_of_range"]) == (1, 1, 1)
        assert node.counters["commands"] == 4 and node.counters["steps"] == 3 and node.counters["accepted"] == 1
    finally:
        node.destroy_node()


def test_wrong_parameter_type_in_process_is_a_fuzzy_q_error(ros_context: object) -> None:
    with pytest.raises(FuzzyQError, match="parameter goal_radius"):
        SimNode(context=ros_context, parameter_overrides=[Parameter("goal_radius", value=-0.1)])


def test_realtime_mode_steps_on_its_timer_holding_the_command_and_resets(ros_context: object) -> None:
    overrides = [Parameter(name, value=value) for name, value in (("mode", "realtime"), ("control_period", 0.02),
                                                                  ("step_limit", 3), ("layout", "empty"),
                                                                  ("pose_every_n_steps", 1))]
    node = SimNode(context=ros_context, parameter_overrides=overrides)
    probe = Probe(ros_context)
    probe.executor.add_node(node)
    try:
        probe.wait_matched()
        probe.commands.publish(twist(0.5, 0))
        probe.wait(lambda: node.counters["commands"] == 1, "the command")

        def outcomes() -> list[str]:
            return [m.status[0].message for m in probe.messages["step"]]

        def reset_after_timeout() -> bool:
            seen = outcomes()
            return "timeout" in seen and "reset" in seen[seen.index("timeout") + 1:]

        probe.wait(reset_after_timeout, "a timeout followed by a reset")
        probe.wait(lambda: len(probe.messages["pose"]) >= len(probe.messages["step"]), "the poses of those steps")
        assert outcomes()[outcomes().index("timeout") + 1] == "reset"
        steps = [cv.decode_step(m) for m in probe.messages["step"]]
        poses = {pose.stamp_ns: pose.pose[:2] for pose in map(cv.decode_pose, probe.messages["pose"])}
        moves = [math.dist(poses[a.stamp_ns], poses[b.stamp_ns]) for a, b in itertools.pairwise(steps)
                 if b.outcome != "reset" and a.stamp_ns in poses and b.stamp_ns in poses]
        assert max(moves) == pytest.approx(0.5 * 0.02), "the held command moves the robot on every tick"
        stamps = [s.stamp_ns for s in steps]
        assert stamps == [stamps[0] + k * 20_000_000 for k in range(len(stamps))], "one step per tick, no gaps"
    finally:
        probe.close()
        node.destroy_node()


def test_the_diff_drive_preset_scans_360_beams_from_range_min_and_steps_a_unicycle(ros_context: object) -> None:
    """``robot: diff_drive`` with its preset: /scan has 360 beams with range_min 0.12 m and range_max 3.5 m; a
    command (0.5, 0.3, 1.0) drives the unicycle at 0.22 m/s (clipped), drops the sideways 0.3 (counted clamped) and
    turns 1 rad/s for 0.5 s along the arc."""
    from sim_node.world_config import ROBOT_PRESETS

    overrides = [Parameter(name, value=value) for name, value in ROBOT_PRESETS["diff_drive"].items()]
    node = SimNode(context=ros_context, parameter_overrides=[*overrides, Parameter("layout", value="empty")])
    probe = Probe(ros_context)
    try:
        assert node.config.robot == "diff_drive" and node.config.num_rays == 360
        probe.wait(lambda: probe.messages["scan"], "the first scan")
        scan = cv.decode_scan(probe.messages["scan"][0], expected_beams=360)
        assert (scan.range_min, scan.range_max) == pytest.approx((0.12, 3.5))
        assert scan.ranges.min() >= scan.range_min
        (x0, y0), yaw0 = node.world.position, node.world.yaw
        node.on_command(cv.serialize_command((0.5, 0.3, 1.0), 0))
        assert node.counters["steps"] == 1 and node.counters["clamped"] == 1
        chord = 0.22 * 0.5 * math.sin(0.25) / 0.25
        assert node.world.position == pytest.approx((x0 + chord * math.cos(yaw0 + 0.25),
                                                     y0 + chord * math.sin(yaw0 + 0.25)), abs=1e-9)
        assert math.remainder(node.world.yaw - yaw0 - 0.5, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    finally:
        probe.close()
        node.destroy_node()

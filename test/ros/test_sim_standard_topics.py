"""sim_node in realtime mode on the standard topics of a robot, over DDS in process: /clock every tick without gaps,
nav_msgs/Odometry in frame odom (child base_footprint) whose pose is the world's and whose twist is the applied
velocity, the ring scan on a BEST_EFFORT (sensor-data) /scan in frame base_link, /cmd_vel as Twist or TwistStamped;
an episode reset on a requested seed waits for its goal (no scan, robot still), then publishes the episode's first
scan and steps with the held command, and stands still after its terminal step; hostile resets, goals and commands
are counted, never fatal."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
pytest.importorskip("nav_msgs", reason="nav_msgs is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import UInt64  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from fuzzy_q_ros.errors import FuzzyQError  # noqa: E402
from msg_tools import conversions as cv  # noqa: E402
from msg_tools import standard as st  # noqa: E402
from sim_node.node import SimNode  # noqa: E402
from sim_node.world import World, WorldConfig  # noqa: E402

pytestmark = pytest.mark.ros
PERIOD_NS = 100_000_000
TIMEOUT_S = 30.0
SEED = 7
COMMAND = (1.0, 0.5, 0.3)


class Driver:
    """The test's side: records the sim's robot topics, requests episodes, places goals and commands."""

    def __init__(self, context: object, stamped: bool, spin_until: Callable[..., None]) -> None:
        self.node = rclpy.create_node("standard_driver", context=context)
        self.spin_until = spin_until
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.stamped = stamped
        self.got: dict[str, list] = {name: [] for name in ("clock", "odom", "scan", "step", "arena")}
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        sensor = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
        for name, kind, topic, qos in (("clock", Clock, cv.CLOCK_TOPIC, deep), ("odom", Odometry, st.ODOM_TOPIC, deep),
                                       ("scan", LaserScan, cv.SCAN_TOPIC, sensor),
                                       ("step", DiagnosticArray, cv.STEP_TOPIC, deep),
                                       ("arena", MarkerArray, cv.ARENA_TOPIC, cv.ARENA_QOS)):
            self.node.create_subscription(kind, topic, lambda msg, name=name: self.got[name].append(msg), qos)
        self.reset = self.node.create_publisher(UInt64, cv.RESET_TOPIC, cv.RESET_QOS)
        self.goal = self.node.create_publisher(PoseStamped, st.GOAL_POSE_TOPIC, st.GOAL_QOS)
        self.cmd = self.node.create_publisher(TwistStamped if stamped else Twist, st.CMD_VEL_TOPIC, st.GOAL_QOS)

    def until(self, predicate: Callable[[], bool], what: str) -> None:
        """Spin this side's executor (and the sim on it) until ``predicate()`` holds."""
        self.spin_until(self.executor, predicate, what, timeout=TIMEOUT_S)

    def command(self, velocity: tuple[float, float, float]) -> None:
        if self.stamped:
            msg = TwistStamped()
            msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = velocity
        else:
            msg = Twist()
            msg.linear.x, msg.linear.y, msg.angular.z = velocity
        self.cmd.publish(msg)

    def statuses(self) -> list[cv.StepStatus]:
        return [cv.decode_step(msg) for msg in self.got["step"]]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def stamp(msg: object) -> int:
    return cv.stamp_to_ns(msg.header.stamp)


def kind(twist: tuple[float, float, float]) -> str:
    """``command`` (the test's), ``zero`` or ``other``."""
    if twist == pytest.approx(COMMAND, abs=1e-9):
        return "command"
    return "zero" if twist == pytest.approx((0.0, 0.0, 0.0), abs=1e-12) else "other"


def sim(context: object, stamped: bool) -> SimNode:
    return SimNode(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in (("mode", "realtime"), ("topics", "standard"),
                                                         ("stamped", stamped), ("real_time_factor", 10.0),
                                                         ("layout", "empty"), ("step_limit", 60))])


@pytest.mark.parametrize("stamped", [False, True], ids=["Twist", "TwistStamped"])
def test_a_requested_episode_on_the_standard_topics(ros_context: object, stamped: bool,
                                                    spin_until: Callable[..., None]) -> None:
    node = sim(ros_context, stamped)
    driver = Driver(ros_context, stamped, spin_until)
    driver.executor.add_node(node)
    config = WorldConfig(layout="empty", step_limit=60)
    try:
        driver.until(lambda: driver.reset.get_subscription_count() and driver.goal.get_subscription_count()
                     and driver.cmd.get_subscription_count(), "the sim's subscriptions")
        assert [info.qos_profile.reliability for info in node.get_publishers_info_by_topic(cv.SCAN_TOPIC)] == \
               [ReliabilityPolicy.BEST_EFFORT], "/scan has the sensor-data QoS"
        driver.reset.publish(UInt64(data=SEED))
        driver.until(lambda: any(s.outcome == "reset" and s.stamp_ns > 0 for s in driver.statuses()), "the reset")
        reset = next(s for s in driver.statuses() if s.outcome == "reset" and s.stamp_ns > 0)
        driver.until(lambda: any(stamp(a.markers[0]) == reset.stamp_ns for a in driver.got["arena"]), "its arena")
        arena = cv.decode_arena(next(a for a in driver.got["arena"] if stamp(a.markers[0]) == reset.stamp_ns))
        with World(config) as reference:
            first = reference.reset(SEED)
            assert tuple(arena.goal) == pytest.approx(reference.goal)
            ticks = len(driver.got["clock"])
            driver.until(lambda: len(driver.got["clock"]) >= ticks + 3, "three ticks waiting for the goal")
            assert not [s for s in driver.got["scan"] if stamp(s) >= reset.stamp_ns], "no scan before the goal"
            waiting = [o for o in driver.got["odom"] if stamp(o) >= reset.stamp_ns]
            assert waiting and all(o.header.frame_id == "odom" and o.child_frame_id == "base_footprint"
                                   for o in waiting)
            assert all(st.decode_odometry_twist(o).tolist() == [0.0, 0.0, 0.0] for o in waiting), "standing still"
            pose = st.decode_odometry(waiting[-1]).pose
            assert tuple(pose) == pytest.approx(tuple(first.pose))

            driver.goal.publish(st.encode_pose_stamped(*arena.goal, frame_id="odom"))
            driver.until(lambda: any(stamp(s) > reset.stamp_ns for s in driver.got["scan"]), "the first scan")
            scan = next(s for s in driver.got["scan"] if stamp(s) > reset.stamp_ns)
            assert scan.header.frame_id == "base_link" and len(scan.ranges) == config.num_rays
            assert np.asarray(scan.ranges) == pytest.approx(first.scan_ranges.astype(np.float32))
            driver.command(COMMAND)
            driver.until(lambda: sum(s.outcome == "running" for s in driver.statuses()) >= 5, "five steps")
            driver.command((math.inf, 0.0, 0.0))
            driver.command((1e308, 0.0, 0.0))
            driver.reset.publish(UInt64(data=2**64 - 1))
            driver.goal.publish(st.encode_pose_stamped(1.0, 1.0, frame_id="map"))
            driver.until(lambda: node.counters["rejected_non_finite"] == 1 and node.counters["rejected_out_of_range"]
                         == 1 and node.counters["rejected_reset"] == 1 and node.counters["rejected_goal_pose"] == 1,
                         "the rejections")
            running = sum(s.outcome == "running" for s in driver.statuses())
            driver.until(lambda: sum(s.outcome == "running" for s in driver.statuses()) >= running + 2,
                         "two steps with the refused command held as zero")
            driver.command(COMMAND)
            driver.until(lambda: any(s.outcome in ("goal", "collision", "timeout") for s in driver.statuses()),
                         "the episode's end")
            end = next(s for s in driver.statuses() if s.outcome in ("goal", "collision", "timeout"))
            ticks = len(driver.got["clock"])
            driver.until(lambda: len(driver.got["clock"]) >= ticks + 3, "three ticks after the end")

            stepped = [o for o in driver.got["odom"] if reset.stamp_ns < stamp(o) and stamp(o) in
                       {s.stamp_ns for s in driver.statuses() if s.outcome != "reset"}]
            assert len(stepped) == end.step, "one odometry per step"
            twists = [tuple(st.decode_odometry_twist(o).tolist()) for o in stepped]
            held = [kind(twist) for twist in (twists[:-1] if end.outcome == "collision" else twists)]
            assert "other" not in held, twists
            assert "command" in held and "zero" in held[held.index("command"):], \
                "the held command drives, a refused one is held as zero"
            for msg, twist in zip(stepped, twists, strict=True):
                obs, *_ = reference.step(twist)
                pose = st.decode_odometry(msg).pose
                assert tuple(pose) == pytest.approx(tuple(obs.pose), abs=1e-9), \
                    "the twist is the applied velocity"
        after = [s for s in driver.statuses() if s.stamp_ns > end.stamp_ns]
        assert after == [], "no step after the terminal one"
        standing = [o for o in driver.got["odom"] if stamp(o) > end.stamp_ns]
        assert standing and all(st.decode_odometry_twist(o).tolist() == [0.0, 0.0, 0.0] for o in standing)
        assert [s for s in driver.got["scan"] if stamp(s) > end.stamp_ns], "the standing robot still scans"
        clocks = [cv.stamp_to_ns(c.clock) for c in driver.got["clock"]]
        assert clocks == list(range(clocks[0], clocks[0] + PERIOD_NS * len(clocks), PERIOD_NS)), "no gap"
        assert node.counters["resets"] == 1 and node.counters["goal_poses"] == 1 and node.counters["episodes"] == 2
        assert node.counters["steps"] == end.step and node.counters[end.outcome] == 1
        assert node.counters["commands"] == node.counters["accepted"] + 2
    finally:
        driver.executor.remove_node(node)
        node.destroy_node()
        driver.close()


def test_standard_topics_need_realtime_and_a_sane_real_time_factor(ros_context: object) -> None:
    with pytest.raises(FuzzyQError, match="topics: standard needs mode realtime"):
        SimNode(context=ros_context, parameter_overrides=[Parameter("topics", value="standard")])
    with pytest.raises(FuzzyQError, match="parameter topics"):
        SimNode(context=ros_context, parameter_overrides=[Parameter("topics", value="gazebo")])
    with pytest.raises(FuzzyQError, match="real_time_factor"):
        SimNode(context=ros_context, parameter_overrides=[Parameter("mode", value="realtime"),
                                                          Parameter("real_time_factor", value=0.0)])

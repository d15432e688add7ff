"""policy_node over real DDS on the standard topics: the same commands as the lockstep learner's greedy
NavigationAgent on the simulator's 16-beam observations (differential), scans of 90, 360 and 720 beams and a
partial field of view drive it, Twist and TwistStamped, a stale /scan stops the robot within two control periods
under use_sim_time with a /clock the test publishes, goal reached / no goal / shutdown give zero commands, bad
input is counted and the node keeps running, and the goal status is published and on /diagnostics."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
pytest.importorskip("nav_msgs", reason="nav_msgs is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from fuzzy_q_ros.core.checkpoint import load_learner, save_learner  # noqa: E402
from fuzzy_q_ros.geometry import PlanarPose  # noqa: E402
from fuzzy_q_ros.navigation.agent import NavigationAgent  # noqa: E402
from fuzzy_q_ros.navigation.driving import DriveSettings, DrivingPolicy, RangeScan  # noqa: E402
from fuzzy_q_ros.navigation.state import StateDesign  # noqa: E402
from msg_tools import conversions as cv  # noqa: E402
from msg_tools import standard as st  # noqa: E402
from sim_node.world import World, WorldConfig  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
CONFIG = Path(__file__).resolve().parents[2] / "config" / "policy_node.yaml"
NS = 1_000_000_000


@pytest.fixture(scope="module")
def random_diff_drive_checkpoint(tmp_path_factory: pytest.TempPathFactory, random_checkpoint: Path) -> Path:
    """``random_checkpoint``'s rule base (of the named design ``default``) recorded as trained for the diff_drive
    robot on that design, as ``fuzzy_q train --robot diff_drive --design default`` records it."""
    return save_learner(tmp_path_factory.mktemp("policy") / "random_diff_drive.npz", load_learner(random_checkpoint),
                        task={"robot": "diff_drive", "design": "default"})


class Robot:
    """The test's side of the standard topics: publishes scan, odometry, goal and clock; records commands,
    goal statuses and diagnostics."""

    def __init__(self, context: object, spin_until: Callable[..., None], stamped: bool = False) -> None:
        self.node = rclpy.create_node("robot", context=context)
        self.spin_until = spin_until
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        reliable = st.GOAL_QOS
        self.scan_pub = self.node.create_publisher(LaserScan, cv.SCAN_TOPIC, reliable)
        self.odom_pub = self.node.create_publisher(Odometry, st.ODOM_TOPIC, reliable)
        self.goal_pub = self.node.create_publisher(PoseStamped, st.GOAL_POSE_TOPIC, reliable)
        self.clock_pub = self.node.create_publisher(Clock, cv.CLOCK_TOPIC, cv.CLOCK_QOS)
        self.commands: list[tuple[int, tuple[float, float, float]]] = []
        self.statuses: list[str] = []
        self.diagnostics: list[object] = []
        self.node.create_subscription(TwistStamped if stamped else Twist, st.CMD_VEL_TOPIC, self.on_command,
                                      st.GOAL_QOS)
        self.node.create_subscription(String, st.GOAL_STATUS_TOPIC, lambda m: self.statuses.append(m.data),
                                      st.STATUS_QOS)
        self.node.create_subscription(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, self.on_diagnostics,
                                      cv.DIAGNOSTICS_QOS)
        self.stream: tuple[LaserScan, Odometry] | None = None
        self.node.create_timer(0.05, self.publish_stream)

    def publish_stream(self) -> None:
        """Timer: the scan and odometry of ``stream`` at 20 Hz (a robot standing still)."""
        if self.stream is not None:
            self.scan_pub.publish(self.stream[0])
            self.odom_pub.publish(self.stream[1])

    def on_command(self, msg: Twist | TwistStamped) -> None:
        stamp = cv.stamp_to_ns(msg.header.stamp) if isinstance(msg, TwistStamped) else -1
        self.commands.append((stamp, tuple(st.decode_twist(msg).tolist())))

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.diagnostics.extend(status for status in msg.status if status.name == "policy_node")

    def until(self, predicate: Callable[[], bool], what: str, timeout: float = 20.0) -> None:
        """Spin this side's executor (and the policy node on it) until ``predicate()`` holds."""
        self.spin_until(self.executor, predicate, what, timeout=timeout)

    def connected(self, *publishers: object) -> None:
        self.until(lambda: all(p.get_subscription_count() > 0 for p in publishers)
                   and self.node.count_publishers(st.CMD_VEL_TOPIC) > 0, "the policy's endpoints")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def robot(ros_context: object, spin_until: Callable[..., None]) -> Iterator[Robot]:
    robot = Robot(ros_context, spin_until)
    yield robot
    robot.close()


def destroy(robot: Robot, node: object) -> None:
    robot.executor.remove_node(node)
    node.destroy_node()


def policy_node(context: object, **params: object):
    from fuzzy_q_ros.nodes.policy_node import PolicyNode

    return PolicyNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def simulator_run(checkpoint: Path, episodes: int, steps: int) -> list[list[tuple[LaserScan, PlanarPose, tuple]]]:
    """Greedy episodes of the lockstep agent on the simulator: per step the ring scan message the sim publishes,
    the robot pose, the goal, and the agent's command (from the decoded scan, as learner_node decodes it)."""
    config = WorldConfig()
    angle_min, increment = cv.ring_angles(config.num_rays)
    agent = NavigationAgent(load_learner(checkpoint), StateDesign(), learn=False)
    run = []
    with World(config) as world:
        for seed in range(episodes):
            obs = world.reset(100 + seed)
            episode = []
            for index in range(steps):
                msg = cv.encode_scan(obs.scan_ranges, angle_min=angle_min, angle_increment=increment,
                                     range_min=0.0, range_max=config.ray_range, stamp_ns=index)
                scan = cv.decode_scan(msg)
                if index == 0:
                    command = agent.start(scan.ranges, scan.angles, obs.goal_bearing, obs.goal_distance)
                else:
                    command = agent.step(scan.ranges, scan.angles, obs.goal_bearing, obs.goal_distance, reward=0.0,
                                         terminated=False, truncated=False)
                episode.append((msg, PlanarPose(*obs.pose.tolist()), world.goal, command))
                obs, _, terminated, truncated, _ = world.step(command)
                if terminated or truncated:
                    break
            run.append(episode)
    return run


def test_same_commands_as_the_lockstep_agent_over_dds(random_checkpoint: Path, robot: Robot,
                                                      ros_context: object) -> None:
    """Differential over DDS (Twist, trigger on scan): odometry, then the 16-beam scan of each step; every command
    equals the lockstep learner's greedy NavigationAgent's on the same observation, memory dimension included."""
    node = policy_node(ros_context, checkpoint=str(random_checkpoint), trigger="scan")
    robot.executor.add_node(node)
    try:
        robot.connected(robot.scan_pub, robot.odom_pub, robot.goal_pub)
        compared = 0
        for episode in simulator_run(random_checkpoint, episodes=3, steps=40):
            goals = node.counters["goals"]
            robot.goal_pub.publish(st.encode_pose_stamped(*episode[0][2]))
            robot.until(lambda g=goals: node.counters["goals"] > g, "the goal")
            for msg, pose, _, expected in episode:
                odometry = node.counters["odometry"]
                robot.odom_pub.publish(st.encode_odometry(*pose))
                robot.until(lambda o=odometry: node.counters["odometry"] > o, "the odometry")
                sent = len(robot.commands)
                robot.scan_pub.publish(msg)
                robot.until(lambda s=sent: len(robot.commands) > s, "a command")
                command = robot.commands[-1][1]
                assert command == pytest.approx(expected, abs=1e-9), f"step {compared}"
                compared += 1
        assert compared > 60
        assert len({round(math.atan2(c[1], c[0]), 6) for _, c in robot.commands}) > 10, "headings vary"
    finally:
        destroy(robot, node)


def geometry(beams: int, field_of_view: float, clockwise: bool) -> tuple[float, float]:
    """(angle_min, angle_increment) of a lidar of ``beams`` over ``field_of_view`` rad centred ahead."""
    increment = field_of_view / beams
    start = -field_of_view / 2 + increment / 2
    if clockwise:
        return -start, -increment
    return start, increment


class Lidar(NamedTuple):
    beams: int
    field_of_view: float
    clockwise: bool
    stamped: bool


@pytest.mark.parametrize("lidar", [Lidar(90, 2 * math.pi, False, False), Lidar(360, 2 * math.pi, True, True),
                                   Lidar(720, 2 * math.pi, False, True), Lidar(270, 1.5 * math.pi, False, False)],
                         ids=["90", "360-clockwise-stamped", "720-stamped", "270-of-270deg"])
def test_any_lidar_drives_the_policy(random_checkpoint: Path, random_diff_drive_checkpoint: Path,
                                    ros_context: object, lidar: Lidar, spin_until: Callable[..., None]) -> None:
    """Lidars of 90, 360 (clockwise) and 720 beams, and 270 beams over 270°: each command is the in-process
    DrivingPolicy's on the same decoded scan (sectors by angle; the blind rear sector at unseen_clearance), with
    REP 117 values in the scan (+inf no return, NaN) and TwistStamped (a diff_drive checkpoint) for two of them."""
    beams, field_of_view, clockwise, stamped = lidar
    drive = "diff_drive" if stamped else "omni"
    checkpoint = random_diff_drive_checkpoint if stamped else random_checkpoint
    robot = Robot(ros_context, spin_until, stamped=stamped)
    node = policy_node(ros_context, checkpoint=str(checkpoint), trigger="scan", stamped=stamped,
                       max_linear_speed=0.22, max_angular_speed=2.84, drive=drive, robot_radius=0.105)
    robot.executor.add_node(node)
    settings = DriveSettings(checkpoint=str(checkpoint), trigger="scan", stamped=stamped, max_linear_speed=0.22,
                             max_angular_speed=2.84, drive=drive)
    reference = DrivingPolicy(settings, StateDesign(robot_radius=0.105, max_speed=0.22, robot=drive,
                                                    max_yaw_rate=2.84, control_period=settings.control_period),
                              learner=load_learner(checkpoint))
    angle_min, increment = geometry(beams, field_of_view, clockwise)
    rng = np.random.default_rng(beams)
    try:
        robot.connected(robot.scan_pub, robot.odom_pub, robot.goal_pub)
        robot.goal_pub.publish(st.encode_pose_stamped(3.0, 1.0))
        reference.set_goal(3.0, 1.0)
        robot.until(lambda: node.counters["goals"] == 1, "the goal")
        for index in range(25):
            pose = PlanarPose(0.1 * index, 0.02 * index, 0.3 - 0.05 * index)
            robot.odom_pub.publish(st.encode_odometry(*pose))
            robot.until(lambda i=index: node.counters["odometry"] > i, "the odometry")
            ranges = rng.uniform(0.12, 3.5, beams)
            ranges[rng.random(beams) < 0.1] = math.inf
            ranges[rng.random(beams) < 0.05] = math.nan
            msg = st.encode_laser_scan(ranges, angle_min=angle_min, angle_increment=increment, range_min=0.12,
                                       range_max=3.5, stamp_ns=index)
            robot.scan_pub.publish(msg)
            robot.until(lambda i=index: len(robot.commands) > i, "a command")
            scan = cv.decode_laser_scan(msg)
            expected = reference.decide(RangeScan(scan.ranges, scan.measured, scan.angle_min, scan.angle_increment),
                                        pose)
            stamp, command = robot.commands[-1]
            assert command == pytest.approx(expected.command, abs=1e-12)
            assert (stamp >= 0) == stamped
            assert math.hypot(command[0], command[1]) <= 0.22 + 1e-12 and abs(command[2]) <= 2.84
            if stamped:
                assert command[1] == 0.0, "diff drive: no sideways command"
            blind = expected.state[:8] == 0.0
            assert blind.any() == (field_of_view < 2 * math.pi), "only the blind rear sector reads 0 m"
        assert node.counters["decisions"] == 25
    finally:
        destroy(robot, node)
        robot.close()


def test_safety_zero_commands_and_bad_input(random_checkpoint: Path, robot: Robot, ros_context: object) -> None:
    """No goal: no command; goal reached: one zero command and status reached; a goal in another frame, a
    malformed scan and a non-finite odometry are rejected with a counter while the node keeps driving; shutdown
    sends a zero command; /diagnostics carries the goal status and the counters."""
    node = policy_node(ros_context, policy="straight", goal_tolerance=0.3)
    robot.executor.add_node(node)
    full = st.encode_laser_scan(np.full(16, 3.0), angle_min=-math.pi, angle_increment=math.pi / 8, range_min=0.0,
                                range_max=4.0)
    try:
        robot.connected(robot.scan_pub, robot.odom_pub, robot.goal_pub)
        robot.until(lambda: robot.statuses[-1:] == ["idle"], "idle status")
        robot.stream = (full, st.encode_odometry(0.0, 0.0, 0.0))
        robot.until(lambda: node.counters["scans"] > 5 and node.counters["odometry"] > 5, "scans and odometry")
        assert robot.commands == [], "no goal: no command"
        robot.goal_pub.publish(st.encode_pose_stamped(2.0, 0.0, frame_id="map"))
        bad_scan = st.encode_laser_scan(np.ones(3), angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=1.0)
        bad_scan.angle_increment = math.nan
        robot.scan_pub.publish(bad_scan)
        bad_odom = st.encode_odometry(0.0, 0.0, 0.0)
        bad_odom.pose.pose.position.x = math.inf
        robot.odom_pub.publish(bad_odom)
        robot.until(lambda: node.counters["rejected /goal_pose: wrong frame"] == 1
                    and node.counters["rejected /scan: malformed"] == 1
                    and node.counters["rejected /odom: malformed"] == 1, "the rejections")
        robot.goal_pub.publish(st.encode_pose_stamped(2.0, 0.0))
        robot.until(lambda: len(robot.commands) >= 3 and robot.statuses[-1] == "active", "driving")
        assert all(c == pytest.approx((2.5, 0.0, 0.0)) for _, c in robot.commands), "straight for the goal"
        robot.stream = (full, st.encode_odometry(1.8, 0.0, 0.0))
        robot.until(lambda: robot.statuses[-1] == "reached", "reached")
        robot.until(lambda: robot.commands[-1][1] == (0.0, 0.0, 0.0), "the stop")
        stopped = len(robot.commands)
        robot.until(lambda: any(s.message == "reached" for s in robot.diagnostics), "diagnostics", timeout=5.0)
        assert len(robot.commands) == stopped, "one zero command, then nothing"
        values = {kv.key: kv.value for kv in robot.diagnostics[-1].values}
        assert int(values["decisions"]) >= 3 and int(values["decision_latency_us_p99"]) > 0
        assert int(values["rejected /goal_pose: wrong frame"]) == 1
        robot.goal_pub.publish(st.encode_pose_stamped(-2.0, 0.0))
        robot.until(lambda: robot.commands[-1][1][0] < -1.0, "driving to the next goal")
    finally:
        destroy(robot, node)
    robot.until(lambda: robot.commands[-1][1] == (0.0, 0.0, 0.0), "the stop at shutdown")


def test_a_scan_with_no_usable_beam_is_no_scan(random_checkpoint: Path, robot: Robot, ros_context: object) -> None:
    """A blind sensor: an all-NaN scan (and one whose every beam is beyond its range_max) kept the policy
    ``active``, commanding full speed with every sector read as blocked. Now it is rejected as ``no usable beam``:
    the goal turns ``stale_input`` with one zero command, /diagnostics says why, and a usable scan drives again."""
    node = policy_node(ros_context, checkpoint=str(random_checkpoint), input_timeout=1e6)
    robot.executor.add_node(node)
    seeing = st.encode_laser_scan(np.full(16, 3.0), angle_min=-math.pi, angle_increment=math.pi / 8, range_min=0.0,
                                  range_max=4.0)
    odometry = st.encode_odometry(0.0, 0.0, 0.0)
    try:
        robot.connected(robot.scan_pub, robot.odom_pub, robot.goal_pub)
        robot.stream = (seeing, odometry)
        robot.goal_pub.publish(st.encode_pose_stamped(5.0, 1.0))
        robot.until(lambda: robot.statuses[-1:] == ["active"] and len(robot.commands) >= 3, "driving")
        for blind in (np.full(16, math.nan), np.full(16, 9.0)):
            robot.stream = (st.encode_laser_scan(blind, angle_min=-math.pi, angle_increment=math.pi / 8,
                                                 range_min=0.0, range_max=4.0), odometry)
            robot.until(lambda: robot.statuses[-1] == "stale_input" and robot.commands[-1][1] == (0.0, 0.0, 0.0),
                        "the stop on a blind scan")
            stopped, rejected = len(robot.commands), node.counters["rejected /scan: no usable beam"]
            robot.until(lambda seen=rejected: node.counters["rejected /scan: no usable beam"] >= seen + 10,
                        "more blind scans")
            assert len(robot.commands) == stopped, "one zero command, then nothing while blind"
            robot.until(lambda: any("no usable beam" in s.message for s in robot.diagnostics), "the reason",
                        timeout=5.0)
            robot.stream = (seeing, odometry)
            robot.until(lambda: robot.statuses[-1] == "active" and robot.commands[-1][1] != (0.0, 0.0, 0.0),
                        "driving again on a usable scan")
            robot.diagnostics.clear()
    finally:
        destroy(robot, node)


def test_a_stale_scan_stops_the_robot_within_two_control_periods(random_checkpoint: Path, ros_context: object,
                                                                 spin_until: Callable[..., None]) -> None:
    """The node in its own process from config/policy_node.yaml with use_sim_time; the test publishes /clock
    (10 ms of sim time per iteration), odometry throughout and scans until sim time 2 s. TwistStamped commands
    carry the node's sim time: the first zero command comes within two control periods of the last scan
    (input_timeout = control_period), none but zero after it; the goal status turns stale_input and /diagnostics
    warns of /scan; fresh scans drive again, and Ctrl-C sends a zero command before the node exits."""
    period = 0.1
    process = subprocess.Popen(
        [sys.executable, "-m", "fuzzy_q_ros.nodes.policy_node", "--ros-args", "--params-file", str(CONFIG),
         "-p", f"checkpoint:={random_checkpoint}", "-p", "use_sim_time:=true", "-p", "stamped:=true",
         "-p", f"control_period:={period}", "-p", f"input_timeout:={period}"], stderr=subprocess.PIPE, text=True)
    robot = Robot(ros_context, spin_until, stamped=True)
    interrupted = False
    scan = st.encode_laser_scan(np.full(360, 3.0), angle_min=0.0, angle_increment=2 * math.pi / 360, range_min=0.12,
                                range_max=3.5)
    try:
        robot.connected(robot.scan_pub, robot.odom_pub, robot.goal_pub, robot.clock_pub)
        robot.until(lambda: robot.statuses[-1:] == ["idle"], "idle status")
        robot.goal_pub.publish(st.encode_pose_stamped(50.0, 0.0))
        last_scan = None
        for tick in range(1, 400):
            now = tick * 10_000_000
            robot.clock_pub.publish(Clock(clock=cv.ns_to_stamp(now)))
            robot.odom_pub.publish(st.encode_odometry(0.0, 0.0, 0.0, stamp_ns=now))
            if now <= 2 * NS and tick % 5 == 0:
                robot.scan_pub.publish(scan)
                last_scan = now
            robot.executor.spin_once(timeout_sec=0.01)
            if now > 2 * NS and robot.statuses[-1:] == ["stale_input"] and robot.commands[-1][1] == (0.0, 0.0, 0.0):
                break
        moving = [stamp for stamp, c in robot.commands if c != (0.0, 0.0, 0.0)]
        zeros = [stamp for stamp, c in robot.commands if c == (0.0, 0.0, 0.0)]
        assert len(moving) >= 10, "the policy drove while the scan was fresh"
        assert zeros, "no zero command after the scan stopped"
        assert last_scan < zeros[0] <= last_scan + 2 * period * NS + 20_000_000
        assert max(moving) < zeros[0], "nothing but zero after the stop"
        assert "stale_input" in robot.statuses
        for later in range(tick + 1, tick + 300):
            robot.clock_pub.publish(Clock(clock=cv.ns_to_stamp(later * 10_000_000)))
            robot.executor.spin_once(timeout_sec=0.01)
            if any("/scan" in s.message and s.level == DiagnosticStatus.WARN for s in robot.diagnostics):
                break
        else:
            pytest.fail("no stale warning on /diagnostics (1 Hz of sim time)")
        for again in range(later + 1, later + 300):
            robot.clock_pub.publish(Clock(clock=cv.ns_to_stamp(again * 10_000_000)))
            robot.odom_pub.publish(st.encode_odometry(0.0, 0.0, 0.0))
            robot.scan_pub.publish(scan)
            robot.executor.spin_once(timeout_sec=0.01)
            if robot.commands[-1][1] != (0.0, 0.0, 0.0) and robot.statuses[-1] == "active":
                break
        else:
            pytest.fail("fresh scans again did not drive again")
        stopped = len(robot.commands)
        process.send_signal(signal.SIGINT)
        interrupted = True
        robot.until(lambda: len(robot.commands) > stopped and robot.commands[-1][1] == (0.0, 0.0, 0.0),
                    "the zero command at shutdown (Ctrl-C)")
    finally:
        if not interrupted:
            process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=20)
        robot.close()
    assert process.returncode == 0, err


def test_refuses_bad_parameters_naming_them(tmp_path: Path) -> None:
    for params, named in (([], "checkpoint"), (["checkpoint:=" + str(tmp_path / "missing.npz")], "missing.npz"),
                          (["policy:=straight", "drive:=tank"], "drive"),
                          (["policy:=straight", "control_period:=-1.0"], "control_period"),
                          (["policy:=straight", "max_speed:=1.0"], "max_speed")):
        args = [sys.executable, "-m", "fuzzy_q_ros.nodes.policy_node", "--ros-args", "--params-file", str(CONFIG)]
        for param in params:
            args += ["-p", param]
        result = subprocess.run(args, capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, result.stderr
        assert named in result.stderr and "Traceback" not in result.stderr



def test_any_scan_odometry_or_goal_is_used_or_rejected_with_a_reason(ros_context: object) -> None:
    """Hypothesis: scans of any length up to 1,000 beams with any angle fields, limits and range values (NaN, ±inf,
    ±1e38 included), odometry and goals at any coordinates and orientations: each message is counted once, as used
    or as rejected with its reason, and the decision that follows is a finite command within the limits."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as hs

    node = policy_node(ros_context, policy="straight", max_linear_speed=0.5, input_timeout=1e6)
    node.on_odom(st.encode_odometry(0.0, 0.0, 0.0))
    node.on_goal(st.encode_pose_stamped(3.0, 4.0))
    sent: list[tuple[float, float, float]] = []
    node.send = sent.append
    anything = hs.floats(allow_nan=True, allow_infinity=True, width=32)
    coordinate = hs.one_of(hs.floats(-10, 10), hs.floats(allow_nan=True, allow_infinity=True))

    @settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(ranges=hs.lists(anything, max_size=1000), angle_min=anything, increment=anything, range_min=anything,
           range_max=anything, pose=hs.tuples(coordinate, coordinate, coordinate, coordinate, coordinate),
           goal=hs.tuples(coordinate, coordinate))
    def check(*, ranges: list[float], angle_min: float, increment: float, range_min: float, range_max: float,
              pose: tuple[float, ...], goal: tuple[float, float]) -> None:
        scan = LaserScan(angle_min=angle_min, angle_increment=increment, range_min=range_min, range_max=range_max)
        scan.ranges = ranges
        odometry = st.encode_odometry(pose[0], pose[1], 0.0)
        odometry.pose.pose.orientation.z, odometry.pose.pose.orientation.w = pose[2], pose[3]
        odometry.pose.pose.position.z = pose[4]
        target = st.encode_pose_stamped(*goal)
        before = sum(node.counters.values())
        for callback, msg in ((node.on_scan, scan), (node.on_odom, odometry), (node.on_goal, target)):
            counted = sum(v for k, v in node.counters.items() if not k.startswith("status"))
            callback(msg)
            assert sum(v for k, v in node.counters.items() if not k.startswith("status")) == counted + 1
        node.control(decide=True)
        if sent:
            vx, vy, wz = sent[-1]
            assert math.isfinite(vx) and math.isfinite(vy) and wz == 0.0 and math.hypot(vx, vy) <= 0.5 + 1e-9
        assert sum(node.counters.values()) > before

    try:
        check()
        huge = LaserScan(angle_min=0.0, angle_increment=1e-4, range_min=0.0, range_max=1.0)
        huge.ranges = [1.0] * (cv.MAX_BEAMS + 1)
        node.on_scan(huge)
        assert node.counters["rejected /scan: malformed"] > 0
        assert node.counters["decisions"] > 10 and node.counters["rejected /odom: malformed"] > 10
    finally:
        node.destroy_node()

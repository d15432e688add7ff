"""`policy_node`: a trained checkpoint driving any ROS 2 robot from its standard topics, an adapter over
:class:`fuzzy_q_ros.navigation.driving.DrivingPolicy` (the driving contract, docs/deploy.md).

In: ``/scan`` (``sensor_msgs/LaserScan``, sensor-data QoS, any beam count, angular range and direction),
``/odom`` (``nav_msgs/Odometry``, sensor-data QoS, ``header.frame_id`` = ``odom_frame``) and ``/goal_pose``
(``geometry_msgs/PoseStamped`` in ``odom_frame``, e.g. RViz2's "2D Goal Pose"). Out: ``/cmd_vel`` (``Twist``, or
``TwistStamped`` with ``stamped``), ``/fuzzy_q/goal_status`` (``std_msgs/String``, latched: ``idle``, ``active``,
``reached`` or ``stale_input``) and ``/diagnostics``.

A timer every ``control_period`` on the node clock (sim time under ``use_sim_time``) updates the goal status and,
while the goal is ``active``, decides greedily from the newest scan and odometry (``trigger: timer``); with
``trigger: scan`` the decision is taken as each scan arrives and the timer only enforces the safety rules. On
entering ``idle``, ``reached`` or ``stale_input``, and at shutdown, one zero command is published (then nothing,
so a teleop tool on the same topic is not overridden). Messages that cannot be used (malformed, non-finite, in
another frame than ``odom_frame``) are rejected with a logged reason and a counter; the node keeps running. A scan
with no usable beam (every beam NaN or outside its limits: a blind sensor) is no scan: it is rejected as ``no usable
beam`` and replaces the last one, so the goal is ``stale_input`` (zero command) until a scan with a measurement
comes.

The subscriptions are made odometry first, then scan, then goal: an executor takes the messages that are ready
together in that order, so a scan that arrives with the odometry of the same instant is decided on with that pose,
and a goal that arrives with an older scan replaces the goal after that scan's decision, not before it.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections import Counter, deque

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from fuzzy_q_ros.core.threads import one_blas_thread
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose
from fuzzy_q_ros.navigation.driving import (
    DrivingPolicy,
    RangeScan,
    has_usable_beam,
    policy_node_parameters,
    split_parameters,
)
from msg_tools import conversions as cv
from msg_tools import rejections
from msg_tools import standard as st
from msg_tools.conversions.diagnostics import key_values
from msg_tools.parameters import declare_all

NODE_NAME = "policy_node"
ZERO = (0.0, 0.0, 0.0)


class PolicyNode(Node):
    """Subscribes the robot's scan, odometry and goal, publishes its velocity command, goal status and diagnostics."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_all(self, policy_node_parameters())
        try:
            settings, design = split_parameters(values)
            self.policy = DrivingPolicy(settings, design)
        except FuzzyQError as error:
            raise FuzzyQError(f"parameter {str(error).removeprefix('StateDesign.')}") from None
        self.settings = settings
        self.counters: Counter[str] = Counter()
        self.latencies: deque[float] = deque(maxlen=settings.latency_window)
        self.scan: RangeScan | None = None
        self.scan_time: float | None = None
        self.scan_received = 0.0
        self.blind = False
        """The last scan had no usable beam: no scan until one with a measurement comes (``stale_input``)."""
        self.pose: PlanarPose | None = None
        self.odom_time: float | None = None
        self.goal_status = ""
        self.moving = False
        self._cmd_pub = self.create_publisher(TwistStamped if settings.stamped else Twist, st.CMD_VEL_TOPIC,
                                              st.GOAL_QOS)
        self._status_pub = self.create_publisher(String, st.GOAL_STATUS_TOPIC, st.STATUS_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, cv.DIAGNOSTICS_QOS)
        self.create_subscription(Odometry, st.ODOM_TOPIC, self.on_odom, st.SENSOR_QOS)
        self.create_subscription(LaserScan, cv.SCAN_TOPIC, self.on_scan, st.SENSOR_QOS)
        self.create_subscription(PoseStamped, st.GOAL_POSE_TOPIC, self.on_goal, st.GOAL_QOS)
        self.create_timer(settings.control_period, self.on_timer)
        self.create_timer(cv.DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)
        self.set_status("idle")
        kind = "straight for the goal" if self.policy.learner is None else \
            f"greedily on the {self.policy.learner.value_function.checkpoint_kind} rule base of {settings.checkpoint}"
        d = self.policy.design
        self.get_logger().info(f"driving the {settings.drive} robot {kind}; /cmd_vel as "
                               f"{'TwistStamped' if settings.stamped else 'Twist'}, every "
                               f"{settings.control_period} s ({settings.trigger}); state design "
                               f"({settings.state_design if self.policy.learner is not None else 'parameters'}): "
                               f"{d.sectors} sectors, clearance {list(d.clearance_centres)} m, distance "
                               f"{list(d.distance_centres)} m, memory "
                               f"{[round(c, 4) for c in d.memory_centres] if d.memory else 'none'}, progress "
                               f"deficit {list(d.progress_centres) if d.progress else 'none'} m, follow side "
                               f"{list(d.side_centres) if d.side else 'none'}, {d.actions} actions")

    def now(self) -> float:
        """The node clock in seconds (sim time under ``use_sim_time``)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def reject(self, topic: str, reason: str, error: FuzzyQError | str) -> None:
        """Count and log a rejected message (:func:`msg_tools.rejections.reject`); the node keeps running."""
        rejections.reject(self, self.counters, topic, reason, error)

    def on_scan(self, msg: LaserScan) -> None:
        received = time.perf_counter()
        try:
            scan = cv.decode_laser_scan(msg)
        except FuzzyQError as error:
            self.reject(cv.SCAN_TOPIC, "malformed", error)
            return
        if not has_usable_beam(scan.measured):
            self.scan, self.scan_time, self.blind = None, None, True
            self.reject(cv.SCAN_TOPIC, "no usable beam", f"none of its {scan.measured.size} beams is a measurement "
                                                         "(NaN or outside [range_min, range_max]): no scan")
            self.control(decide=False)
            return
        self.counters["scans"] += 1
        self.scan = RangeScan(scan.ranges, scan.measured, scan.angle_min, scan.angle_increment)
        self.scan_time, self.scan_received, self.blind = self.now(), received, False
        if self.settings.trigger == "scan":
            self.control(decide=True)

    def on_odom(self, msg: Odometry) -> None:
        try:
            pose = st.decode_odometry(msg)
        except FuzzyQError as error:
            self.reject(st.ODOM_TOPIC, "malformed", error)
            return
        if pose.frame_id != self.settings.odom_frame:
            self.reject(st.ODOM_TOPIC, "wrong frame", f"frame {pose.frame_id!r}, expected {self.settings.odom_frame!r}")
            return
        self.counters["odometry"] += 1
        self.pose, self.odom_time = pose.pose, self.now()

    def on_goal(self, msg: PoseStamped) -> None:
        try:
            goal = st.decode_pose_stamped(msg)
        except FuzzyQError as error:
            self.reject(st.GOAL_POSE_TOPIC, "malformed", error)
            return
        if goal.frame_id != self.settings.odom_frame:
            self.reject(st.GOAL_POSE_TOPIC, "wrong frame",
                        f"frame {goal.frame_id!r}, expected {self.settings.odom_frame!r} (no tf2 here)")
            return
        x, y, _ = goal.pose
        self.policy.set_goal(x, y)
        self.counters["goals"] += 1
        self.get_logger().info(f"new goal ({x:.3f}, {y:.3f}) in {goal.frame_id}", throttle_duration_sec=1.0)
        self.control(decide=False)

    def on_timer(self) -> None:
        self.control(decide=self.settings.trigger == "timer")

    def control(self, *, decide: bool) -> None:
        """Update the goal status; stop once on leaving ``active``; decide and command while active (``decide``)."""
        status = self.policy.status(self.now(), self.scan_time, self.odom_time, self.pose)
        self.set_status(status)
        if status != "active":
            if self.moving:
                self.send(ZERO)
                self.moving = False
            return
        if not decide:
            return
        decision = self.policy.decide(self.scan, self.pose)
        self.send(decision.command)
        self.moving = True
        self.counters["decisions"] += 1
        self.latencies.append(time.perf_counter() - self.scan_received)

    def send(self, command: tuple[float, float, float]) -> None:
        if self.settings.stamped:
            msg = st.encode_twist_stamped(command, stamp_ns=self.get_clock().now().nanoseconds,
                                          frame_id=self.settings.robot_frame)
        else:
            msg = st.encode_twist(command)
        self._cmd_pub.publish(msg)

    def set_status(self, status: str) -> None:
        """Publish the goal status when it changes (and log it)."""
        if status == self.goal_status:
            return
        self.goal_status = status
        self._status_pub.publish(String(data=status))
        self.counters[f"status {status}"] += 1
        self.get_logger().info(f"goal status: {status}{self._stale_inputs()}")

    def _stale_inputs(self) -> str:
        if self.goal_status != "stale_input":
            return ""
        now, timeout = self.now(), self.settings.input_timeout
        stale = [name for name, at in (("/scan", self.scan_time), ("/odom", self.odom_time))
                 if at is None or now - at > timeout]
        blind = "; the last /scan had no usable beam" if self.blind else ""
        return f" ({', '.join(stale)} older than {timeout} s or never received{blind})"

    def publish_diagnostics(self) -> None:
        counters = dict(sorted(self.counters.items()))
        if self.latencies:
            p50, p99 = np.percentile(np.fromiter(self.latencies, float), [50, 99])
            counters["decision_latency_us_p50"] = round(p50 * 1e6)
            counters["decision_latency_us_p99"] = round(p99 * 1e6)
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if self.goal_status == "stale_input" else DiagnosticStatus.OK,
            name=NODE_NAME, message=f"{self.goal_status}{self._stale_inputs()}", hardware_id=self.settings.drive,
            values=key_values(counters))
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(msg)

    def destroy_node(self) -> None:
        """Stop the robot (one zero command) before the node goes."""
        if self.context.ok():
            self.send(ZERO)
        super().destroy_node()


STOP_POLL_S = 0.1
"""Longest wait of one spin of ``main``, so that a stop signal is acted on within this wall time."""


def main(args: list[str] | None = None) -> None:
    """Console script ``policy_node``: the Jazzy ``main()`` with rclpy's signal handlers off. Ctrl-C and SIGTERM
    (as a launcher stops a node) only set a flag that the spin loop checks, so the spin ends while the context is
    still up and the zero command of :meth:`PolicyNode.destroy_node` goes out; an invalid parameter prints
    ``policy_node: error: …`` (exit 2)."""
    one_blas_thread()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    node = None
    try:
        node = PolicyNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=STOP_POLL_S)
    except ExternalShutdownException:
        pass
    except FuzzyQError as error:
        print(f"{NODE_NAME}: error: {error}", file=sys.stderr)
        sys.exit(2)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()

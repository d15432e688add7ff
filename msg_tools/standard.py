"""The standard topics of a ROS 2 robot as numpy and back: ``sensor_msgs/LaserScan`` ``/scan``,
``nav_msgs/Odometry`` ``/odom``, ``geometry_msgs/PoseStamped`` ``/goal_pose`` and ``/cmd_vel`` as ``Twist`` or
``TwistStamped`` (docs/deploy.md).

A robot's ``/scan`` is decoded by the one LaserScan decoder, :func:`msg_tools.conversions.scan.decode_laser_scan`
(any beam count, any angles, the REP 117 beam rule); this module encodes one for tests and simulators. The pose
decoders keep the frame for the caller to check and refuse only what cannot be read: a message of the wrong type, a
pose that is not finite, an orientation that is no rotation. Planar poses: :class:`fuzzy_q_ros.geometry.PlanarPose`
(REP 103 axes, yaw from the quaternion) with their stamp and frame as :class:`fuzzy_q_ros.geometry.StampedPose`.
"""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Quaternion, Twist, TwistStamped
from nav_msgs.msg import Odometry
from numpy.typing import ArrayLike
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose, StampedPose
from msg_tools.conversions.stamps import NS_PER_S

ODOM_TOPIC = "/odom"
GOAL_POSE_TOPIC = "/goal_pose"
CMD_VEL_TOPIC = "/cmd_vel"
GOAL_STATUS_TOPIC = "/fuzzy_q/goal_status"

SENSOR_QOS = qos_profile_sensor_data
"""/scan and /odom subscriptions: BEST_EFFORT, KEEP_LAST 5, VOLATILE (rclpy's sensor-data profile), which matches
reliable and best-effort publishers alike."""
GOAL_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                      durability=DurabilityPolicy.VOLATILE)
"""/goal_pose and /cmd_vel: RELIABLE, KEEP_LAST 10, VOLATILE, as RViz2's goal tool, teleop and Nav2 use."""
ODOM_QOS = GOAL_QOS
"""/odom as a simulator publishes it (RELIABLE, KEEP_LAST 10, VOLATILE, as Gazebo's odometry publisher): the
sensor-data subscription of a driver matches it, and a reliable reader loses no pose."""
STATUS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/fuzzy_q/goal_status: the latest status, latched for late subscribers."""

MAX_COORDINATE = 1e6
"""Largest planar coordinate of a pose (m): a robot and its goal are within a thousand kilometres of the origin."""


def _ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def _time(ns: int) -> Time:
    if ns < 0:
        raise FuzzyQError(f"a stamp must be >= 0 ns, got {ns}")
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def yaw_of(q: Quaternion) -> float:
    """The yaw (rad, in (-π, π]) of an orientation quaternion; a non-finite or zero quaternion -> FuzzyQError."""
    x, y, z, w = q.x, q.y, q.z, q.w
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or norm < 1e-9:
        raise FuzzyQError(f"orientation ({x}, {y}, {z}, {w}) is not a rotation")
    return math.atan2(2.0 * (w * z + x * y), norm * norm - 2.0 * (y * y + z * z))


def quaternion_of(yaw: float) -> Quaternion:
    """The quaternion of a rotation by ``yaw`` (rad) about +z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def encode_laser_scan(ranges: ArrayLike, *, angle_min: float, angle_increment: float, range_min: float,
                      range_max: float, stamp_ns: int = 0, frame_id: str = "base_scan") -> LaserScan:
    """The LaserScan of (K,) ``ranges`` (m, REP 117 values allowed); ``angle_max`` follows from K."""
    values = np.asarray(ranges, dtype=np.float32)
    if values.ndim != 1 or values.size == 0:
        raise FuzzyQError(f"scan ranges must be a non-empty 1-D array, got shape {values.shape}")
    msg = LaserScan()
    msg.header.stamp = _time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.angle_min = float(angle_min)
    msg.angle_increment = float(angle_increment)
    msg.angle_max = float(angle_min + angle_increment * (values.size - 1))
    msg.range_min, msg.range_max = float(range_min), float(range_max)
    msg.ranges = array.array("f", values.tobytes())
    return msg


def _planar(position: object, orientation: Quaternion, frame_id: str, stamp: Time) -> StampedPose:
    x, y = float(position.x), float(position.y)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(position.z)):
        raise FuzzyQError(f"position ({x}, {y}, {position.z}) must be finite")
    if max(abs(x), abs(y)) > MAX_COORDINATE:
        raise FuzzyQError(f"position ({x:.6g}, {y:.6g}) is farther than {MAX_COORDINATE:g} m from the origin")
    return StampedPose(PlanarPose(x, y, yaw_of(orientation)), _ns(stamp), frame_id)


def decode_odometry(msg: Odometry) -> StampedPose:
    """The robot's planar pose of an Odometry (``pose.pose``) in ``header.frame_id`` at its stamp; a position that is
    not finite or beyond :data:`MAX_COORDINATE` -> FuzzyQError."""
    if not isinstance(msg, Odometry):
        raise FuzzyQError(f"expected a nav_msgs/Odometry, got {type(msg).__name__}")
    pose = msg.pose.pose
    return _planar(pose.position, pose.orientation, msg.header.frame_id, msg.header.stamp)


def encode_odometry(x: float, y: float, yaw: float, *, stamp_ns: int = 0, frame_id: str = "odom",
                    child_frame_id: str = "base_link", twist: ArrayLike = (0.0, 0.0, 0.0)) -> Odometry:
    """An Odometry with the planar pose ``(x, y, yaw)`` (m, m, rad) in ``frame_id`` and the planar ``twist``
    ``(vx, vy, wz)`` (m/s, m/s, rad/s) in ``child_frame_id`` (zero by default); a non-finite twist -> FuzzyQError."""
    msg = Odometry()
    msg.header.stamp = _time(stamp_ns)
    msg.header.frame_id, msg.child_frame_id = frame_id, child_frame_id
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
    msg.pose.pose.orientation = quaternion_of(yaw)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = _finite(twist)
    return msg


def decode_odometry_twist(msg: Odometry) -> np.ndarray:
    """The planar twist of an Odometry as the (3,) ``(linear.x, linear.y, angular.z)`` in ``child_frame_id``."""
    twist = msg.twist.twist
    return np.array((twist.linear.x, twist.linear.y, twist.angular.z))


def decode_pose_stamped(msg: PoseStamped) -> StampedPose:
    """The planar pose of a PoseStamped (RViz2's "2D Goal Pose") in its frame at its stamp; -> FuzzyQError if not
    finite."""
    if not isinstance(msg, PoseStamped):
        raise FuzzyQError(f"expected a geometry_msgs/PoseStamped, got {type(msg).__name__}")
    return _planar(msg.pose.position, msg.pose.orientation, msg.header.frame_id, msg.header.stamp)


def encode_pose_stamped(x: float, y: float, yaw: float = 0.0, *, stamp_ns: int = 0,
                        frame_id: str = "odom") -> PoseStamped:
    """A PoseStamped at the planar pose ``(x, y, yaw)`` in ``frame_id``."""
    msg = PoseStamped()
    msg.header.stamp = _time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    msg.pose.orientation = quaternion_of(yaw)
    return msg


def _finite(command: ArrayLike) -> tuple[float, float, float]:
    vx, vy, wz = (float(v) for v in command)
    if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(wz)):
        raise FuzzyQError(f"velocity must be finite, got ({vx}, {vy}, {wz})")
    return vx, vy, wz


def encode_twist(command: ArrayLike) -> Twist:
    """The Twist of a planar command ``(vx, vy, wz)`` (m/s, m/s, rad/s in base_link); non-finite -> FuzzyQError."""
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = _finite(command)
    return msg


def encode_twist_stamped(command: ArrayLike, *, stamp_ns: int, frame_id: str = "base_link") -> TwistStamped:
    """The TwistStamped of a planar command, stamped ``stamp_ns`` in ``frame_id``."""
    msg = TwistStamped()
    msg.header.stamp = _time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.twist = encode_twist(command)
    return msg


def decode_twist(msg: Twist | TwistStamped) -> np.ndarray:
    """A Twist or TwistStamped as the (3,) ``(linear.x, linear.y, angular.z)``."""
    twist = msg.twist if isinstance(msg, TwistStamped) else msg
    return np.array((twist.linear.x, twist.linear.y, twist.angular.z))

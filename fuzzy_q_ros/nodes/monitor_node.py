"""monitor_node: streams a training run to rerun (``.rrd`` file and/or live viewer); the only place that logs.

Subscribes to the learner's results (``/fuzzy_q/episode``, ``/fuzzy_q/singular_values``, ``/fuzzy_q/reduction``)
and the world state (``/fuzzy_q/pose`` and ``/fuzzy_q/scan_sampled``, which the sim publishes only every
``pose_every_n_steps`` steps and at episode ends, and ``/fuzzy_q/arena`` at every reset) and hands plain data to
:class:`fuzzy_q_ros.recording.Recording`. It never slows the learner: it reads no full-rate topic (not ``/scan``,
not ``/goal``: the line towards the goal is drawn from the pose and the goal position of the episode's arena), its
subscriptions are KEEP_LAST (a reliable writer drops the oldest sample instead of waiting for a slow reader), the
arena and the sampled state are taken on :mod:`msg_tools.hot_path`'s lean path (the arena first, so that the poses
of a new episode find its goal), the arena view is drawn only every ``arena_every_n_steps`` poses, robot frames,
scenes and episodes are buffered and sent to rerun as columns (at least once a second), and rerun batches and
writes on its own thread. Every message is decoded on arrival, with the limits of docs/topics.md (counts within
2**53, rates within [0, 1], finite values): one that is malformed or out of range is counted per topic, logged
(throttled) and skipped, so no value on any topic it reads (nor a latched one replayed to a restarted monitor) can
reach rerun unchecked; ``accepted <topic>`` + ``rejected <topic>`` = messages taken. The counters go to
``/diagnostics`` at 1 Hz.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Generic, TypeVar

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import StampedPose
from fuzzy_q_ros.recording import Rays, Recording
from msg_tools import conversions as cv
from msg_tools import hot_path
from msg_tools.parameters import declare_all

PARAMETERS = {"recording_path": "fuzzy_q.rrd", "serve_web_viewer": False, "bind_address": "127.0.0.1",
              "web_viewer_port": 9090, "grpc_port": 9876, "arena_every_n_steps": 2, "robot_radius": 0.2}
"""Every parameter of the node with its default (descriptions and ranges: :mod:`msg_tools.parameters`)."""
RECENT = 64
"""Sampled scans (and arena goals) kept by stamp for the poses still to come (messages of one step arrive on
separate topics)."""
T = TypeVar("T")


class Recent(Generic[T]):
    """The items of the last :data:`RECENT` stamps (ns), in arrival order; older ones are forgotten."""

    def __init__(self) -> None:
        self._items: dict[int, T] = {}

    def put(self, stamp_ns: int, item: T) -> None:
        """Keep ``item`` under its stamp, forgetting the oldest beyond :data:`RECENT` entries."""
        self._items[stamp_ns] = item
        if len(self._items) > RECENT:
            del self._items[next(iter(self._items))]

    def at(self, stamp_ns: int) -> T | None:
        """The item of exactly this stamp (None: none kept)."""
        return self._items.get(stamp_ns)

    def newest_until(self, stamp_ns: int) -> T | None:
        """The item of the newest stamp not after ``stamp_ns`` (None: none kept)."""
        earlier = [stamp for stamp in self._items if stamp <= stamp_ns]
        return self._items[max(earlier)] if earlier else None


class MonitorNode(Node):
    """Thin adapter: decode with :mod:`msg_tools.conversions`, log with :class:`Recording`."""

    def __init__(self, **kwargs) -> None:
        super().__init__("monitor_node", **kwargs)
        values = declare_all(self, PARAMETERS)
        recording_path, serve = values["recording_path"], values["serve_web_viewer"]
        web_port, bind = values["web_viewer_port"], values["bind_address"]
        self.every_n = values["arena_every_n_steps"]
        if self.every_n < 1:
            raise FuzzyQError(f"arena_every_n_steps must be >= 1, got {self.every_n}")
        self.recording = Recording(
            recording_path or None, serve=serve, grpc_port=values["grpc_port"], web_port=web_port,
            robot_radius=values["robot_radius"], bind=bind,
        )
        self.rejected: Counter[str] = Counter()
        self.logged: Counter[str] = Counter()
        self.episode: int | None = None
        self.poses = 0
        self.accepted: Counter[str] = Counter()
        self.scans: Recent[cv.Scan] = Recent()
        """The sampled scans, keyed by their step's stamp."""
        self.goals: Recent[tuple[float, float]] = Recent()
        """The goal position (world frame, m) of each episode's arena, keyed by the reset stamp."""
        self.pending: StampedPose | None = None
        self.sim_time_ns = 0
        """The newest sim-time stamp seen on any stamped topic: the time of messages that carry none (the
        singular values, a Float64MultiArray), since the learner publishes them at a step of the run."""
        self.hot = hot_path.HotCallbackGroup()
        subscriptions = (
            (DiagnosticArray, cv.EPISODE_TOPIC, self.on_episode, cv.STATE_QOS, None),
            (Float64MultiArray, cv.SINGULAR_VALUES_TOPIC, self.on_singular_values, cv.STATE_QOS, None),
            (DiagnosticArray, cv.REDUCTION_TOPIC, self.on_reduction, cv.STATE_QOS, None),
            (MarkerArray, cv.ARENA_TOPIC, self.on_arena, cv.ARENA_QOS, self.hot),
            (PoseStamped, cv.POSE_TOPIC, self.on_pose, cv.STATE_SUBSCRIPTION_QOS, self.hot),
        )
        for msg_type, topic, callback, qos, group in subscriptions:
            self.create_subscription(msg_type, topic, callback, qos, callback_group=group)
        # Serialized: the beam count is read from the message before its beams, so a 10^6-beam scan costs O(1).
        self.create_subscription(LaserScan, cv.SCAN_SAMPLED_TOPIC, self.on_scan, cv.STATE_SUBSCRIPTION_QOS,
                                 callback_group=self.hot, raw=True)
        self.diagnostics = self.create_publisher(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, cv.DIAGNOSTICS_QOS)
        self.create_timer(1.0, self.on_second)
        target = recording_path or "no file"
        self.get_logger().info(f"recording to {target}" + (f", live viewer on {bind}:{web_port}" if serve else ""))

    def reject(self, topic: str, error: FuzzyQError) -> None:
        """Count and report a malformed message; the node keeps running."""
        self.rejected[topic] += 1
        self.get_logger().warning(f"rejected a message on {topic}: {error}", throttle_duration_sec=1.0)

    def decoded(self, topic: str, decode: Callable[[object], T], msg: object) -> T | None:
        """``decode(msg)``, or None for a malformed message (counted and reported by :meth:`reject`)."""
        try:
            decoded = decode(msg)
        except FuzzyQError as error:
            self.reject(topic, error)
            return None
        self.accepted[topic] += 1
        return decoded

    def at_stamp(self, stamp: Time) -> int:
        """A message's stamp in ns, which becomes the newest sim time seen if it is newer."""
        stamp_ns = cv.stamp_to_ns(stamp)
        self.sim_time_ns = max(self.sim_time_ns, stamp_ns)
        return stamp_ns

    def on_episode(self, msg: DiagnosticArray) -> None:
        results = self.decoded(cv.EPISODE_TOPIC, cv.decode_episodes, msg)
        if results is None:
            return
        stamp = self.at_stamp(msg.header.stamp)
        for result in results:
            self.episode = result.episode
            self.recording.log_episode(
                stamp,
                episode=result.episode,
                outcome=result.outcome,
                episode_return=result.episode_return,
                length=result.length,
                success_rate=result.success_rate,
                collision_rate=result.collision_rate,
                timeout_rate=result.timeout_rate,
                epsilon=result.epsilon,
            )
        self.logged["episodes"] += len(results)

    def on_singular_values(self, msg: Float64MultiArray) -> None:
        modes = self.decoded(cv.SINGULAR_VALUES_TOPIC, cv.decode_singular_values, msg)
        if modes is None:
            return
        self.recording.log_singular_values(self.sim_time_ns, modes, episode=self.episode)
        self.logged["singular_values"] += 1

    def on_reduction(self, msg: DiagnosticArray) -> None:
        info = self.decoded(cv.REDUCTION_TOPIC, cv.decode_reduction, msg)
        if info is None:
            return
        self.recording.log_reduction(self.at_stamp(msg.header.stamp), error_bound=info.error_bound,
                                     stored_full=info.stored_full, stored_reduced=info.stored_reduced,
                                     ranks=info.ranks, sets=info.sets, episode=self.episode)
        self.logged["reductions"] += 1

    def on_arena(self, msg: MarkerArray) -> None:
        arena = self.decoded(cv.ARENA_TOPIC, cv.decode_arena, msg)
        if arena is None:
            return
        stamp = self.at_stamp(msg.markers[0].header.stamp)
        self.goals.put(stamp, (float(arena.goal[0]), float(arena.goal[1])))
        self.recording.log_arena(stamp, cylinders=arena.cylinders, boxes=arena.boxes, walls=arena.walls,
                                 goal=arena.goal, goal_radius=arena.goal_radius, layout=arena.layout)
        self.logged["arenas"] += 1

    def on_pose(self, msg: PoseStamped) -> None:
        pose = self.decoded(cv.POSE_TOPIC, cv.decode_pose, msg)
        if pose is None:
            return
        self.poses += 1
        self.sim_time_ns = max(self.sim_time_ns, pose.stamp_ns)
        self.recording.add_trail_point(pose.stamp_ns, pose.pose.x, pose.pose.y)
        if (self.poses - 1) % self.every_n:
            return
        if self.pending is not None:
            self.log_robot(self.pending, None)
        scan = self.scans.at(pose.stamp_ns)
        if scan is not None:
            self.log_robot(pose, scan)
        else:
            self.pending = pose

    def on_scan(self, msg: bytes) -> None:
        scan = self.decoded(cv.SCAN_SAMPLED_TOPIC, cv.decode_scan, msg)
        if scan is None:
            return
        self.scans.put(scan.stamp_ns, scan)
        if self.pending is not None and scan.stamp_ns >= self.pending.stamp_ns:
            pose, self.pending = self.pending, None
            self.log_robot(pose, scan if scan.stamp_ns == pose.stamp_ns else None)

    def log_robot(self, stamped: StampedPose, scan: cv.Scan | None) -> None:
        """Draw the robot at the ``stamped`` pose with the rays of the scan of the same stamp (if one is at hand)."""
        self.pending = None
        rays = None if scan is None else Rays(scan.angles, scan.ranges, scan.returned)
        pose = stamped.pose
        self.recording.log_robot(stamped.stamp_ns, x=pose.x, y=pose.y, yaw=pose.yaw, rays=rays,
                                 goal=self.goal_at(stamped.stamp_ns))
        self.logged["robot_frames"] += 1

    def goal_at(self, stamp_ns: int) -> tuple[float, float] | None:
        """The goal of the episode a step belongs to: that of the newest arena not newer than the step (None
        before the first arena, or when the step's arena has not arrived yet and is the first one)."""
        return self.goals.newest_until(stamp_ns)

    def on_second(self) -> None:
        """1 Hz: hand rerun what the recording has buffered (so a live viewer lags by about a second at most) and
        publish the counters."""
        self.recording.send_buffered()
        self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        counters = {f"accepted {topic}": count for topic, count in sorted(self.accepted.items())}
        counters.update({f"rejected {topic}": count for topic, count in sorted(self.rejected.items())})
        counters.update({f"logged {kind}": count for kind, count in sorted(self.logged.items())})
        message = f"{sum(self.rejected.values())} messages rejected"
        self.diagnostics.publish(
            cv.encode_counters("monitor_node", counters, self.get_clock().now().nanoseconds, message)
        )

    def destroy_node(self) -> None:
        self.recording.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Console script ``monitor_node`` (:func:`msg_tools.hot_path.run_node`)."""
    hot_path.run_node(MonitorNode, "monitor_node", args)


if __name__ == "__main__":
    main()

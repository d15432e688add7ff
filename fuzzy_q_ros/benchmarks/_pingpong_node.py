"""The peers of `fuzzy_q bench graph`'s rclpy baselines (no work between a message in and the answer out).

``pingpong`` answers every LaserScan on ``/bench/scan`` with a Twist on ``/bench/cmd_vel`` (the graph's message types
and QoS; message objects and ``rclpy.spin``: bare rclpy). ``lockstep`` is the learner's side of a lockstep step with
the graph's messages, moved as the graph's nodes move them (serialized, on the lean spin loop of
:mod:`msg_tools.hot_path`): it takes a LaserScan on ``/bench/lockstep/scan``, a LaserScan on ``/bench/lockstep/goal``
and a DiagnosticArray on ``/bench/lockstep/step`` (the learner's reader QoS) and, once one of each has come since its
last answer, sends a TwistStamped on ``/bench/lockstep/cmd_vel`` (the learner's command QoS).
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import LaserScan

from msg_tools import conversions as cv
from msg_tools import hot_path

SCAN_TOPIC = "/bench/scan"
CMD_TOPIC = "/bench/cmd_vel"
LOCKSTEP_TOPICS = {"scan": "/bench/lockstep/scan", "goal": "/bench/lockstep/goal", "step": "/bench/lockstep/step"}
"""The three topics the lockstep driver sends per step, by the real topic they stand for."""
LOCKSTEP_CMD_TOPIC = "/bench/lockstep/cmd_vel"


class PingPongPeer(Node):
    """One Twist out per LaserScan in."""

    def __init__(self) -> None:
        super().__init__("bench_pingpong_peer")
        self.publisher = self.create_publisher(Twist, CMD_TOPIC, cv.COMMAND_QOS)
        self.reply = Twist()
        self.create_subscription(LaserScan, SCAN_TOPIC, self.on_scan, cv.STATE_QOS)

    def on_scan(self, _scan: LaserScan) -> None:
        self.publisher.publish(self.reply)


class LockstepPeer(Node):
    """One serialized TwistStamped out per scan, goal and step status in (in any order, taken serialized)."""

    def __init__(self) -> None:
        super().__init__("bench_lockstep_peer")
        self.publisher = self.create_publisher(TwistStamped, LOCKSTEP_CMD_TOPIC, cv.COMMAND_QOS)
        self.reply = cv.serialize_command((0.0, 0.0, 0.0), 0)
        self.arrived: set[str] = set()
        self.hot = hot_path.HotCallbackGroup()
        for slot, msg_type in (("scan", LaserScan), ("goal", LaserScan), ("step", DiagnosticArray)):
            self.create_subscription(msg_type, LOCKSTEP_TOPICS[slot], lambda _msg, slot=slot: self.on_message(slot),
                                     cv.STATE_READER_QOS, callback_group=self.hot, raw=True)

    def on_message(self, slot: str) -> None:
        self.arrived.add(slot)
        if len(self.arrived) == len(LOCKSTEP_TOPICS):
            self.arrived.clear()
            self.publisher.publish(self.reply)


def main(args: list[str] | None = None) -> None:
    """Spin the peer named by the first argument (``pingpong`` when none) until Ctrl-C or shutdown: the ping-pong
    peer with ``rclpy.spin`` (bare rclpy), the lockstep peer on the lean path."""
    argv = sys.argv[1:] if args is None else args
    if argv and argv[0] == "lockstep":
        hot_path.run_node(LockstepPeer, "bench_lockstep_peer", args)
    else:
        hot_path.run_node(PingPongPeer, "bench_pingpong_peer", args, lean=hot_path.never_lean)


if __name__ == "__main__":
    main()

"""The fuzz part of ``fuzzy_q bench reliability``: every subscribed topic of sim_node, learner_node and monitor_node
fed random and absurd messages over DDS (the nodes in this process, a feeder node beside them, loopback, a private
domain), one at a time so that none is dropped by a KEEP_LAST history.

Each message is drawn from a seeded generator: a plausible message of the topic (near the stamp the node expects,
so that it reaches the pairing or the world), the same with absurd values (1e308, NaN, infinities, 10**400,
10**30, texts of 5,000 digits), or garbage and damaged bytes on the serialized subscriptions. ``fuzz_messages`` is
the smallest count sent to one topic, ``fuzz_crashes`` the exceptions that left a node's callback,
``fuzz_uncounted`` the messages a node took without counting them or never took (sent minus counted, summed over
the topics). :class:`Feeder` and the accounting (:func:`sim_unsettled`, :func:`learner_unsettled`) are shared with
test/ros/test_fuzz_topics.py, the same property with hypothesis at 1,000 messages per topic.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

PERIOD = 100_000_000
"""The simulated step, in nanoseconds: the stamps a node expects advance by it."""
SUBSCRIBE_TIMEOUT_S = 30.0
TAKE_TIMEOUT_S = 10.0
"""Seconds a node may take to take one message before it counts as lost."""
LEARNER_SETTLED = ("stale", "repeated", "future", "duplicate", "window full", "filed")
"""learner_node's counters of the messages it took without rejecting them."""
ABSURD = (1e308, -1e308, math.nan, math.inf, -math.inf, 5e-324, 0.0, 1e6, -1e6)
TEXTS = ("1" + "0" * 400, str(10**30), "9" * 5000, "1e308", "-1e308", "nan", "inf", "-1", "0", "1", "", "abc",
         "2,3", "0,0")


class Draw:
    """Random values, absurd ones half of the time."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def chance(self, p: float = 0.5) -> bool:
        return bool(self.rng.random() < p)

    def pick(self, options: tuple | list) -> Any:
        return options[int(self.rng.integers(len(options)))]

    def f64(self) -> float:
        return self.pick(ABSURD) if self.chance() else float(self.rng.normal(0.0, 5.0))

    def f32(self) -> float:
        value = self.f64()
        return value if not math.isfinite(value) or abs(value) < 3e38 else math.copysign(3e38, value)

    def text(self) -> str:
        return self.pick(TEXTS) if self.chance() else repr(self.f64())

    def stamp(self, base: int) -> tuple[int, int]:
        if self.chance(0.7):
            return divmod(max(0, base + int(self.rng.integers(-2, 13)) * PERIOD), 1_000_000_000)
        return int(self.rng.integers(-2**31, 2**31)), int(self.rng.integers(0, 2**32))

    def garbage(self, data: bytes) -> bytes:
        """Random bytes, or ``data`` cut and with a byte flipped."""
        if self.chance():
            return self.rng.bytes(int(self.rng.integers(0, 120)))
        damaged = bytearray(data)
        if damaged:
            damaged[int(self.rng.integers(len(damaged)))] ^= 0xFF
        return bytes(damaged[:int(self.rng.integers(len(damaged) + 1))])


def scan_bytes(draw: Draw, base: int, beams: int = 16) -> bytes:
    from msg_tools import cdr
    from msg_tools import conversions as cv

    k = beams if draw.chance(0.8) else int(draw.rng.integers(0, 40))
    ranges = np.where(draw.rng.random(k) < 0.9, draw.rng.uniform(0.0, 5.0, k), np.inf).astype(np.float32)
    if draw.chance(0.3) and k:
        ranges[int(draw.rng.integers(k))] = draw.f32()
    angle_min, increment = cv.ring_angles(max(k, 1))
    angles = [angle_min, angle_min + (k - 1) * increment, increment]
    limits = [0.0, 4.0]
    if draw.chance(0.3):
        (angles if draw.chance() else limits)[0] = draw.f32()
    return cdr.laser_scan(cdr.ScanFields(*draw.stamp(base), "base_link", *angles, 0.0, 0.1, *limits, ranges,
                                         np.zeros(0, np.float32)))


def goal_bytes(draw: Draw, base: int) -> bytes:
    from msg_tools import cdr

    bearing = draw.f32() if draw.chance(0.3) else float(draw.rng.uniform(-3.1, 3.1))
    distance = draw.f32() if draw.chance(0.3) else float(draw.rng.uniform(0.0, 11.0))
    beams = 1 if draw.chance(0.9) else int(draw.rng.integers(0, 3))
    return cdr.laser_scan(cdr.ScanFields(*draw.stamp(base), "base_link", bearing, bearing, 0.0, 0.0, 0.0, 0.0, 11.3,
                                         np.full(beams, distance, np.float32), np.zeros(0, np.float32)))


def status_bytes(draw: Draw, base: int) -> bytes:
    from msg_tools import cdr
    from msg_tools import conversions as cv

    outcome = draw.pick(cv.OUTCOMES)
    values = [("episode", str(int(draw.rng.integers(0, 3)))), ("step", str(int(draw.rng.integers(0, 200)))),
              ("reward", repr(draw.f64() if draw.chance(0.3) else float(draw.rng.uniform(-1.0, 1.0)))),
              ("terminated", "1" if outcome in ("goal", "collision") else "0"),
              ("truncated", "1" if outcome == "timeout" else "0")]
    if outcome == "reset":
        values[1], values[2] = ("step", "0"), ("reward", "0.0")
    if draw.chance(0.3):
        values[int(draw.rng.integers(len(values)))] = (draw.pick([key for key, _ in values]), draw.text())
    name = "sim_node/step" if draw.chance(0.9) else draw.text()
    return cdr.diagnostic_array(*draw.stamp(base), "", [cdr.StatusFields(0, name, outcome, "", values)])


def command_bytes(draw: Draw, current: int) -> bytes:
    from msg_tools import cdr

    sec, nanosec = draw.stamp(current) if draw.chance(0.6) else divmod(current, 1_000_000_000)
    linear = (draw.f64() if draw.chance(0.4) else float(draw.rng.uniform(-3.0, 3.0)), draw.f64(), draw.f64())
    return cdr.twist_stamped(sec, nanosec, "base_link", linear, (draw.f64(), draw.f64(), draw.f64()))


def report(draw: Draw, name: str, keys: tuple[str, ...], plausible: dict[str, str], message: str) -> object:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    values = dict(plausible)
    for _ in range(int(draw.rng.integers(0, 3))):
        values[draw.pick(keys)] = draw.text()
    status = DiagnosticStatus(name=name if draw.chance(0.9) else draw.text(), message=message,
                              values=[KeyValue(key=key, value=value) for key, value in values.items()])
    return DiagnosticArray(status=[status] * int(draw.rng.integers(0 if draw.chance(0.1) else 1, 3)))


def monitor_message(draw: Draw, topic: str) -> object:
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    from visualization_msgs.msg import Marker, MarkerArray

    from msg_tools import conversions as cv

    if topic == cv.EPISODE_TOPIC:
        plausible = {"episode": "3", "outcome": "goal", "return": "0.5", "length": "20", "success_rate": "0.5",
                     "collision_rate": "0.5", "timeout_rate": "0.0", "epsilon": "0.1", "global_step": "900"}
        return report(draw, cv.EPISODE_STATUS_NAME, tuple(plausible), plausible, draw.pick(cv.EPISODE_OUTCOMES))
    if topic == cv.REDUCTION_TOPIC:
        plausible = {"ranks": "2,3", "error_bound": "0.1", "stored_full": "1000", "stored_reduced": "100"}
        return report(draw, cv.REDUCTION_STATUS_NAME, tuple(plausible), plausible, "ranks 2,3")
    if topic == cv.SINGULAR_VALUES_TOPIC:
        sizes = [int(draw.rng.integers(1, 5)) for _ in range(int(draw.rng.integers(0, 4)))]
        msg = Float64MultiArray(data=[abs(draw.f64()) if draw.chance(0.2) else float(draw.rng.random())
                                      for _ in range(sum(sizes) + int(draw.chance(0.1)))])
        msg.layout.dim = [MultiArrayDimension(label=f"mode{k}", size=size, stride=size)
                          for k, size in enumerate(sizes)]
        return msg
    if topic == cv.ARENA_TOPIC:
        markers = [Marker(ns="goal", type=Marker.SPHERE)]
        for _ in range(int(draw.rng.integers(0, 5))):
            markers.append(Marker(ns=draw.pick(["obstacles", "walls", "other"]),
                                  type=draw.pick([Marker.CYLINDER, Marker.CUBE, Marker.SPHERE, 5])))
        for marker in markers:
            p, s = marker.pose.position, marker.scale
            p.x, p.y, s.x, s.y, s.z = (draw.f64() if draw.chance(0.2) else float(draw.rng.uniform(0.1, 3.0))
                                       for _ in range(5))
            marker.pose.orientation.w = 1.0
        return MarkerArray(markers=markers)
    msg = PoseStamped()
    msg.header.stamp = cv.ns_to_stamp(int(draw.rng.integers(0, 10**12)))
    p = msg.pose.position
    p.x, p.y = (draw.f64() if draw.chance(0.3) else float(draw.rng.uniform(-4.0, 4.0)) for _ in range(2))
    msg.pose.orientation.w = 1.0
    return msg


class NotTakenError(RuntimeError):
    """A message the target node never took (its ``taken`` count did not grow in :data:`TAKE_TIMEOUT_S`)."""


class Feeder:
    """Feeds one node in this process through the middleware, one message at a time, and counts what it sent.

    The target and a feeder node share one executor; :meth:`send` publishes a message and spins until the target's
    ``taken(topic)`` count grew, so that no sample is dropped by a KEEP_LAST history and every one must be accounted
    for. The feeder owns the target from then on: :meth:`close` destroys both."""

    def __init__(self, context: object, target: object, taken: Callable[[str], int]) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.target = target
        self.taken = taken
        self.node = rclpy.create_node("fuzz_feeder", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(target)
        self.executor.add_node(self.node)
        self.sent: Counter[str] = Counter()
        self.crashes = 0
        self.lost = 0

    def publisher(self, msg_type: type, topic: str, qos: object) -> object:
        """A publisher on ``topic``, returned once the target has subscribed to it."""
        publisher = self.node.create_publisher(msg_type, topic, qos)
        deadline = time.monotonic() + SUBSCRIBE_TIMEOUT_S
        while publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                raise RuntimeError(f"the node never subscribed to {topic}")
            self.executor.spin_once(timeout_sec=0.01)
        return publisher

    def send(self, publisher: object, topic: str, msg: object) -> None:
        """Publish ``msg`` and spin until the target took it; :class:`NotTakenError` if it never does, and an exception
        out of the target's callback propagates (a test sees it with its traceback)."""
        before = self.taken(topic)
        publisher.publish(msg)
        self.sent[topic] += 1
        deadline = time.monotonic() + TAKE_TIMEOUT_S
        while self.taken(topic) == before:
            if time.monotonic() > deadline:
                raise NotTakenError(f"message {self.sent[topic]} on {topic} was never taken")
            self.executor.spin_once(timeout_sec=0.01)

    def offer(self, publisher: object, topic: str, msg: object) -> None:
        """:meth:`send`, counting a message never taken in ``lost`` and an exception out of a callback in
        ``crashes`` instead of raising: the bench measures them."""
        try:
            self.send(publisher, topic, msg)
        except NotTakenError:
            self.lost += 1
        except Exception:
            self.crashes += 1

    def uncounted(self) -> int:
        """Messages sent but not counted by ``taken`` (or counted twice), summed over the topics."""
        return sum(abs(sent - self.taken(topic)) for topic, sent in self.sent.items())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.target.destroy_node()


def sim_unsettled(counters: dict[str, int]) -> int:
    """Commands sim_node took but neither accepted nor rejected with a reason (0 when every one is accounted for)."""
    rejected = sum(count for key, count in counters.items() if key.startswith("rejected_"))
    return abs(counters["commands"] - counters["accepted"] - rejected)


def learner_unsettled(counters: dict[str, int], received: int) -> int:
    """Of ``received`` messages, those learner_node neither filed, set aside (stale, repeated, future, duplicate,
    window full) nor rejected with a reason (0 when every one is accounted for)."""
    settled = sum(counters[key] for key in LEARNER_SETTLED)
    rejected = sum(count for key, count in counters.items() if key.startswith("rejected "))
    return abs(received - settled - rejected)


def fuzz_metrics(per_topic: int, seed: int = 0) -> dict[str, int]:
    """``fuzz_messages``, ``fuzz_crashes`` and ``fuzz_uncounted`` over every subscribed topic of the three nodes,
    ``per_topic`` messages each (module docstring)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Float64MultiArray
    from visualization_msgs.msg import MarkerArray

    from fuzzy_q_ros.nodes.learner_node import LearnerNode
    from fuzzy_q_ros.nodes.monitor_node import MonitorNode
    from fuzzy_q_ros.orchestration.ros_domain import reserve_domain
    from msg_tools import conversions as cv
    from sim_node.node import SimNode

    draw = Draw(seed)
    lease = reserve_domain()
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    feeders: list[Feeder] = []
    uncounted = 0

    @contextlib.contextmanager
    def feeding(target: object, taken: Callable[[str], int]) -> Iterator[Feeder]:
        feeder = Feeder(context, target, taken)
        feeders.append(feeder)
        try:
            yield feeder
        finally:
            feeder.close()

    try:
        sim = SimNode(context=context, parameter_overrides=[Parameter("layout", value="empty")])
        with feeding(sim, lambda _topic: sim.counters["commands"]) as feeder:
            commands = feeder.publisher(TwistStamped, cv.CMD_VEL_TOPIC, cv.COMMAND_QOS)
            for _ in range(per_topic):
                data = command_bytes(draw, sim.step_counter * PERIOD)
                feeder.offer(commands, cv.CMD_VEL_TOPIC, draw.garbage(data) if draw.chance(0.1) else data)
            uncounted += feeder.uncounted() + sim_unsettled(sim.counters) + feeder.lost

        learner = LearnerNode(context=context, parameter_overrides=[Parameter("checkpoint_out", value="")])
        with feeding(learner, lambda topic: learner.counters[f"received {topic}"]) as feeder:
            builders = {cv.SCAN_TOPIC: scan_bytes, cv.GOAL_TOPIC: goal_bytes, cv.STEP_TOPIC: status_bytes}
            publishers = {topic: feeder.publisher(DiagnosticArray if topic == cv.STEP_TOPIC else LaserScan, topic,
                                                  cv.STATE_QOS) for topic in builders}
            for _ in range(per_topic):
                for topic, build in builders.items():
                    data = build(draw, max(learner.last_stamp, 0) + PERIOD)
                    feeder.offer(publishers[topic], topic, draw.garbage(data) if draw.chance(0.1) else data)
            uncounted += feeder.uncounted() + learner_unsettled(learner.counters, sum(feeder.sent.values())) \
                + feeder.lost

        with tempfile.TemporaryDirectory(prefix="fuzzy_q_fuzz_") as tmp:
            monitor = MonitorNode(context=context, parameter_overrides=[
                Parameter("recording_path", value=str(Path(tmp) / "fuzz.rrd"))])
            with feeding(monitor, lambda topic: monitor.accepted[topic] + monitor.rejected[topic]) as feeder:
                kinds = {cv.EPISODE_TOPIC: (DiagnosticArray, cv.STATE_QOS),
                         cv.REDUCTION_TOPIC: (DiagnosticArray, cv.STATE_QOS),
                         cv.SINGULAR_VALUES_TOPIC: (Float64MultiArray, cv.STATE_QOS),
                         cv.ARENA_TOPIC: (MarkerArray, cv.ARENA_QOS), cv.POSE_TOPIC: (PoseStamped, cv.STATE_QOS),
                         cv.SCAN_SAMPLED_TOPIC: (LaserScan, cv.STATE_QOS)}
                publishers = {topic: feeder.publisher(kind, topic, qos) for topic, (kind, qos) in kinds.items()}
                for _ in range(per_topic):
                    for topic in kinds:
                        msg = (scan_bytes(draw, 0) if topic == cv.SCAN_SAMPLED_TOPIC
                               else monitor_message(draw, topic))
                        feeder.offer(publishers[topic], topic, msg)
                monitor.on_second()
                uncounted += feeder.uncounted() + feeder.lost
    finally:
        rclpy.try_shutdown(context=context)
        lease.release()
    return {"fuzz_messages": min(sent for feeder in feeders for sent in feeder.sent.values()),
            "fuzz_crashes": sum(feeder.crashes for feeder in feeders), "fuzz_uncounted": uncounted}

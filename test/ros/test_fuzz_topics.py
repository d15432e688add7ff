"""Property-based fuzz of every subscribed topic of every node over real DDS: at least 600 messages per topic (the
reliability bench sends 10,000), the absurd values of docs/threat-model.md among them (a command of 1e308,
``stored_full`` = 10**400, ``episode`` = 10**30, far-future stamps, garbage bytes); each node keeps running and
counts every message it took (accepted + rejected = sent). The nodes run in this process, fed by a second node
through the middleware (loopback), one message at a time so that no sample is dropped by a KEEP_LAST history and
every one must be accounted for: the feeder and the accounting are those of ``fuzzy_q bench reliability``
(:mod:`fuzzy_q_ros.benchmarks._fuzz`), the hypothesis strategies that draw the messages are this module's."""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from fuzzy_q_ros.benchmarks._fuzz import PERIOD, TAKE_TIMEOUT_S, Feeder, learner_unsettled, sim_unsettled  # noqa: E402
from msg_tools import cdr  # noqa: E402
from msg_tools import conversions as cv  # noqa: E402

pytestmark = pytest.mark.ros
PER_TOPIC = 600
BATCH = 2
EXAMPLES = PER_TOPIC // BATCH + 10
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.large_base_example])

ABSURD_F64 = [1e308, -1e308, 1.7976931348623157e308, math.nan, math.inf, -math.inf, 5e-324, 0.0]
F64 = st.floats() | st.sampled_from(ABSURD_F64)
F32_MAX = float(np.finfo(np.float32).max)
F32_TINY = float(np.finfo(np.float32).smallest_subnormal)
F32 = st.floats(width=32) | st.sampled_from([F32_MAX, -F32_MAX, math.nan, math.inf, -math.inf, F32_TINY])
"""float32 values, with the extremes float32 holds exactly (a value it cannot hold is refused by hypothesis)."""
TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=10)
VALUE_TEXT = st.one_of(
    st.sampled_from(["1" + "0" * 400, str(10**30), "9" * 5000, "1e308", "-1e308", "nan", "inf", "-1", "0", "1", "",
                     "1_0", " 7 ", "2,3", "0,0", "1," + "9" * 30]),
    st.integers().map(str), F64.map(repr), TEXT)
SEC = st.integers(-2**31, 2**31 - 1)
NANOSEC = st.integers(0, 2**32 - 1)
Build = Callable[[int], bytes]
"""A fuzzed message, built at send time from the stamp the node expects next (for stamps near it)."""


def stamp_of(base: int, offset: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of ``base + offset`` periods (0 if that is negative)."""
    return divmod(max(0, base + offset * PERIOD), 1_000_000_000)


@st.composite
def stamps(draw: st.DrawFn) -> Callable[[int], tuple[int, int]]:
    """A stamp near the expected one (-2 .. +12 periods, or 10**6 periods ahead) or anywhere a Time can hold."""
    if draw(st.booleans()):
        offset = draw(st.integers(-2, 12) | st.just(10**6))
        return lambda base: stamp_of(base, offset)
    sec, nanosec = draw(SEC), draw(NANOSEC)
    return lambda base: (sec, nanosec)


@st.composite
def scans(draw: st.DrawFn, beams: st.SearchStrategy[int]) -> Build:
    """A serialized LaserScan: ring geometry or arbitrary fields, arbitrary float32 ranges, any stamp."""
    stamp = draw(stamps())
    k = draw(beams)
    ranges = draw(arrays(np.float32, k, elements=F32))
    intensities = draw(st.sampled_from([0, k, k + 1]))
    if draw(st.booleans()) and k:
        angle_min, increment = cv.ring_angles(k)
        angles = (angle_min, angle_min + (k - 1) * increment, increment)
        limits = (0.0, 4.0)
        scan_time = draw(st.sampled_from([0.1, 0.0]) | F32)
    else:
        angles = (draw(F32), draw(F32), draw(F32))
        limits = (draw(F32), draw(F32))
        scan_time = draw(F32)
    frame = draw(TEXT)

    def build(base: int) -> bytes:
        return cdr.laser_scan(cdr.ScanFields(*stamp(base), frame, *angles, 0.0, scan_time, *limits, ranges,
                                             np.ones(intensities, np.float32)))
    return build


@st.composite
def goals(draw: st.DrawFn) -> Build:
    """A serialized one-beam LaserScan (or another beam count) with arbitrary bearing and distance."""
    stamp = draw(stamps())
    bearing, distance = draw(F32), draw(F32)
    k = draw(st.sampled_from([1, 1, 1, 0, 2]))
    equal = draw(st.booleans())
    increment = 0.0 if equal else draw(F32)
    range_max = draw(st.sampled_from([11.3]) | F32)

    angle_max = bearing if equal else draw(F32)

    def build(base: int) -> bytes:
        return cdr.laser_scan(cdr.ScanFields(*stamp(base), "base_link", bearing, angle_max, increment, 0.0, 0.0,
                                             0.0, range_max, np.full(k, distance, np.float32),
                                             np.zeros(0, np.float32)))
    return build


STEP_KEYS = ("episode", "step", "reward", "terminated", "truncated")


@st.composite
def statuses(draw: st.DrawFn) -> Build:
    """A serialized DiagnosticArray: a well-formed ``sim_node/step`` with any reward and indices, or arbitrary
    statuses, names, outcomes, keys and value texts."""
    stamp = draw(stamps())
    if draw(st.booleans()):
        outcome = draw(st.sampled_from(cv.OUTCOMES))
        values = (("episode", repr(draw(st.integers(0, 3) | st.just(10**30)))),
                  ("step", repr(draw(st.integers(0, 300)))), ("reward", repr(draw(F64 | st.floats(-10, 10)))),
                  ("terminated", "1" if outcome in ("goal", "collision") else "0"),
                  ("truncated", "1" if outcome == "timeout" else "0"))
        items = [cdr.StatusFields(0, "sim_node/step", outcome, "", values)]
    else:
        items = [cdr.StatusFields(draw(st.integers(0, 255)), draw(st.sampled_from(["sim_node/step"]) | TEXT),
                                  draw(st.sampled_from(cv.OUTCOMES) | TEXT), draw(TEXT),
                                  draw(st.lists(st.tuples(st.sampled_from(STEP_KEYS) | TEXT, VALUE_TEXT),
                                                max_size=7)))
                 for _ in range(draw(st.integers(0, 3)))]

    def build(base: int) -> bytes:
        return cdr.diagnostic_array(*stamp(base), "", items)
    return build


@st.composite
def plausible(draw: st.DrawFn, topic: str) -> Build:
    """A message the sim could have sent on ``topic`` (16 beams, a goal, a consistent status), stamped near the
    step the learner expects or anywhere: forgeries that pass every decoder."""
    stamp = draw(stamps())
    if topic == cv.SCAN_TOPIC:
        ranges = draw(arrays(np.float64, 16, elements=st.floats(0.0, 4.0) | st.just(math.inf)))
        angle_min, increment = cv.ring_angles(16)
        return lambda base: cdr.laser_scan(cv.ring_scan_fields(
            ranges, angle_min=angle_min, angle_increment=increment, range_min=0.0, range_max=4.0, stamp_ns=0,
            scan_time=0.1)._replace(**dict(zip(("stamp_sec", "stamp_nanosec"), stamp(base), strict=True))))
    if topic == cv.GOAL_TOPIC:
        bearing, distance = draw(st.floats(-math.pi, 3.1)), draw(st.floats(0.0, 12.0))
        return lambda base: cdr.laser_scan(cdr.ScanFields(*stamp(base), "base_link", bearing, bearing, 0.0, 0.0, 0.0,
                                                          0.0, 11.3, np.array([distance], np.float32),
                                                          np.zeros(0, np.float32)))
    outcome = draw(st.sampled_from(cv.OUTCOMES))
    episode, index, reward = draw(st.integers(0, 3)), draw(st.integers(1, 200)), draw(st.floats(-10.0, 10.0))
    terminated, truncated = outcome in ("goal", "collision"), outcome == "timeout"

    def build(base: int) -> bytes:
        sec, nanosec = stamp(base)
        status = (cv.StepStatus(outcome, episode, 0, 0.0, False, False, 0) if outcome == "reset" else
                  cv.StepStatus(outcome, episode, index, reward, terminated, truncated, 0))
        data = bytearray(cv.serialize_step(status))
        struct.pack_into("<iI", data, 4, sec, nanosec)
        return bytes(data)
    return build


def garbage(valid: st.SearchStrategy[Build]) -> st.SearchStrategy[Build]:
    """Arbitrary bytes, or a truncated or bit-flipped well-formed message."""
    raw = st.binary(max_size=120).map(lambda data: lambda base: data)

    @st.composite
    def damaged(draw: st.DrawFn) -> Build:
        build = draw(valid)
        cut, flip = draw(st.integers(0, 200)), draw(st.integers(0, 200))

        def damage(base: int) -> bytes:
            data = bytearray(build(base))
            if flip < len(data):
                data[flip] ^= 0xFF
            return bytes(data[:cut]) if cut < len(data) else bytes(data)
        return damage
    return raw | damaged()


VELOCITY = st.tuples(F64, F64, F64)
COMMANDS = st.one_of(
    st.tuples(st.just("answer"), VELOCITY),
    st.tuples(st.just("offset"), st.integers(-3, 3), VELOCITY),
    st.tuples(st.just("stamp"), SEC, NANOSEC, VELOCITY),
    st.tuples(st.just("bytes"), st.binary(max_size=96)),
)


def command_bytes(item: tuple, current: int) -> bytes:
    """A fuzzed ``/cmd_vel``: answering the current observation, a few periods off it, any stamp, or any bytes."""
    kind = item[0]
    if kind == "bytes":
        return item[1]
    if kind == "stamp":
        sec, nanosec, (vx, vy, wz) = item[1:]
    else:
        sec, nanosec = stamp_of(current, item[1] if kind == "offset" else 0)
        vx, vy, wz = item[-1]
    return cdr.twist_stamped(sec, nanosec, "base_link", (vx, vy, 0.0), (0.0, 0.0, wz))


def test_sim_node_takes_any_command_and_counts_each(ros_context: object) -> None:
    from sim_node.node import SimNode

    node = SimNode(context=ros_context, parameter_overrides=[Parameter("layout", value="empty")])
    feeder = Feeder(ros_context, node, lambda _topic: node.counters["commands"])
    try:
        commands = feeder.publisher(TwistStamped, cv.CMD_VEL_TOPIC, cv.COMMAND_QOS)

        def current() -> int:
            return node.step_counter * PERIOD

        plain_twist = cdr.HEADER_LE + struct.pack("<6d", 1e308, 0.0, 0.0, 0.0, 0.0, 0.0)
        for linear, angular in (((1e308, 0.0, 0.0), (0.0, 0.0, 0.0)), ((1e308, 1e308, 0.0), (0.0, 0.0, 1e308))):
            feeder.send(commands, cv.CMD_VEL_TOPIC, cdr.twist_stamped(*stamp_of(current(), 0), "", linear, angular))
        feeder.send(commands, cv.CMD_VEL_TOPIC, plain_twist)
        assert node.counters["rejected_out_of_range"] == 2 and node.counters["steps"] == 2

        @FUZZ
        @given(st.lists(COMMANDS, min_size=BATCH, max_size=BATCH))
        def feed(items: list[tuple]) -> None:
            for item in items:
                feeder.send(commands, cv.CMD_VEL_TOPIC, command_bytes(item, current()))

        feed()
        counters = node.counters
        assert feeder.sent[cv.CMD_VEL_TOPIC] >= PER_TOPIC
        assert counters["commands"] == feeder.sent[cv.CMD_VEL_TOPIC] and feeder.uncounted() == 0
        assert sim_unsettled(counters) == 0, f"every command accepted or rejected with a reason: {dict(counters)}"
        assert counters["steps"] + counters["episodes"] - 1 == (
            counters["accepted"] + counters["rejected_non_finite"] + counters["rejected_out_of_range"]), \
            "every command that answered the current observation made one step, no other did"
        for reason in ("stale", "duplicate", "future", "malformed", "non_finite", "out_of_range"):
            assert counters[f"rejected_{reason}"] > 0, reason
        before = node.step_counter
        feeder.send(commands, cv.CMD_VEL_TOPIC, cv.serialize_command((0.1, 0.0, 0.0), current()))
        assert node.step_counter == before + 1, "the sim still steps on the right command"
    finally:
        feeder.close()


def test_learner_node_takes_any_step_message_and_counts_each(ros_context: object) -> None:
    from fuzzy_q_ros.nodes.learner_node import LearnerNode

    node = LearnerNode(context=ros_context, parameter_overrides=[Parameter("checkpoint_out", value="")])
    feeder = Feeder(ros_context, node, lambda topic: node.counters[f"received {topic}"])
    try:
        topics = {cv.SCAN_TOPIC: scans(st.sampled_from([16, 16, 0, 1, 40])),
                  cv.GOAL_TOPIC: goals(), cv.STEP_TOPIC: statuses()}
        publishers = {topic: feeder.publisher(DiagnosticArray if topic == cv.STEP_TOPIC else LaserScan, topic,
                                              cv.STATE_QOS) for topic in topics}

        def base() -> int:
            return max(node.last_stamp, 0) + PERIOD

        @FUZZ
        @given(interleaved({topic: plausible(topic) | plausible(topic) | valid | garbage(valid)
                            for topic, valid in topics.items()}))
        def feed(items: list[tuple[str, Build]]) -> None:
            for topic, build in items:
                feeder.send(publishers[topic], topic, build(base()))

        feed()
        absurd_reward = (("episode", "0"), ("step", "1"), ("reward", repr(1e308)), ("terminated", "0"),
                         ("truncated", "0"))
        feeder.send(publishers[cv.STEP_TOPIC], cv.STEP_TOPIC, cdr.diagnostic_array(
            *stamp_of(base(), 0), "", [cdr.StatusFields(0, "sim_node/step", "running", "", absurd_reward)]))
        counters = node.counters
        for topic in topics:
            assert feeder.sent[topic] >= PER_TOPIC, topic
            assert counters[f"received {topic}"] == feeder.sent[topic], topic
        assert learner_unsettled(counters, sum(feeder.sent.values())) == 0, \
            f"every message counted once: {dict(counters)}"
        assert counters["rejected /fuzzy_q/step: reward out of range"] > 0, "at least the well-formed 1e308"
        assert counters["future"] > 0 and counters["rejected /scan: malformed"] > 0, dict(counters)
        assert np.all(np.isfinite(node.lifecycle.learner.value_function.q)), "no absurd value reached Q"
        node.publish_diagnostics()
    finally:
        feeder.close()


def interleaved(strategies: dict[str, st.SearchStrategy]) -> st.SearchStrategy[list[tuple[str, object]]]:
    """:data:`BATCH` messages of every topic, round robin: ``(topic, message)``."""
    topics = list(strategies)
    batches = st.tuples(*(st.lists(strategies[topic], min_size=BATCH, max_size=BATCH) for topic in topics))
    return batches.map(lambda lists: [(topic, items[i]) for i in range(BATCH) for topic, items in zip(topics, lists,
                                                                                                     strict=True)])


def header_stamp(draw: st.DrawFn) -> Time:
    return Time(sec=draw(SEC), nanosec=draw(st.integers(0, 2**32 - 1)))


@st.composite
def report_arrays(draw: st.DrawFn, name: str, keys: tuple[str, ...], messages: st.SearchStrategy[str]) -> object:
    """A DiagnosticArray of 0-3 statuses, mostly named ``name`` with the report's keys, values any text."""
    msg = DiagnosticArray()
    msg.header.stamp = header_stamp(draw)
    for _ in range(draw(st.integers(0, 3))):
        pairs = draw(st.lists(st.tuples(st.sampled_from(keys) | TEXT, VALUE_TEXT), max_size=len(keys) + 2))
        if draw(st.booleans()):
            pairs = [(key, draw(VALUE_TEXT)) for key in keys]
        msg.status.append(DiagnosticStatus(name=draw(st.sampled_from([name]) | TEXT), message=draw(messages),
                                           values=[KeyValue(key=k, value=v) for k, v in pairs]))
    return msg


EPISODE_KEYS = ("episode", "outcome", "return", "length", "success_rate", "collision_rate", "timeout_rate",
                "epsilon", "global_step")
REDUCTION_KEYS = ("ranks", "error_bound", "stored_full", "stored_reduced", "sets")


@st.composite
def singular_values(draw: st.DrawFn) -> Float64MultiArray:
    msg = Float64MultiArray()
    sizes = draw(st.lists(st.integers(0, 6) | st.just(2**32 - 1), max_size=5))
    msg.layout.dim = [MultiArrayDimension(label=draw(st.sampled_from([f"mode{k}"]) | TEXT), size=size,
                                          stride=draw(st.integers(0, 2**32 - 1))) for k, size in enumerate(sizes)]
    msg.layout.data_offset = draw(st.sampled_from([0, 0, 1, 2**32 - 1]))
    msg.data = draw(st.lists(F64, max_size=24))
    return msg


@st.composite
def arenas(draw: st.DrawFn) -> MarkerArray:
    markers = []
    for _ in range(draw(st.integers(0, 6))):
        marker = Marker(ns=draw(st.sampled_from(["obstacles", "walls", "goal"]) | TEXT),
                        type=draw(st.sampled_from([Marker.CYLINDER, Marker.CUBE, Marker.SPHERE]) | st.integers(0, 11)),
                        action=draw(st.sampled_from([Marker.ADD, Marker.DELETEALL]) | st.integers(0, 3)))
        marker.header.stamp = header_stamp(draw)
        p, q, s = marker.pose.position, marker.pose.orientation, marker.scale
        p.x, p.y, p.z, q.x, q.y, q.z, q.w, s.x, s.y, s.z = (draw(F64 | st.floats(-5, 5)) for _ in range(10))
        markers.append(marker)
    return MarkerArray(markers=markers)


@st.composite
def poses(draw: st.DrawFn) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = header_stamp(draw)
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = (draw(F64 | st.floats(-5, 5)) for _ in range(7))
    return msg


def test_monitor_node_takes_any_value_on_every_topic_and_counts_each(ros_context: object, tmp_path: Path) -> None:
    from fuzzy_q_ros.nodes.monitor_node import MonitorNode

    node = MonitorNode(context=ros_context, parameter_overrides=[
        Parameter("recording_path", value=str(tmp_path / "fuzz.rrd")), Parameter("arena_every_n_steps", value=1)])
    feeder = Feeder(ros_context, node, lambda topic: node.accepted[topic] + node.rejected[topic])
    try:
        sampled = scans(st.sampled_from([16, 16, 0, 3])).map(lambda build: build(0))
        topics = {
            cv.EPISODE_TOPIC: (DiagnosticArray, cv.STATE_QOS, report_arrays(
                cv.EPISODE_STATUS_NAME, EPISODE_KEYS, st.sampled_from(cv.EPISODE_OUTCOMES) | TEXT)),
            cv.REDUCTION_TOPIC: (DiagnosticArray, cv.STATE_QOS, report_arrays(
                cv.REDUCTION_STATUS_NAME, REDUCTION_KEYS, TEXT)),
            cv.SINGULAR_VALUES_TOPIC: (Float64MultiArray, cv.STATE_QOS, singular_values()),
            cv.ARENA_TOPIC: (MarkerArray, cv.ARENA_QOS, arenas()),
            cv.POSE_TOPIC: (PoseStamped, cv.STATE_QOS, poses()),
            cv.SCAN_SAMPLED_TOPIC: (LaserScan, cv.STATE_QOS, sampled),
        }
        publishers = {topic: feeder.publisher(kind, topic, qos) for topic, (kind, qos, _) in topics.items()}

        absurd_reduction = cv.encode_reduction(cv.ReductionInfo((2, 3), 0.1, 100, 10, (3, 4)), 0)
        absurd_reduction.status[0].values[2].value = str(10**400)
        absurd_episode = cv.encode_episodes([cv.EpisodeResult(1, "goal", 1.0, 5, 0.5, 0.5, 0.0, 0.1, 9)], 0)
        absurd_episode.status[0].values[0].value = str(10**30)
        feeder.send(publishers[cv.REDUCTION_TOPIC], cv.REDUCTION_TOPIC, absurd_reduction)
        feeder.send(publishers[cv.EPISODE_TOPIC], cv.EPISODE_TOPIC, absurd_episode)
        assert node.rejected[cv.REDUCTION_TOPIC] == node.rejected[cv.EPISODE_TOPIC] == 1

        @FUZZ
        @given(interleaved({topic: strategy for topic, (_, _, strategy) in topics.items()}))
        def feed(items: list[tuple[str, object]]) -> None:
            for topic, msg in items:
                feeder.send(publishers[topic], topic, msg)

        feed()
        for topic in topics:
            assert feeder.sent[topic] >= PER_TOPIC, topic
            assert node.rejected[topic] > 0, topic
        assert feeder.uncounted() == 0, "every message accepted or rejected, once"
        node.on_second()
        node.recording.flush()
    finally:
        feeder.close()


def test_a_restarted_monitor_survives_the_latched_absurd_reports(ros_context: object, tmp_path: Path) -> None:
    from fuzzy_q_ros.nodes.monitor_node import MonitorNode

    feeder = rclpy.create_node("latched_feeder", context=ros_context)
    reduction = cv.encode_reduction(cv.ReductionInfo((2, 3), 0.1, 100, 10, (3, 4)), 0)
    reduction.status[0].values[2].value = str(10**400)
    episode = cv.encode_episodes([cv.EpisodeResult(1, "goal", 1.0, 5, 0.5, 0.5, 0.0, 0.1, 9)], 0)
    episode.status[0].values[0].value = str(10**30)
    feeder.create_publisher(DiagnosticArray, cv.REDUCTION_TOPIC, cv.STATE_QOS).publish(reduction)
    feeder.create_publisher(DiagnosticArray, cv.EPISODE_TOPIC, cv.STATE_QOS).publish(episode)
    try:
        for start in range(2):
            node = MonitorNode(context=ros_context, parameter_overrides=[
                Parameter("recording_path", value=str(tmp_path / f"latched{start}.rrd"))])
            executor = SingleThreadedExecutor(context=ros_context)
            executor.add_node(node)
            executor.add_node(feeder)
            try:
                deadline = time.monotonic() + TAKE_TIMEOUT_S
                while node.rejected[cv.REDUCTION_TOPIC] + node.rejected[cv.EPISODE_TOPIC] < 2:
                    assert time.monotonic() < deadline, f"monitor {start} never read the latched reports"
                    executor.spin_once(timeout_sec=0.01)
                assert not node.accepted, "nothing of the absurd reports was recorded"
                node.on_second()
            finally:
                executor.shutdown()
                node.destroy_node()
    finally:
        feeder.destroy_node()

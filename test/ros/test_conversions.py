"""msg_tools.conversions: exact round trips, the REP 117 LaserScan rules, and every rejection."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools import conversions as cv


def wire(msg):
    """The message after a trip through CDR serialisation, as a subscriber receives it."""
    return deserialize_message(serialize_message(msg), type(msg))


def ring_scan(ranges, range_min=0.0, range_max=4.0, stamp_ns=0) -> LaserScan:
    angle_min, increment = cv.ring_angles(len(ranges))
    return cv.encode_scan(
        ranges,
        angle_min=angle_min,
        angle_increment=increment,
        range_min=range_min,
        range_max=range_max,
        stamp_ns=stamp_ns,
        scan_time=0.1,
    )


finite_ranges = arrays(np.float32, st.integers(1, 64), elements=st.floats(0.0, 4.0, width=32))


@given(finite_ranges, st.integers(0, cv.MAX_STAMP_NS))
def test_scan_round_trip_over_the_wire_is_exact(ranges: np.ndarray, stamp_ns: int) -> None:
    scan = cv.decode_scan(wire(ring_scan(ranges, stamp_ns=stamp_ns)), expected_beams=ranges.size)
    np.testing.assert_array_equal(scan.ranges, ranges.astype(np.float64))
    assert scan.returned.all() and scan.measured.all()
    assert scan.stamp_ns == stamp_ns
    assert scan.angles[0] == pytest.approx(-math.pi)
    assert scan.angles[-1] == pytest.approx(math.pi - 2 * math.pi / ranges.size, abs=1e-5)


def test_scan_no_return_rules_of_rep_117() -> None:
    """+inf: no return (a measurement, read as range_max); -inf: a return at range_min; NaN and finite values
    outside the limits: not measurements."""
    raw = [1.0, math.inf, -math.inf, math.nan, 0.05, 4.5, 0.1, 4.0]
    scan = cv.decode_scan(wire(ring_scan(raw, range_min=0.1, range_max=4.0)))
    np.testing.assert_array_equal(scan.returned, [True, False, True, False, False, False, True, True])
    np.testing.assert_array_equal(scan.measured, [True, True, True, False, False, False, True, True])
    np.testing.assert_array_equal(scan.ranges, [1.0, 4.0, np.float32(0.1), 4.0, 4.0, 4.0, np.float32(0.1), 4.0])
    assert np.all(np.isfinite(scan.ranges))


def test_scan_wrong_length_is_rejected() -> None:
    with pytest.raises(FuzzyQError, match="15 beams, expected 16"):
        cv.decode_scan(ring_scan(np.ones(15)), expected_beams=16)
    with pytest.raises(FuzzyQError, match="no beams"):
        cv.decode_scan(LaserScan(range_max=4.0))
    msg = ring_scan(np.ones(4))
    msg.intensities = [1.0, 2.0]
    with pytest.raises(FuzzyQError, match="2 intensities for 4 beams"):
        cv.decode_scan(msg)


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [
        ("angle_min", math.nan, "angles must be finite"),
        ("angle_increment", math.inf, "angles must be finite"),
        ("angle_max", 0.5, "angle_max"),
        ("range_max", math.inf, "range_min < range_max"),
        ("range_min", 5.0, "range_min < range_max"),
        ("range_min", -1.0, "range_min < range_max"),
    ],
)
def test_scan_inconsistent_fields_are_rejected(field: str, value: float, reason: str) -> None:
    msg = ring_scan(np.ones(8))
    setattr(msg, field, value)
    with pytest.raises(FuzzyQError, match=reason):
        cv.decode_scan(msg)


def test_scan_zero_increment_with_several_beams_is_rejected() -> None:
    msg = cv.encode_scan(
        np.ones(3), angle_min=0.0, angle_increment=0.0, range_min=0.0, range_max=1.0, stamp_ns=0
    )
    with pytest.raises(FuzzyQError, match="angle_increment 0"):
        cv.decode_scan(msg)


def test_encode_scan_rejects_non_1d() -> None:
    with pytest.raises(FuzzyQError, match="non-empty 1-D"):
        cv.encode_scan(np.ones((2, 2)), angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=1.0, stamp_ns=0)


@given(
    st.floats(-3.141592502593994, 3.141592502593994, width=32),
    st.floats(0.0, 20.0, width=32),
    st.integers(0, cv.MAX_STAMP_NS),
)
def test_goal_round_trip(bearing: float, distance: float, stamp_ns: int) -> None:
    goal = cv.decode_goal(wire(cv.encode_goal(bearing, distance, range_max=11.32, stamp_ns=stamp_ns)))
    assert goal == (bearing, distance, stamp_ns)


def test_goal_rejections() -> None:
    with pytest.raises(FuzzyQError, match="exactly one beam, got 0"):
        cv.decode_goal(LaserScan())
    with pytest.raises(FuzzyQError, match="exactly one beam, got 16"):
        cv.decode_goal(ring_scan(np.ones(16)))
    bad = cv.encode_goal(0.5, 1.0, range_max=10.0, stamp_ns=0)
    bad.ranges = [math.nan]
    with pytest.raises(FuzzyQError, match="distance must be finite"):
        cv.decode_goal(bad)
    bad = cv.encode_goal(0.5, 1.0, range_max=10.0, stamp_ns=0)
    bad.angle_min = bad.angle_max = math.inf
    with pytest.raises(FuzzyQError, match="bearing must be finite"):
        cv.decode_goal(bad)
    with pytest.raises(FuzzyQError, match="distance finite >= 0"):
        cv.encode_goal(0.0, -1.0, range_max=10.0, stamp_ns=0)


@given(st.tuples(*[st.floats(-1e6, 1e6)] * 3), st.integers(0, cv.MAX_STAMP_NS))
def test_command_round_trip(velocity: tuple[float, float, float], stamp_ns: int) -> None:
    for msg in (wire(cv.encode_command(velocity, stamp_ns)), cv.serialize_command(velocity, stamp_ns)):
        assert cv.decode_command(msg) == cv.Command(*velocity, stamp_ns)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_velocity_is_not_sent_but_decodes_for_the_sim_to_count(bad: float) -> None:
    with pytest.raises(FuzzyQError, match="must be finite"):
        cv.encode_command((0.0, bad, 0.0), 0)
    msg = TwistStamped()
    msg.twist.angular.z = bad
    assert np.array_equal(cv.decode_command(msg).velocity, (0.0, 0.0, bad), equal_nan=True)


@given(
    st.sampled_from(cv.OUTCOMES),
    st.integers(0, cv.MAX_COUNT),
    st.integers(1, cv.MAX_COUNT),
    st.floats(allow_nan=False, allow_infinity=False),
    st.integers(0, cv.MAX_STAMP_NS),
)
def test_step_round_trip_is_exact(outcome: str, episode: int, step: int, reward: float, stamp_ns: int) -> None:
    status = (cv.StepStatus(outcome, episode, 0, 0.0, False, False, stamp_ns) if outcome == "reset" else
              cv.StepStatus(outcome, episode, step, reward, outcome in ("goal", "collision"), outcome == "timeout",
                            stamp_ns))
    assert cv.decode_step(wire(cv.encode_step(status))) == status


def step_msg(**overrides: str) -> DiagnosticArray:
    msg = cv.encode_step(cv.StepStatus("running", 1, 2, 0.5, False, False, 0))
    for kv in msg.status[0].values:
        kv.value = overrides.get(kv.key, kv.value)
    return msg


@pytest.mark.parametrize(
    ("overrides", "reason"),
    [
        ({"reward": "nan"}, "'reward' must be finite"),
        ({"reward": "abc"}, "'reward' = 'abc' is not a float"),
        ({"episode": "1.5"}, "'episode' = '1.5' is not a int"),
        ({"terminated": "true"}, "'terminated' must be '0' or '1'"),
        ({"terminated": "1"}, "outcome 'running' with terminated 1, truncated 0"),
        ({"episode": "-1"}, r"'episode' must be in \[0, 2\*\*53\]"),
        ({"step": str(10**400)}, r"'step' must be in \[0, 2\*\*53\]"),
    ],
)
def test_step_bad_values_are_rejected(overrides: dict, reason: str) -> None:
    with pytest.raises(FuzzyQError, match=reason):
        cv.decode_step(step_msg(**overrides))


def test_step_bad_structure_is_rejected() -> None:
    msg = step_msg()
    msg.status[0].message = "exploded"
    with pytest.raises(FuzzyQError, match="outcome must be one of"):
        cv.decode_step(msg)
    msg = step_msg()
    msg.status[0].values = msg.status[0].values[:2]
    with pytest.raises(FuzzyQError, match="lacks the values reward, terminated, truncated"):
        cv.decode_step(msg)
    with pytest.raises(FuzzyQError, match="expected one status named 'sim_node/step'"):
        cv.decode_step(DiagnosticArray())


rates = st.floats(0.0, 1.0)
episodes = st.builds(
    cv.EpisodeResult,
    episode=st.integers(0, 10**9),
    outcome=st.sampled_from(cv.EPISODE_OUTCOMES),
    episode_return=st.floats(-1e3, 1e3),
    length=st.integers(1, 10**4),
    success_rate=rates,
    collision_rate=rates,
    timeout_rate=rates,
    epsilon=rates,
    global_step=st.integers(0, 10**12),
)


@given(st.lists(episodes, min_size=1, max_size=4), st.integers(0, cv.MAX_STAMP_NS))
def test_episodes_round_trip_is_exact(results: list, stamp_ns: int) -> None:
    assert cv.decode_episodes(wire(cv.encode_episodes(results, stamp_ns))) == results


def test_episode_rejections() -> None:
    with pytest.raises(FuzzyQError, match="holds no status"):
        cv.decode_episodes(DiagnosticArray())
    msg = DiagnosticArray(status=[DiagnosticStatus(name="other")])
    with pytest.raises(FuzzyQError, match="expected statuses named 'learner_node/episode'"):
        cv.decode_episodes(msg)
    msg = DiagnosticArray(status=[DiagnosticStatus(name=cv.EPISODE_STATUS_NAME, message="goal")])
    with pytest.raises(FuzzyQError, match="lacks the values episode"):
        cv.decode_episodes(msg)


@given(st.lists(arrays(np.float64, st.integers(1, 12), elements=st.floats(0.0, 1e6)), min_size=1, max_size=6))
def test_singular_values_round_trip(modes: list[np.ndarray]) -> None:
    msg = wire(cv.encode_singular_values(modes))
    assert [dim.label for dim in msg.layout.dim] == [f"mode{k}" for k in range(len(modes))]
    assert [dim.stride for dim in msg.layout.dim] == [mode.size for mode in modes]
    decoded = cv.decode_singular_values(msg)
    assert len(decoded) == len(modes)
    for got, want in zip(decoded, modes, strict=True):
        np.testing.assert_array_equal(got, want)


def test_singular_values_rejections() -> None:
    with pytest.raises(FuzzyQError, match="finite and >= 0"):
        cv.encode_singular_values([np.array([1.0, -0.5])])
    with pytest.raises(FuzzyQError, match="non-empty 1-D"):
        cv.encode_singular_values([])
    msg = Float64MultiArray(data=[1.0, 2.0, 3.0])
    with pytest.raises(FuzzyQError, match="must have 1 to 64 layout dimensions, got 0"):
        cv.decode_singular_values(msg)
    msg.layout.dim = [MultiArrayDimension(label="mode0", size=2, stride=2)]
    with pytest.raises(FuzzyQError, match=r"sizes \[2\] .* do not add up to the 3 values"):
        cv.decode_singular_values(msg)
    msg.layout.dim = [MultiArrayDimension(label="x", size=3, stride=3)]
    with pytest.raises(FuzzyQError, match="labelled mode0"):
        cv.decode_singular_values(msg)
    msg = cv.encode_singular_values([np.array([1.0, 2.0])])
    msg.data[1] = math.nan
    with pytest.raises(FuzzyQError, match="finite and >= 0"):
        cv.decode_singular_values(msg)


@given(
    st.lists(st.tuples(st.integers(1, 50), st.integers(0, 10**6)), min_size=1, max_size=8),
    st.floats(0.0, 1e6),
    st.integers(0, 10**12),
    st.integers(0, 10**9),
)
def test_reduction_round_trip(modes: list[tuple[int, int]], bound: float, full: int, reduced: int) -> None:
    ranks, sets = tuple(rank for rank, _ in modes), tuple(rank + extra for rank, extra in modes)
    info = cv.ReductionInfo(ranks, bound, full, reduced, sets)
    assert cv.decode_reduction(wire(cv.encode_reduction(info, 5))) == info


def test_reduction_rejections() -> None:
    msg = cv.encode_reduction(cv.ReductionInfo((2, 3), 0.1, 100, 10, (3, 7)), 0)
    msg.status[0].values[0].value = "2,0"
    with pytest.raises(FuzzyQError, match=r"'ranks' must be in \[1, 2\*\*53\]"):
        cv.decode_reduction(msg)
    msg.status[0].values[0].value = "2,x"
    with pytest.raises(FuzzyQError, match="'ranks' = 'x' is not a int"):
        cv.decode_reduction(msg)
    msg.status[0].values[0].value = ",".join(["1"] * 65)
    with pytest.raises(FuzzyQError, match="at most 64 modes"):
        cv.decode_reduction(msg)
    msg.status[0].values[0].value = "2,3"
    for sets in ("3", "3,7,7", "1,7", "3,-7"):
        msg.status[0].values[-1].value = sets
        with pytest.raises(FuzzyQError, match="sets"):
            cv.decode_reduction(msg)
    del msg.status[0].values[-1]
    with pytest.raises(FuzzyQError, match="lacks the values sets"):
        cv.decode_reduction(msg)
    with pytest.raises(FuzzyQError, match="sets per mode"):
        cv.encode_reduction(cv.ReductionInfo((2, 3), 0.1, 100, 10, (3, 2)), 0)


def test_counters_round_trip() -> None:
    msg = wire(cv.encode_counters("monitor_node", {"rejected_scan": 3, "unpaired": 0}, 10))
    assert cv.decode_counters(msg) == {"monitor_node": {"rejected_scan": 3, "unpaired": 0}}


@given(st.integers(0, cv.MAX_STAMP_NS))
def test_stamp_round_trip(ns: int) -> None:
    assert cv.stamp_to_ns(wire(cv.ns_to_stamp(ns))) == ns


@pytest.mark.parametrize("ns", [-1, cv.MAX_STAMP_NS + 1])
def test_stamp_out_of_range_is_rejected(ns: int) -> None:
    with pytest.raises(FuzzyQError, match="int32 seconds"):
        cv.ns_to_stamp(ns)


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi, exclude_max=True))
def test_pose_round_trip(x: float, y: float, yaw: float) -> None:
    pose = cv.decode_pose(wire(cv.encode_pose(x, y, yaw, 42)))
    assert (pose.pose.x, pose.pose.y, pose.stamp_ns) == (x, y, 42)
    assert math.remainder(pose.pose.yaw - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_pose_rejections() -> None:
    with pytest.raises(FuzzyQError, match="pose must be finite"):
        cv.encode_pose(math.nan, 0.0, 0.0, 0)
    msg = cv.encode_pose(0.0, 0.0, 0.0, 0)
    msg.pose.position.y = math.inf
    with pytest.raises(FuzzyQError, match="pose must be finite"):
        cv.decode_pose(msg)


def test_arena_round_trip_and_markers() -> None:
    arena = cv.Arena(
        cylinders=np.array([[1.0, 2.0, 0.5], [-2.0, 1.0, 0.3]]),
        boxes=np.array([[3.0, -3.0, 0.4, 0.3, 0.7]]),
        walls=np.array([[0.0, 4.0, 4.0, 0.05, 0.0], [4.0, 0.0, 0.05, 4.0, 0.0]]),
        goal=np.array([1.5, -2.5]),
        goal_radius=0.3,
        height=0.5,
        layout="random:7",
    )
    msg = wire(cv.encode_arena(arena, 7))
    assert msg.markers[0].action == Marker.DELETEALL
    kinds = [(m.ns, m.type) for m in msg.markers[1:]]
    assert kinds == [("obstacles", Marker.CYLINDER)] * 2 + [("obstacles", Marker.CUBE)] + [
        ("walls", Marker.CUBE)
    ] * 2 + [("goal", Marker.SPHERE), ("layout", Marker.TEXT_VIEW_FACING)]
    assert {m.header.frame_id for m in msg.markers} == {"world"}
    back = cv.decode_arena(msg)
    for name in ("cylinders", "boxes", "walls", "goal"):
        np.testing.assert_allclose(getattr(back, name), getattr(arena, name), atol=1e-12)
    assert (back.goal_radius, back.height, back.layout) == (arena.goal_radius, arena.height, "random:7")
    unnamed = cv.decode_arena(wire(cv.encode_arena(dataclasses.replace(arena, layout=""), 7)))
    assert unnamed.layout == "" and len(unnamed.cylinders) == 2


def test_arena_rejections() -> None:
    with pytest.raises(FuzzyQError, match="exactly one goal marker, got 0"):
        cv.decode_arena(MarkerArray())
    with pytest.raises(FuzzyQError, match="ns 'robots'"):
        cv.decode_arena(MarkerArray(markers=[Marker(ns="robots", type=Marker.CUBE)]))
    with pytest.raises(FuzzyQError, match="cylinders must be finite"):
        cv.Arena(np.array([[math.nan, 0, 1]]), np.zeros((0, 5)), np.zeros((0, 5)), np.zeros(2), 0.3, 0.5)
    with pytest.raises(FuzzyQError, match="goal must be a finite"):
        cv.Arena(np.zeros((0, 3)), np.zeros((0, 5)), np.zeros((0, 5)), np.zeros(3), 0.3, 0.5)
    goal = Marker(ns="goal", type=Marker.SPHERE)
    named = [Marker(ns="layout", type=Marker.TEXT_VIEW_FACING, text=text) for text in ("random:6", "corridor")]
    with pytest.raises(FuzzyQError, match="at most one layout marker, got 2"):
        cv.decode_arena(MarkerArray(markers=[goal, *named]))
    for text in ("x" * 65, "bad\x1b[31m"):
        with pytest.raises(FuzzyQError, match="printable name of at most 64"):
            cv.decode_arena(MarkerArray(markers=[goal, Marker(ns="layout", type=Marker.TEXT_VIEW_FACING, text=text)]))


def test_qos_profiles_follow_the_contract() -> None:
    assert cv.STATE_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert cv.STATE_QOS.depth == 10
    assert cv.STATE_SUBSCRIPTION_QOS.durability == DurabilityPolicy.VOLATILE
    assert cv.COMMAND_QOS.durability == DurabilityPolicy.VOLATILE
    assert cv.COMMAND_QOS.depth == 10
    assert cv.CLOCK_QOS.depth == 1
    assert cv.ARENA_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    profiles = (cv.STATE_QOS, cv.COMMAND_QOS, cv.CLOCK_QOS, cv.ARENA_QOS, cv.DIAGNOSTICS_QOS)
    assert all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)


def test_key_value_numbers_are_repr_strings() -> None:
    msg = cv.encode_step(cv.StepStatus("goal", 3, 7, 0.1 + 0.2, True, False, 0))
    values = {kv.key: kv.value for kv in msg.status[0].values}
    assert values == {"episode": "3", "step": "7", "reward": "0.30000000000000004", "terminated": "1", "truncated": "0"}
    assert isinstance(msg.status[0].values[0], KeyValue)

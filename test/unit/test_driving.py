"""The driving contract without ROS: sectors by angle from scans of any beam count, direction and field of view
(against the learner's own sector function and a loop oracle), REP 117 values, the goal in the robot frame, the
omni and diff-drive commands within the robot's limits, the safety statuses, and the same commands as the
lockstep learner's greedy NavigationAgent on the simulator's observations."""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.driving import (
    Beams,
    DriveSettings,
    DrivingPolicy,
    RangeScan,
    clamp_command,
    goal_geometry,
    measured_beams,
    policy_node_parameters,
    sector_state,
    split_parameters,
)
from fuzzy_q_ros.navigation.state import StateBuilder, StateDesign, sector_clearances
from msg_tools.beams import read_beams
from sim_node.world import World, WorldConfig

RADIUS = 0.2


def sent(ranges: np.ndarray, angle_min: float, angle_increment: float, range_min: float,
         range_max: float) -> RangeScan:
    """The scan of (K,) ``ranges`` as the robot sends them (REP 117 values kept), decoded as the policy node does."""
    readings = read_beams(ranges, range_min, range_max)
    return RangeScan(readings.ranges, readings.measured, angle_min, angle_increment)


def ring(ranges: np.ndarray, range_max: float = 4.0) -> RangeScan:
    """The simulator's ring scan: K beams from -π every 2π/K."""
    return sent(np.asarray(ranges, dtype=float), -math.pi, 2 * math.pi / len(ranges), 0.0, range_max)


def random_learner(seed: int = 2) -> FuzzyQLearner:
    learner = FuzzyQLearner(StateDesign().rule_base(), FQLConfig(seed=seed))
    learner.value_function.q[...] = np.random.default_rng(seed).normal(size=learner.value_function.q.shape)
    return learner


@settings(max_examples=200, deadline=None)
@given(ranges=st.lists(st.floats(0.0, 4.0), min_size=16, max_size=16).map(np.array), data=st.data(),
       sectors=st.sampled_from([1, 2, 4, 8, 16, 32]))
def test_sector_state_of_a_full_ring_is_the_learners(
        bearings: st.SearchStrategy[float], sector_oracle: Callable[..., list[float]], ranges: np.ndarray,
        data: st.DataObject, sectors: int) -> None:
    """16 beams: the (S, M) table gives the learner's sector clearances; with S > K a sector without a beam takes
    unseen_clearance (the learner borrows the nearest ray there) and the others still agree."""
    bearing = data.draw(bearings, label="bearing")
    beams = measured_beams(ring(ranges))
    ours = sector_state(beams, bearing, sectors, RADIUS, -1.0)
    learners = sector_clearances(ranges, beams.angles, bearing, sectors, RADIUS)
    seen = ours != -1.0
    assert seen.all() or sectors > 16, "a ring of 16 beams covers every sector of at most 16"
    assert ours[seen].tolist() == learners[seen].tolist()
    if sectors <= 16:
        assert ours.tolist() == pytest.approx(sector_oracle(ranges, beams.angles, bearing, sectors, RADIUS), abs=0.0)
    else:
        assert (~seen).sum() >= sectors - 2 * 16, "at most two sectors per beam"


def room(angles: np.ndarray) -> np.ndarray:
    """Ranges (m) from the centre of a 4 m × 2 m rectangle, offset 0.3 m along x, at robot-frame ``angles``."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore", over="ignore"):
        tx = np.where(c > 0, (2.0 - 0.3) / c, np.where(c < 0, (-2.0 - 0.3) / c, np.inf))
        ty = np.where(s > 0, 1.0 / s, np.where(s < 0, -1.0 / s, np.inf))
    return np.minimum(tx, ty)


@pytest.mark.parametrize("beams", [90, 360, 720])
@settings(max_examples=30, deadline=None)
@given(data=st.data(), start=st.floats(-math.pi, math.pi))
def test_sectors_by_angle_not_index(bearings: st.SearchStrategy[float], beams: int, data: st.DataObject,
                                    start: float) -> None:
    """The same room scanned with any beam count from any start angle, counter-clockwise or clockwise (negative
    increment), or with the scan frame turned by ``scan_yaw``, gives the same sector values where the beams are
    the same; a denser scan that holds every beam of a sparser one sees at least as close."""
    bearing = data.draw(bearings, label="bearing")
    increment = 2 * math.pi / beams
    raw = room(start + increment * np.arange(beams))
    ccw = sent(raw, start, increment, 0.05, 8.0)
    end = start + increment * (beams - 1)
    cw = sent(raw[::-1].copy(), end, -increment, 0.05, 8.0)
    turned = sent(raw, start - 0.7, increment, 0.05, 8.0)
    values = sector_state(measured_beams(ccw), bearing, 8, RADIUS, 0.0)
    assert np.allclose(sector_state(measured_beams(cw), bearing, 8, RADIUS, 0.0), values, atol=1e-9)
    assert np.allclose(sector_state(measured_beams(turned, scan_yaw=0.7), bearing, 8, RADIUS, 0.0), values,
                       atol=1e-9)
    denser = sent(room(start + increment / 2 * np.arange(2 * beams)), start, increment / 2, 0.05, 8.0)
    assert np.all(sector_state(measured_beams(denser), bearing, 8, RADIUS, 0.0) <= values + 1e-12)
    assert np.all(values < 2.2), "every sector of the room sees a wall"


def test_a_partial_field_of_view_leaves_the_unseen_sectors_at_unseen_clearance() -> None:
    """A 270° lidar (TurtleBot-like angles, the rear quarter blind): the sectors it covers read as with a full
    ring, those it does not cover read ``unseen_clearance``."""
    full = 720
    angles = -math.pi + 2 * math.pi * np.arange(full) / full
    ranges = room(angles)
    front = np.abs(angles) <= 3 * math.pi / 4
    partial = sent(ranges[front], float(angles[front][0]), 2 * math.pi / full, 0.05, 8.0)
    seen = sector_state(measured_beams(partial), 0.0, 8, RADIUS, 0.5)
    whole = sector_state(measured_beams(sent(ranges, -math.pi, 2 * math.pi / full, 0.05, 8.0)), 0.0, 8,
                         RADIUS, 0.5)
    assert seen[4] == 0.5, "the sector straight behind has no beam"
    for j in (0, 1, 7):
        assert seen[j] == whole[j]
    assert np.all(seen <= 2.0)


def test_rep_117_values() -> None:
    """+inf: nothing within range_max (free); -inf: too close (range_min); NaN and finite values outside the
    limits: not measurements (left out; a sector of only those is unseen)."""
    scan = sent(np.array([math.inf, -math.inf, math.nan, 0.01, 9.0, 1.0, 2.0, 3.0]), -math.pi, math.pi / 4,
                     0.05, 3.5)
    beams = measured_beams(scan)
    assert beams.ranges.tolist() == [3.5, 0.05, 1.0, 2.0, 3.0]
    assert beams.angles.tolist() == pytest.approx([-math.pi, -3 * math.pi / 4, math.pi / 4, math.pi / 2,
                                                   3 * math.pi / 4])
    values = sector_state(beams, -math.pi, 8, RADIUS, 0.7)
    assert values.tolist() == pytest.approx([3.3, 0.0, 0.7, 0.7, 0.7, 0.8, 1.8, 2.8])
    assert sector_state(measured_beams(sent(np.full(5, math.nan), 0.0, 0.1, 0.0, 1.0)), 0.0, 8, RADIUS,
                        0.7).tolist() == [0.7] * 8
    with pytest.raises(FuzzyQError, match="finite"):
        measured_beams(sent(np.ones(3), math.nan, 0.1, 0.0, 1.0))


@settings(max_examples=100, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi), st.floats(-5, 5), st.floats(-5, 5))
def test_goal_geometry_in_the_robot_frame(x: float, y: float, yaw: float, gx: float, gy: float) -> None:
    goal = goal_geometry(PlanarPose(x, y, yaw), gx, gy)
    assert goal.distance == pytest.approx(math.hypot(gx - x, gy - y))
    assert -math.pi <= goal.bearing < math.pi
    if goal.distance > 1e-6:
        ahead = (x + goal.distance * math.cos(yaw + goal.bearing), y + goal.distance * math.sin(yaw + goal.bearing))
        assert ahead == pytest.approx((gx, gy), abs=1e-9)
    assert goal_geometry(PlanarPose(0.0, 0.0, math.pi / 2), 0.0, 2.0) == pytest.approx((0.0, 2.0))


@settings(max_examples=200, deadline=None)
@given(st.floats(-10, 10), st.sampled_from(["omni", "diff_drive"]), st.floats(0.05, 3.0), st.floats(0.1, 4.0),
       st.floats(0.05, 2.0))
def test_commands_stay_within_the_robot_limits(heading: float, drive: str, linear: float, angular: float,
                                               period: float) -> None:
    """The policy's command of a heading (the straight action at goal bearing ``heading``) is the design's mapping
    for the robot, within its limits: omni translates, diff_drive turns onto the heading and drives forward."""
    s = DriveSettings(policy="straight", drive=drive, max_linear_speed=linear, max_angular_speed=angular,
                      control_period=period)
    _, design = split_parameters({**policy_node_parameters(), **dataclasses.asdict(s)})
    assert (design.robot, design.max_speed, design.max_yaw_rate, design.control_period) == (drive, linear, angular,
                                                                                            period)
    vx, vy, wz = clamp_command(StateBuilder(design).straight(heading), s)
    assert math.hypot(vx, vy) <= linear * (1 + 1e-12) and abs(wz) <= angular
    if drive == "omni":
        assert (vx, vy, wz) == pytest.approx((linear * math.cos(heading), linear * math.sin(heading), 0.0))
    else:
        error = math.remainder(heading, 2 * math.pi)
        assert vy == 0.0 and vx >= 0.0, "a differential robot never drives sideways or backwards"
        assert vx == pytest.approx(linear * max(math.cos(error), 0.0), abs=1e-12)
        assert wz == pytest.approx(max(-angular, min(angular, error / period)), abs=1e-9)
    big = clamp_command((30.0, -40.0, -99.0), s)
    assert math.hypot(*big[:2]) == pytest.approx(linear) and big[0] / big[1] == pytest.approx(-0.75)
    assert big[2] == -angular


def test_status_idle_stale_active_reached() -> None:
    policy = DrivingPolicy(DriveSettings(policy="straight", input_timeout=0.5, goal_tolerance=0.3), StateDesign())
    pose = PlanarPose(0.0, 0.0, 0.0)
    assert policy.status(10.0, 10.0, 10.0, pose) == "idle"
    with pytest.raises(FuzzyQError, match="no goal"):
        policy.decide(ring(np.ones(16)), pose)
    policy.set_goal(2.0, 0.0)
    assert policy.status(10.0, None, 10.0, pose) == "stale_input", "never received"
    assert policy.status(10.0, 9.4, 10.0, pose) == "stale_input", "scan too old"
    assert policy.status(10.0, 10.0, 9.49, pose) == "stale_input", "odometry too old"
    assert policy.status(10.0, 9.5, 9.5, pose) == "active"
    assert policy.status(10.0, 10.0, 10.0, PlanarPose(1.75, 0.1, 1.0)) == "reached"
    assert policy.status(10.0, 10.0, 10.0, pose) == "reached", "reached stays reached until a new goal"
    assert policy.status(20.0, 10.0, 10.0, pose) == "stale_input", "stale input still stops a reached robot"
    policy.set_goal(-3.0, 0.0)
    assert policy.status(10.0, 10.0, 10.0, pose) == "active"
    command = policy.decide(ring(np.full(16, 4.0)), pose).command
    assert command == pytest.approx((-2.5, 0.0, 0.0)), "straight for the goal behind"
    with pytest.raises(FuzzyQError, match="finite"):
        policy.set_goal(math.nan, 0.0)


def test_settings_and_parameters() -> None:
    values = policy_node_parameters()
    assert values["policy"] == "learned" and values["checkpoint"] == "" and "max_speed" not in values
    assert values["clearance_centres"] == [0.0, 0.4, 1.5]
    with pytest.raises(FuzzyQError, match="checkpoint must name"):
        split_parameters(values)
    drive, design = split_parameters({**values, "policy": "straight", "max_linear_speed": 0.22})
    assert drive.max_linear_speed == design.max_speed == 0.22
    assert design == dataclasses.replace(StateDesign(), max_speed=0.22)
    for name, bad in (("drive", "tank"), ("trigger", "sometimes"), ("control_period", 0.0),
                      ("input_timeout", math.inf), ("goal_tolerance", -1.0), ("latency_window", 0),
                      ("odom_frame", "")):
        with pytest.raises(FuzzyQError, match=name):
            DriveSettings(policy="straight", **{name: bad})
    with pytest.raises(FuzzyQError, match="state_design"):
        DriveSettings(checkpoint="x.npz", state_design="guess")
    mismatched = FuzzyQLearner(StateDesign(actions=8).rule_base(), FQLConfig())
    with pytest.raises(FuzzyQError, match="do not match"):
        DrivingPolicy(DriveSettings(checkpoint="x.npz", state_design="parameters"), StateDesign(), learner=mismatched)


def test_the_state_design_comes_from_the_checkpoint() -> None:
    """``state_design: checkpoint`` (the default): the diff_drive design's sets from its rule base while every
    design parameter is at its default; the robot's own quantities stay the parameters'; a parameter set by hand
    that the checkpoint contradicts is refused, one that agrees is accepted."""
    from fuzzy_q_ros.navigation.evaluation import robot_settings

    world, trained = robot_settings("diff_drive")
    learner = FuzzyQLearner(trained.rule_base(), FQLConfig())
    settings_ = DriveSettings(checkpoint="in memory", drive="diff_drive", max_linear_speed=world.max_speed,
                              max_angular_speed=world.max_yaw_rate, control_period=world.control_period)
    values = {**policy_node_parameters(), **dataclasses.asdict(settings_), "robot_radius": world.robot_radius}
    _, given = split_parameters(values)
    assert not given.matches(learner.value_function), "the defaults are the omni design's"
    policy = DrivingPolicy(settings_, given, learner=learner)
    assert policy.design == trained
    agreeing = split_parameters({**values, "memory_centres": list(trained.memory_centres)})[1]
    assert DrivingPolicy(settings_, agreeing, learner=learner).design == trained
    contradicting = split_parameters({**values, "clearance_centres": [0.0, 0.3, 1.0]})[1]
    with pytest.raises(FuzzyQError, match=re.escape("clearance_centres is [0.0, 0.3, 1.0] but the checkpoint's")):
        DrivingPolicy(settings_, contradicting, learner=learner)
    with pytest.raises(FuzzyQError, match="do not match"):
        DrivingPolicy(dataclasses.replace(settings_, state_design="parameters"), given, learner=learner)


def test_same_commands_as_the_lockstep_agent_on_the_simulators_observations() -> None:
    """Differential: the simulator's 16-ray observations, as its ring scan (+inf where no return), its pose and
    goal given to the driving policy as odometry and a goal pose; the lockstep learner's greedy NavigationAgent on
    the same observations (its decoded ranges and goal). Same random rule base: the same action and command at
    every step of several episodes (the memory dimension included), the robot driven by those commands."""
    learner = random_learner()
    agent = NavigationAgent(learner, StateDesign(), learn=False)
    policy = DrivingPolicy(DriveSettings(checkpoint="in memory"), StateDesign(), learner=learner)
    config = WorldConfig()
    steps = actions = 0
    with World(config) as world:
        for seed in range(4):
            obs = world.reset(seed)
            policy.set_goal(*world.goal)
            expected = agent.start(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance)
            for _ in range(60):
                scan = sent(obs.scan_ranges.astype(np.float32).astype(float), -math.pi,
                                 2 * math.pi / config.num_rays, 0.0, config.ray_range)
                decision = policy.decide(scan, PlanarPose(*obs.pose))
                assert decision.action == agent.action
                assert decision.command == pytest.approx(expected, abs=1e-12)
                steps += 1
                actions += decision.action != StateDesign().actions // 2
                obs, _, terminated, truncated, _ = world.step(decision.command)
                if terminated or truncated:
                    break
                ranges = np.where(obs.hits, obs.ranges.astype(np.float32), config.ray_range).astype(float)
                expected = agent.step(ranges, obs.angles, obs.goal_bearing, obs.goal_distance, reward=0.0,
                                      terminated=False, truncated=False)
    assert steps > 60 and actions > 10, "the random rule base does not just head for the goal"


def test_diff_drive_same_commands_as_the_lockstep_agent_on_the_simulators_observations() -> None:
    """Differential, diff_drive: the 360-beam TurtleBot3-like scan as /scan carries it (float32, +inf for no return,
    -inf below range_min), the pose and goal as odometry and a goal pose; the learner's greedy NavigationAgent on
    the same scan as the learner node decodes it (-inf read as range_min, +inf as range_max). Same random rule base
    of the robot's design: the same action and (v, 0, ω) command at every step, the robot driven by them."""
    from fuzzy_q_ros.navigation.evaluation import robot_settings

    config, design = robot_settings("diff_drive")
    learner = FuzzyQLearner(design.rule_base(), FQLConfig(seed=4))
    learner.value_function.q[...] = np.random.default_rng(4).normal(size=learner.value_function.q.shape)
    agent = NavigationAgent(learner, design, learn=False)
    settings_ = DriveSettings(checkpoint="in memory", drive="diff_drive", max_linear_speed=config.max_speed,
                              max_angular_speed=config.max_yaw_rate, control_period=config.control_period,
                              goal_tolerance=config.goal_radius)
    _, policy_design = split_parameters({**policy_node_parameters(), **dataclasses.asdict(settings_),
                                         **{name: getattr(design, name) for name in ("clearance_centres",
                                                                                     "distance_centres",
                                                                                     "memory_centres",
                                                                                     "robot_radius")}})
    assert policy_design == design
    policy = DrivingPolicy(settings_, policy_design, learner=learner)
    range_min, range_max = float(np.float32(config.ray_range_min)), config.ray_range
    steps = turning = 0
    with World(config) as world:
        for seed in range(6):
            obs = world.reset(seed)
            policy.set_goal(*world.goal)
            decoded = obs.ranges
            expected = agent.start(decoded, obs.angles, obs.goal_bearing, obs.goal_distance)
            for _ in range(80):
                wire = obs.scan_ranges.astype(np.float32).astype(float)
                decision = policy.decide(sent(wire, -math.pi, 2 * math.pi / config.num_rays, range_min,
                                                   range_max), PlanarPose(*obs.pose))
                assert decision.action == agent.action
                assert decision.command == pytest.approx(expected, abs=1e-12)
                assert decision.command[1] == 0.0
                steps += 1
                turning += decision.command[2] != 0.0
                obs, _, terminated, truncated, _ = world.step(decision.command)
                if terminated or truncated:
                    break
                wire = obs.scan_ranges.astype(np.float32).astype(float)
                decoded = np.where(np.isneginf(wire), range_min, np.where(np.isposinf(wire), range_max, wire))
                expected = agent.step(decoded, obs.angles, obs.goal_bearing, obs.goal_distance, reward=0.0,
                                      terminated=False, truncated=False)
    assert steps > 60 and turning > 20, "the random rule base turns the robot"


def test_no_beam_at_all_is_all_unseen() -> None:
    assert sector_state(Beams(np.zeros(0), np.zeros(0)), 0.3, 8, RADIUS, 0.4).tolist() == [0.4] * 8


def test_a_reduced_checkpoint_drives_as_the_lockstep_agent_on_it(tmp_path: Path) -> None:
    """The HOSVD-reduced rule base (`fuzzy_q compress`), loaded from its checkpoint file: the same first command
    as the greedy NavigationAgent on the same reduced learner, on the simulator's first observations."""
    from fuzzy_q_ros.core.checkpoint import load_learner, save_learner
    from fuzzy_q_ros.navigation.defaults import DEFAULT_RANKS
    from fuzzy_q_ros.reduction.hosvd import reduce_rule_base

    full = random_learner(5).value_function
    reduced = reduce_rule_base(full.q, full.partitions, full.action_partition, ranks=DEFAULT_RANKS)
    path = save_learner(tmp_path / "reduced.npz", FuzzyQLearner(reduced, FQLConfig()))
    policy = DrivingPolicy(DriveSettings(checkpoint=str(path)), StateDesign())
    assert policy.learner.value_function.checkpoint_kind == "reduced"
    agent = NavigationAgent(load_learner(path), StateDesign(), learn=False)
    config = WorldConfig()
    with World(config) as world:
        for seed in range(5):
            obs = world.reset(seed)
            policy.set_goal(*world.goal)
            expected = agent.start(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance)
            scan = sent(obs.scan_ranges, -math.pi, 2 * math.pi / config.num_rays, 0.0, config.ray_range)
            assert policy.decide(scan, PlanarPose(*obs.pose)).command == pytest.approx(expected, abs=1e-12)

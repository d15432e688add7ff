"""The differential-drive robot: unicycle kinematics (never sideways, within its limits, the exact arc against a fine
Euler integration and a sampled distance), the world sweeping that arc for collisions and the goal, the lidar's
minimum range (REP 117), the preset and its validation, and the state design's turn-then-drive mapping."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose
from fuzzy_q_ros.navigation.defaults import ROBOT_DESIGNS
from fuzzy_q_ros.navigation.evaluation import robot_settings
from fuzzy_q_ros.navigation.state import StateBuilder, StateDesign, turn_then_drive
from sim_node.kinematics import StepPath, limited
from sim_node.layouts import Layout, Obstacle
from sim_node.world import World
from sim_node.world_config import ROBOT_PRESETS, WorldConfig, robot_world

speeds = st.floats(-5.0, 5.0)
rates = st.floats(-10.0, 10.0)
poses = st.builds(PlanarPose, st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-math.pi, math.pi))


def unicycle(start: PlanarPose, v: float, w: float, duration: float) -> StepPath:
    return StepPath(start, limited("diff_drive", v, 0.0, w, max_speed=10.0, max_yaw_rate=20.0), duration, True)


@settings(max_examples=300, deadline=None)
@given(speeds, st.floats(-5.0, 5.0), rates, st.floats(0.01, 3.0), st.floats(0.01, 10.0))
def test_commands_are_limited_and_never_sideways(vx: float, vy: float, wz: float, max_speed: float,
                                                 max_yaw_rate: float) -> None:
    twist = limited("diff_drive", vx, vy, wz, max_speed=max_speed, max_yaw_rate=max_yaw_rate)
    assert twist.vy == 0.0
    assert abs(twist.vx) <= max_speed and abs(twist.wz) <= max_yaw_rate
    assert twist.vx == max(-max_speed, min(max_speed, vx)) and twist.wz == max(-max_yaw_rate, min(max_yaw_rate, wz))
    assert twist.clamped == (vy != 0.0 or abs(vx) > max_speed or abs(wz) > max_yaw_rate)


@settings(max_examples=100, deadline=None)
@given(poses, speeds, rates, st.floats(0.05, 1.0), st.floats(0.0, 1.0))
def test_the_arc_is_the_integral_of_driving_along_the_heading(start: PlanarPose, v: float, w: float, duration: float,
                                                              fraction: float) -> None:
    """An Euler integration of ẋ = v cos ψ, ẏ = v sin ψ, ψ̇ = ω in 2000 substeps (motion only along the heading)
    ends where :meth:`StepPath.at` says; the path is |v|·t long and its small steps have no sideways part."""
    path = unicycle(start, v, w, duration)
    x, y, yaw = start
    substeps = 2000
    dt = fraction * duration / substeps
    for _ in range(substeps):
        x, y = x + v * dt * math.cos(yaw + 0.5 * w * dt), y + v * dt * math.sin(yaw + 0.5 * w * dt)
        yaw += w * dt
    assert path.at(fraction) == pytest.approx((x, y, yaw), abs=1e-6)
    assert path.length == pytest.approx(abs(v) * duration)
    early = path.at(1e-4)
    dx, dy = early.x - start.x, early.y - start.y
    sideways = -math.sin(start.yaw) * dx + math.cos(start.yaw) * dy
    assert abs(sideways) <= 1e-7 * (1.0 + abs(v * w) * duration ** 2)


@settings(max_examples=100, deadline=None)
@given(poses, speeds, rates | st.floats(-1e-6, 1e-6), st.floats(0.05, 1.0),
       st.tuples(st.floats(-4.0, 4.0), st.floats(-4.0, 4.0)))
@example(PlanarPose(0.0, 3.0, 3.0), 3.0, 1.491873530106822e-07, 1.0, (0.0, 3.0))
def test_distance_to_the_path_is_the_least_over_its_points(start: PlanarPose, v: float, w: float, duration: float,
                                                           point: tuple[float, float]) -> None:
    path = unicycle(start, v, w, duration)
    samples = [path.at(f) for f in np.linspace(0.0, 1.0, 2001)]
    sampled = min(math.hypot(point[0] - p.x, point[1] - p.y) for p in samples)
    step = path.length / 2000
    assert sampled - step - 1e-12 <= path.distance_to(*point) <= sampled + 1e-9


def test_omni_commands_keep_their_direction() -> None:
    twist = limited("omni", 3.0, 4.0, -7.0, max_speed=2.5, max_yaw_rate=math.pi)
    assert (twist.vx, twist.vy, twist.wz, twist.clamped) == pytest.approx((1.5, 2.0, -math.pi, True))
    path = StepPath(PlanarPose(1.0, 2.0, math.pi / 2), twist, 0.1, False)
    assert path.at(1.0)[:2] == pytest.approx((1.0 - 0.2, 2.0 + 0.15))


def arc_world(obstacles: tuple[Obstacle, ...], goal: tuple[float, float]) -> World:
    """A diff-drive world with 1 m/s and 1 s steps, so that an arc bulges well away from its chord."""
    config = robot_world("diff_drive", max_speed=1.0, control_period=1.0, arena_size=6.0)
    return World(config, Layout(6.0, obstacles, (0.0, 0.0, 0.0), goal))


def test_the_collision_sweep_follows_the_arc() -> None:
    """v = 1 m/s, ω = 2 rad/s for 1 s: an arc of radius 0.5 m whose middle is 0.23 m off the chord. A small
    obstacle on the middle of the arc stops the robot before it; the same obstacle on the chord's middle is missed
    (a straight sweep would do the opposite)."""
    path = StepPath(PlanarPose(0.0, 0.0, 0.0), limited("diff_drive", 1.0, 0.0, 2.0, max_speed=1.0, max_yaw_rate=2.84),
                    1.0, True)
    middle, end = path.at(0.5), path.at(1.0)
    chord_middle = (end.x / 2.0, end.y / 2.0)
    assert math.dist(middle[:2], chord_middle) > 0.2
    with arc_world((Obstacle("cylinder", middle.x, middle.y, (0.03, 0.03)),), (2.5, -2.5)) as world:
        world.reset(0)
        _, reward, terminated, _, info = world.step((1.0, 0.0, 2.0))
        assert info["outcome"] == "collision" and terminated and reward == world.config.reward_collision
        assert math.dist(info["position"], middle[:2]) >= world.config.robot_radius + 0.03
        assert math.dist(info["position"], (0.0, 0.0)) > 0.0
    with arc_world((Obstacle("cylinder", *chord_middle, (0.03, 0.03)),), (2.5, -2.5)) as world:
        world.reset(0)
        _, _, _, _, info = world.step((1.0, 0.0, 2.0))
        assert info["outcome"] == "running"
        assert (*info["position"], info["yaw"]) == pytest.approx(tuple(end))


def test_the_goal_is_reached_on_the_arc_not_the_chord() -> None:
    path = StepPath(PlanarPose(0.0, 0.0, 0.0), limited("diff_drive", 1.0, 0.0, 2.0, max_speed=1.0, max_yaw_rate=2.84),
                    1.0, True)
    middle, end = path.at(0.5), path.at(1.0)
    with arc_world((), (middle.x, middle.y)) as world:
        world.reset(0)
        assert world.step((1.0, 0.0, 2.0))[4]["outcome"] == "goal"
    with arc_world((), (end.x / 2.0, end.y / 2.0)) as world:
        world.reset(0)
        assert world.step((1.0, 0.0, 2.0))[4]["outcome"] == "running"


def test_a_sideways_command_is_dropped_and_counted_clamped() -> None:
    with arc_world((), (2.5, -2.5)) as world:
        world.reset(0)
        _, _, _, _, info = world.step((0.0, 0.5, 0.0))
        assert info["position"] == (0.0, 0.0) and info["clamped"]
        _, _, _, _, info = world.step((-5.0, 0.0, 0.0))
        assert info["position"] == pytest.approx((-1.0, 0.0)) and info["clamped"]


def test_returns_nearer_than_range_min_read_range_min_and_minus_inf_on_the_scan() -> None:
    """TurtleBot3 lidar: 360 beams, 0.12-3.5 m. A cylinder whose surface is 0.11 m ahead: the beam straight ahead
    reads 0.12 m in the observation and -inf in the REP 117 scan; beams with no return are +inf."""
    config = robot_world("diff_drive")
    with World(config, Layout(config.arena_size, (Obstacle("cylinder", 0.16, 0.0, (0.05, 0.05)),), (0.0, 0.0, 0.0),
                                 (1.5, 1.5))) as world:
        obs = world.reset(0)
    ahead = int(np.argmin(np.abs(obs.angles)))
    assert obs.ranges.shape == (360,) and obs.angles[ahead] == 0.0
    assert obs.hits[ahead] and obs.ranges[ahead] == config.ray_range_min
    assert obs.scan_ranges[ahead] == -math.inf
    assert np.all(obs.ranges >= config.ray_range_min) and np.all(obs.ranges <= config.ray_range)
    assert np.all(np.isposinf(obs.scan_ranges[~obs.hits]))
    measured = obs.hits & (obs.ranges > config.ray_range_min)
    np.testing.assert_array_equal(obs.scan_ranges[measured], obs.ranges[measured])


def test_the_preset_is_the_one_source_of_the_robot() -> None:
    world, design = robot_settings("diff_drive")
    assert (world.robot, world.robot_radius, world.max_speed, world.max_yaw_rate, world.num_rays, world.ray_range,
            world.ray_range_min) == ("diff_drive", 0.105, 0.22, 2.84, 360, 3.5, 0.12)
    assert all(getattr(world, name) == value for name, value in ROBOT_PRESETS["diff_drive"].items())
    assert (design.robot, design.robot_radius, design.max_speed, design.max_yaw_rate, design.control_period) == (
        "diff_drive", world.robot_radius, world.max_speed, world.max_yaw_rate, world.control_period)
    assert all(getattr(design, name) == value for name, value in ROBOT_DESIGNS["diff_drive"].items())
    assert robot_settings("omni") == (WorldConfig(), StateDesign())
    full_speed_steps = world.step_limit * world.max_speed * world.control_period / world.arena_diagonal
    assert full_speed_steps > 4.0, "an episode allows several crossings of the arena at full speed"


@pytest.mark.parametrize(("build", "field"), [
    (lambda: WorldConfig(robot="tank"), "robot must be one of"),
    (lambda: WorldConfig(ray_range_min=-0.1), "ray_range_min must be >= 0"),
    (lambda: WorldConfig(ray_range_min=4.0), r"ray_range_min \(4.0\) must be < ray_range"),
    (lambda: robot_world("hovercraft"), "robot must be one of"),
    (lambda: StateDesign(robot="tank"), "StateDesign.robot"),
    (lambda: StateDesign(max_yaw_rate=0.0), "StateDesign.max_yaw_rate"),
    (lambda: StateDesign(control_period=math.nan), "StateDesign.control_period"),
])
def test_bad_robot_settings_name_the_field(build: object, field: str) -> None:
    with pytest.raises(FuzzyQError, match=field):
        build()


@settings(max_examples=300, deadline=None)
@given(st.floats(-10.0, 10.0))
def test_turn_then_drive(heading: float) -> None:
    _, design = robot_settings("diff_drive")
    v, vy, w = turn_then_drive(heading, design)
    error = math.remainder(heading, 2.0 * math.pi)
    assert vy == 0.0 and 0.0 <= v <= design.max_speed and abs(w) <= design.max_yaw_rate
    assert v == pytest.approx(design.max_speed * max(math.cos(error), 0.0), abs=1e-12)
    if abs(error) <= design.max_yaw_rate * design.control_period:
        assert w * design.control_period == pytest.approx(error, abs=1e-9), "onto the heading within one step"
    else:
        assert w == math.copysign(design.max_yaw_rate, error)


@given(st.floats(-math.pi, math.pi - 1e-9), st.integers(0, 15))
def test_diff_drive_memory_is_the_heading_still_to_turn_to(bearing: float, action: int) -> None:
    """The goal at robot-frame bearing φ: at the first step the memory is the robot's own heading from the goal,
    -φ; after a command to heading θ it is the part of θ the command's turn (ω·period) did not reach, from the goal:
    -φ again once the robot faces θ (a turn within one step), else the rest of the turn, on the side it turns."""
    _, design = robot_settings("diff_drive")
    builder = StateBuilder(design)
    builder.reset()
    ranges, angles = np.full(360, 3.5), -math.pi + 2 * math.pi * np.arange(360) / 360
    first = builder.state(ranges, angles, bearing, 1.0)
    _, _, w = builder.command(action, bearing)
    second = builder.state(ranges, angles, bearing, 1.0)
    target = math.remainder(bearing + design.action_angles[action], 2 * math.pi)
    rest = target - w * design.control_period
    reached = abs(target) <= design.max_yaw_rate * design.control_period

    def same_angle(a: float, b: float) -> bool:
        return abs(math.remainder(a - b, 2 * math.pi)) <= 1e-9

    assert -math.pi <= first[-1] < math.pi and -math.pi <= second[-1] < math.pi
    assert same_angle(first[-1], -bearing)
    assert same_angle(second[-1], (0.0 if reached else rest) - bearing)
    if not reached:
        assert math.copysign(1.0, rest) == math.copysign(1.0, w), "the rest of the turn is on the side it turns"


def test_a_checkpoint_records_its_robot_and_another_robot_refuses_it(tmp_path: Path) -> None:
    from fuzzy_q_ros.core.checkpoint import save_learner
    from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
    from fuzzy_q_ros.navigation.driving import DriveSettings, DrivingPolicy
    from fuzzy_q_ros.navigation.trained_task import checkpoint_robot, design_of

    world, design = robot_settings("diff_drive")
    learner = FuzzyQLearner(design.rule_base(), FQLConfig())
    trained = save_learner(tmp_path / "diff.npz", learner, task={"robot": "diff_drive"})
    untagged = save_learner(tmp_path / "omni.npz", learner)
    assert (checkpoint_robot(trained), checkpoint_robot(untagged)) == ("diff_drive", "omni")
    assert design_of(learner.value_function, world=world) == design
    omni = DriveSettings(checkpoint=str(trained))
    with pytest.raises(FuzzyQError, match="trained for the diff_drive robot, not omni"):
        DrivingPolicy(omni, StateDesign(**{**design.__dict__, "robot": "omni"}))
    with pytest.raises(FuzzyQError, match="labelled for the omni robot, but its partitions are the diff_drive robot's"):
        DrivingPolicy(DriveSettings(checkpoint=str(untagged), drive="diff_drive"), design)
    with pytest.raises(FuzzyQError, match="drive is 'omni' but the state design's robot is 'diff_drive'"):
        DrivingPolicy(omni, design)

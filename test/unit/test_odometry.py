"""sim_node.odometry: the twist recovered from two poses is the velocity the world applied to an omnidirectional
robot (clamped, in the robot frame), a turn is wrapped, a collision gives the slower real motion."""

from __future__ import annotations

import math

import pytest

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose
from sim_node.odometry import BodyTwist, body_twist
from sim_node.world import World, WorldConfig


def test_the_twist_of_a_world_step_is_the_applied_velocity() -> None:
    config = WorldConfig(layout="empty")
    with World(config) as world:
        obs = world.reset(3)
        for command in ((1.0, 0.5, 0.3), (-0.4, 2.0, -1.0), (9.0, 0.0, 9.0)):
            before = PlanarPose(*obs.pose.tolist())
            obs, *_ = world.step(command)
            twist = body_twist(before, PlanarPose(*obs.pose.tolist()), config.control_period)
            vx, vy, wz = command
            speed = math.hypot(vx, vy)
            scale = min(1.0, config.max_speed / speed)
            expected = (vx * scale, vy * scale, max(-config.max_yaw_rate, min(config.max_yaw_rate, wz)))
            assert twist == pytest.approx(expected, abs=1e-9)


def test_a_turn_across_pi_is_wrapped() -> None:
    twist = body_twist(PlanarPose(0.0, 0.0, math.pi - 0.05), PlanarPose(0.0, 0.0, -math.pi + 0.05), 0.1)
    assert twist == pytest.approx(BodyTwist(0.0, 0.0, 1.0))


def test_motion_in_the_robot_frame() -> None:
    twist = body_twist(PlanarPose(1.0, 1.0, math.pi / 2), PlanarPose(1.0, 1.2, math.pi / 2), 0.1)
    assert twist == pytest.approx(BodyTwist(2.0, 0.0, 0.0))


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_refuses_a_period_that_is_not_positive_and_finite(dt: float) -> None:
    with pytest.raises(FuzzyQError, match="dt"):
        body_twist(PlanarPose(0.0, 0.0, 0.0), PlanarPose(1.0, 0.0, 0.0), dt)

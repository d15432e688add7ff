"""The robot's odometry twist from two successive poses, as a wheel-odometry source reports it on ``/odom``.

The world moves the robot kinematically: over one control period the commanded velocity (after the world's clamps,
and cut short by a collision) is rotated into the world frame with the heading at the start of the step and
integrated. The twist that ``nav_msgs/Odometry`` carries is that motion in the robot frame (``child_frame_id``),
so it is recovered here from the poses before and after the step: exactly the velocity the world applied for an
omnidirectional step, the mean velocity over the step for any other kinematics. Computing it from the poses keeps
the odometry independent of how the world integrates a command.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import TWO_PI, PlanarPose


class BodyTwist(NamedTuple):
    """A planar velocity in the robot frame: ``vx`` forward, ``vy`` left (m/s), ``wz`` counter-clockwise (rad/s)."""

    vx: float
    vy: float
    wz: float


ZERO_TWIST = BodyTwist(0.0, 0.0, 0.0)
"""The twist of a robot standing still (before its first step, while it waits for a goal, after an episode)."""


def body_twist(before: PlanarPose, after: PlanarPose, dt: float) -> BodyTwist:
    """The mean velocity over ``dt`` seconds (> 0) that moves the robot from ``before`` to ``after``, in the robot
    frame at ``before`` (the frame the world rotated the command with); the yaw change is wrapped into [-π, π)."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise FuzzyQError(f"dt must be a finite number > 0, got {dt!r}")
    dx, dy = after.x - before.x, after.y - before.y
    c, s = math.cos(before.yaw), math.sin(before.yaw)
    turn = (after.yaw - before.yaw + math.pi) % TWO_PI - math.pi
    return BodyTwist((c * dx + s * dy) / dt, (-s * dx + c * dy) / dt, turn / dt)

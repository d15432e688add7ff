"""The kinematics of the world's robots over one control period: the command within the robot's limits and the path
its centre follows, which the world sweeps for collisions and tests against the goal.

* ``omni`` (the paper's robot): the robot-frame velocity ``(vx, vy)``, its norm scaled down to ``max_speed``
  (direction kept), is rotated into the world frame with the heading at the start of the step and integrated
  (explicit Euler): the centre moves along a straight segment; the yaw rate, clipped to ``max_yaw_rate``, turns the
  heading over the step.
* ``diff_drive`` (unicycle): the robot moves only along its heading, at ``v = vx`` clipped to ``±max_speed``,
  turning at ``ω = wz`` clipped to ``±max_yaw_rate``; ``vy`` is dropped (a differential drive cannot move sideways).
  The pose is integrated exactly: with ``h = ω·t/2`` the centre moves by the chord ``v·t·sin(h)/h`` in the direction
  ``yaw + h``, so the path is the arc of radius ``|v/ω|`` (a segment for ``ω = 0``, a turn on the spot for ``v = 0``),
  tangent to the heading at every point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from fuzzy_q_ros.geometry import PlanarPose

STRAIGHT_SWEEP = 1e-9
"""A unicycle step that turns by less than this (rad) is taken as its chord in :meth:`StepPath.distance_to` (the
arc is then within ``length·1e-9/8`` of it; the centre of the arc would be numerically at infinity)."""


class Twist(NamedTuple):
    """A robot-frame command within the robot's limits: ``vx``, ``vy`` (m/s), ``wz`` (rad/s), and whether a limit
    changed it (``clamped``)."""

    vx: float
    vy: float
    wz: float
    clamped: bool


def limited(robot: str, vx: float, vy: float, wz: float, *, max_speed: float, max_yaw_rate: float) -> Twist:
    """The command ``(vx, vy, wz)`` (finite, robot frame) within the limits of ``robot`` (module docstring)."""
    clamped = False
    if robot == "diff_drive":
        if vy != 0.0:
            vy, clamped = 0.0, True
        if abs(vx) > max_speed:
            vx, clamped = math.copysign(max_speed, vx), True
    else:
        speed = math.hypot(vx, vy)
        if speed > max_speed:
            vx, vy, clamped = vx * max_speed / speed, vy * max_speed / speed, True
    if abs(wz) > max_yaw_rate:
        wz, clamped = math.copysign(max_yaw_rate, wz), True
    return Twist(vx, vy, wz, clamped)


@dataclass(frozen=True)
class StepPath:
    """The path of the robot's centre over one step of ``duration`` s from ``start`` under ``twist`` (a command
    within the limits), for the ``unicycle`` (diff_drive) or the omni robot (module docstring)."""

    start: PlanarPose
    twist: Twist
    duration: float
    unicycle: bool

    @property
    def length(self) -> float:
        """Length of the path of the centre over the whole step (m)."""
        return (abs(self.twist.vx) if self.unicycle else math.hypot(self.twist.vx, self.twist.vy)) * self.duration

    def at(self, fraction: float) -> PlanarPose:
        """The pose after ``fraction`` (in [0, 1]) of the step."""
        x, y, yaw = self.start
        vx, _, wz, _ = self.twist
        t = fraction * self.duration
        if self.unicycle:
            half = 0.5 * wz * t
            chord = vx * t * (math.sin(half) / half if half else 1.0)
            return PlanarPose(x + chord * math.cos(yaw + half), y + chord * math.sin(yaw + half), yaw + wz * t)
        dx, dy = self._displacement()
        return PlanarPose(x + fraction * dx, y + fraction * dy, yaw + wz * self.duration * fraction)

    def distance_to(self, px: float, py: float) -> float:
        """Least distance from the point ``(px, py)`` to the path of the whole step (m): to the segment, or to the
        arc of a turning unicycle."""
        x, y, yaw = self.start
        v, _, w, _ = self.twist
        sweep = w * self.duration
        if not self.unicycle:
            return _segment_distance((x, y), self._displacement(), (px, py))
        end = self.at(1.0)
        if abs(sweep) < STRAIGHT_SWEEP:
            return _segment_distance((x, y), (end.x - x, end.y - y), (px, py))
        radius = v / w
        cx, cy = x - radius * math.sin(yaw), y + radius * math.cos(yaw)
        offset = math.atan2(py - cy, px - cx) - math.atan2(y - cy, x - cx)
        if abs(sweep) >= 2.0 * math.pi or (offset * math.copysign(1.0, sweep)) % (2.0 * math.pi) <= abs(sweep):
            return _circle_distance((px - x, py - y), (cx - x, cy - y), abs(radius))
        return min(math.hypot(px - x, py - y), math.hypot(px - end.x, py - end.y))

    def _displacement(self) -> tuple[float, float]:
        """The omni robot's world-frame displacement over the whole step (m): the command rotated by the start
        heading, times the duration."""
        yaw, (vx, vy, _, _) = self.start.yaw, self.twist
        c, s = math.cos(yaw), math.sin(yaw)
        return (c * vx - s * vy) * self.duration, (s * vx + c * vy) * self.duration


def _circle_distance(point: tuple[float, float], centre: tuple[float, float], radius: float) -> float:
    """Distance from ``point`` to the circle of ``radius`` about ``centre`` passing through the origin (both relative
    to a point of the circle, m): | |p − c| − r | as (|p|² − 2 p·c) / (|p − c| + r), which keeps its digits when r is
    large against |p| (a nearly straight arc), where the difference of the two lengths would cancel."""
    (px, py), (cx, cy) = point, centre
    denominator = math.hypot(px - cx, py - cy) + radius
    return 0.0 if denominator == 0.0 else abs(px * px + py * py - 2.0 * (px * cx + py * cy)) / denominator


def _segment_distance(start: tuple[float, float], delta: tuple[float, float], point: tuple[float, float]) -> float:
    """Distance from ``point`` to the segment from ``start`` to ``start + delta`` (m)."""
    (x0, y0), (dx, dy), (px, py) = start, delta, point
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((px - x0) * dx + (py - y0) * dy) / length2))
    return math.hypot(px - x0 - t * dx, py - y0 - t * dy)

"""The world-frame scene for viewers: the robot's planar pose and the episode's arena as markers."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from visualization_msgs.msg import Marker, MarkerArray

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose, StampedPose
from msg_tools.conversions.stamps import ns_to_stamp, stamp_to_ns
from msg_tools.conversions.topics import WORLD_FRAME

COORDINATE_LIMIT = 1.0e6
"""Largest magnitude of a scene coordinate or size the viewers take (m): far beyond any arena, and small enough for
the float32 of rerun's geometry."""
MAX_MARKERS = 1024
MAX_LAYOUT_NAME = 64
"""Characters of an arena's layout name."""
"""Largest number of markers of an arena."""


def _bounded(what: str, values: np.ndarray | tuple) -> None:
    """FuzzyQError unless every value is finite and within :data:`COORDINATE_LIMIT` in magnitude."""
    table = np.asarray(values, dtype=np.float64)
    if not (np.all(np.isfinite(table)) and np.all(np.abs(table) <= COORDINATE_LIMIT)):
        raise FuzzyQError(f"{what} must be finite and within +-{COORDINATE_LIMIT:g} m")


def encode_pose(x: float, y: float, yaw: float, stamp_ns: int, frame_id: str = WORLD_FRAME) -> PoseStamped:
    """A planar pose as a PoseStamped (z = 0, rotation about z by ``yaw``); non-finite -> FuzzyQError."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
        raise FuzzyQError(f"pose must be finite, got ({x}, {y}, {yaw})")
    msg = PoseStamped()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return msg


def decode_pose(msg: PoseStamped) -> StampedPose:
    """A PoseStamped as the :class:`~fuzzy_q_ros.geometry.PlanarPose` it holds (yaw of the quaternion's rotation
    about z) with its stamp and frame; non-finite -> FuzzyQError."""
    p, q = msg.pose.position, msg.pose.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    if not (math.isfinite(p.x) and math.isfinite(p.y) and math.isfinite(yaw)):
        raise FuzzyQError(f"pose must be finite, got position ({p.x}, {p.y}), yaw {yaw}")
    _bounded("pose position", (p.x, p.y))
    return StampedPose(PlanarPose(p.x, p.y, yaw), stamp_to_ns(msg.header.stamp), msg.header.frame_id)


@dataclass(frozen=True)
class Arena:
    """The static scene of one episode in the world frame (m, rad).

    ``cylinders`` (n, 3) ``x, y, radius``; ``boxes`` (m, 5) ``x, y, half_x, half_y, yaw``; ``walls`` (w, 5) like
    boxes; ``goal`` (2,) ``x, y`` with ``goal_radius``; ``height`` of obstacles and walls (for 3-D viewers).
    """

    cylinders: np.ndarray
    boxes: np.ndarray
    walls: np.ndarray
    goal: np.ndarray
    goal_radius: float
    height: float
    layout: str = ""
    """The layout the episode was drawn as (``random:6``, ``cluttered``, ``corridor``, …; ``""``: not named)."""

    def __post_init__(self) -> None:
        for name, columns in (("cylinders", 3), ("boxes", 5), ("walls", 5)):
            table = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1, columns)
            _bounded(f"arena {name}", table)
            if np.any(table[:, 2:3 if columns == 3 else 4] < 0.0):
                raise FuzzyQError(f"arena {name} sizes must be >= 0")
            object.__setattr__(self, name, table)
        goal = np.asarray(self.goal, dtype=np.float64)
        if goal.shape != (2,):
            raise FuzzyQError(f"arena goal must be a finite (x, y), got {self.goal!r}")
        _bounded("arena goal", goal)
        _bounded("arena goal_radius and height", (self.goal_radius, self.height))
        if self.goal_radius < 0.0 or self.height < 0.0:
            raise FuzzyQError(f"arena goal_radius and height must be >= 0, got {self.goal_radius}, {self.height}")
        if not (isinstance(self.layout, str) and len(self.layout) <= MAX_LAYOUT_NAME and self.layout.isprintable()):
            raise FuzzyQError(f"arena layout must be a printable name of at most {MAX_LAYOUT_NAME} characters")
        object.__setattr__(self, "goal", goal)


def _marker(ns: str, index: int, kind: int, header, *, pose: tuple, scale: tuple) -> Marker:
    x, y, yaw = pose
    marker = Marker(ns=ns, id=index, type=kind, action=Marker.ADD, header=header)
    marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = float(x), float(y), 0.5 * scale[2]
    marker.pose.orientation.z, marker.pose.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    marker.scale.x, marker.scale.y, marker.scale.z = (float(s) for s in scale)
    marker.color.a = 1.0
    return marker


_COLORS = {"obstacles": (0.55, 0.55, 0.6), "walls": (0.3, 0.3, 0.3), "goal": (0.1, 0.8, 0.2)}


def encode_arena(arena: Arena, stamp_ns: int, frame_id: str = WORLD_FRAME) -> MarkerArray:
    """An :class:`Arena` as a MarkerArray: a DELETEALL first, then CYLINDER / CUBE markers in ns ``obstacles``,
    CUBE markers in ns ``walls`` and a SPHERE in ns ``goal`` (diameter ``2 * goal_radius``)."""
    header = Marker().header
    header.stamp = ns_to_stamp(stamp_ns)
    header.frame_id = frame_id
    h = arena.height
    markers = [Marker(action=Marker.DELETEALL, header=header)]
    for i, (x, y, r) in enumerate(arena.cylinders):
        markers.append(_marker("obstacles", i, Marker.CYLINDER, header, pose=(x, y, 0.0), scale=(2 * r, 2 * r, h)))
    offset = len(arena.cylinders)
    for i, (x, y, hx, hy, yaw) in enumerate(arena.boxes):
        markers.append(
            _marker("obstacles", offset + i, Marker.CUBE, header, pose=(x, y, yaw), scale=(2 * hx, 2 * hy, h))
        )
    for i, (x, y, hx, hy, yaw) in enumerate(arena.walls):
        markers.append(_marker("walls", i, Marker.CUBE, header, pose=(x, y, yaw), scale=(2 * hx, 2 * hy, h)))
    d = 2.0 * arena.goal_radius
    markers.append(_marker("goal", 0, Marker.SPHERE, header, pose=(arena.goal[0], arena.goal[1], 0.0), scale=(d, d, d)))
    for marker in markers[1:]:
        marker.color.r, marker.color.g, marker.color.b = _COLORS[marker.ns]
    if arena.layout:
        label = _marker("layout", 0, Marker.TEXT_VIEW_FACING, header, pose=(0.0, 0.0, 0.0), scale=(0.0, 0.0, 0.3))
        label.text = arena.layout
        markers.append(label)
    return MarkerArray(markers=markers)


def decode_arena(msg: MarkerArray) -> Arena:
    """A MarkerArray from :func:`encode_arena` as an :class:`Arena`; unknown ns/type, no or several goals ->
    FuzzyQError."""
    if len(msg.markers) > MAX_MARKERS:
        raise FuzzyQError(f"an arena holds at most {MAX_MARKERS} markers, got {len(msg.markers)}")
    cylinders, boxes, walls, goals, heights, layouts = [], [], [], [], [], []
    for marker in msg.markers:
        if marker.action == Marker.DELETEALL:
            continue
        p, q, s = marker.pose.position, marker.pose.orientation, marker.scale
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        if marker.ns == "obstacles" and marker.type == Marker.CYLINDER:
            cylinders.append((p.x, p.y, 0.5 * s.x))
        elif marker.ns in ("obstacles", "walls") and marker.type == Marker.CUBE:
            (boxes if marker.ns == "obstacles" else walls).append((p.x, p.y, 0.5 * s.x, 0.5 * s.y, yaw))
        elif marker.ns == "goal" and marker.type == Marker.SPHERE:
            goals.append((p.x, p.y, 0.5 * s.x))
            continue
        elif marker.ns == "layout" and marker.type == Marker.TEXT_VIEW_FACING:
            layouts.append(marker.text)
            continue
        else:
            raise FuzzyQError(f"arena marker ns {marker.ns!r} of type {marker.type} is not part of the contract")
        heights.append(s.z)
    if len(goals) != 1:
        raise FuzzyQError(f"arena must hold exactly one goal marker, got {len(goals)}")
    if len(layouts) > 1:
        raise FuzzyQError(f"arena holds at most one layout marker, got {len(layouts)}")
    return Arena(
        cylinders=np.array(cylinders, dtype=np.float64).reshape(-1, 3),
        boxes=np.array(boxes, dtype=np.float64).reshape(-1, 5),
        walls=np.array(walls, dtype=np.float64).reshape(-1, 5),
        goal=np.array(goals[0][:2]),
        goal_radius=goals[0][2],
        height=max(heights, default=0.0),
        layout=layouts[0] if layouts else "",
    )

"""Arena layouts for the navigation world of paper §3.3: obstacles, start pose and goal point, drawn from a seed.

Coordinates are metres in the world frame, the arena is the square ``[-L/2, L/2]^2`` (``L = arena_size``) bounded by
walls whose inner faces lie on its border. Obstacles are vertical cylinders and boxes.

Guarantees of every random layout (checked in ``test/unit/test_world.py``):

- the start and goal discs (robot radius plus ``clearance``) are free of obstacles and walls, and the start is at
  least ``min_start_goal_distance`` from the goal;
- the bounding circles of any two obstacles, and of an obstacle and a wall, are at least ``min_gap`` apart. Since
  ``min_gap`` is larger than the robot's diameter, the obstacles inflated by the robot radius are disjoint convex sets
  that do not touch the inflated walls, so the free space of the robot's centre is connected: no obstacle
  arrangement can wall off the start from the goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.task import LAYOUTS, MIXED_LAYOUTS, MIXED_OBSTACLES
from sim_node.world_config import scaled_length

if TYPE_CHECKING:
    from sim_node.world_config import WorldConfig

OBSTACLE_KINDS = ("cylinder", "box")
MAX_TRIES = 2000
CANDIDATE_BATCH = 32
CLUTTERED_COUNT = 14
CLUTTERED_SIZE_MAX = 0.45
"""The largest size of a ``cluttered`` obstacle for the omni robot (m); scaled by the robot's layout scale."""
CORRIDOR_HALF_WIDTH = 0.8
CORRIDOR_HALF_THICKNESS = 0.1
"""Half the width of the ``corridor`` and half the thickness of its walls for the omni robot (m); scaled by the
robot's layout scale."""


@dataclass(frozen=True)
class Obstacle:
    """One vertical obstacle.

    Attributes
    ----------
    kind : ``"cylinder"`` or ``"box"``.
    x, y : centre in the world frame (m).
    half_extents : ``(hx, hy)`` half side lengths of a box in its own frame (m); ``(r, r)`` for a cylinder of
        radius ``r``.
    yaw : rotation of a box about the vertical axis (rad); 0 for a cylinder.
    """

    kind: str
    x: float
    y: float
    half_extents: tuple[float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in OBSTACLE_KINDS:
            raise FuzzyQError(f"obstacle kind must be one of {OBSTACLE_KINDS}, got {self.kind!r}")
        if min(self.half_extents) <= 0.0 or not all(map(math.isfinite, (self.x, self.y, self.yaw, *self.half_extents))):
            raise FuzzyQError(f"obstacle needs a finite centre and positive sizes, got {self}")
        if self.kind == "cylinder" and self.half_extents[0] != self.half_extents[1]:
            raise FuzzyQError(f"a cylinder has half_extents (r, r), got {self.half_extents}")

    @property
    def bounding_radius(self) -> float:
        """Radius of the smallest circle about the centre that contains the obstacle (m)."""
        return self.half_extents[0] if self.kind == "cylinder" else math.hypot(*self.half_extents)

    def distance(self, x: float, y: float) -> float:
        """Signed distance from the point ``(x, y)`` to the obstacle's surface (m; negative inside)."""
        dx, dy = x - self.x, y - self.y
        if self.kind == "cylinder":
            return math.hypot(dx, dy) - self.half_extents[0]
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        qx, qy = abs(c * dx + s * dy) - self.half_extents[0], abs(-s * dx + c * dy) - self.half_extents[1]
        return math.hypot(max(qx, 0.0), max(qy, 0.0)) + min(max(qx, qy), 0.0)


@dataclass(frozen=True)
class Layout:
    """An arena: its size, obstacles and, when fixed, the start pose and goal point.

    Attributes
    ----------
    arena_size : inner side length ``L`` of the square walled arena (m).
    obstacles : the obstacles.
    start : ``(x, y, yaw)`` of the robot at reset, or None to draw it from the episode seed.
    goal : ``(x, y)`` of the goal point, or None to draw it from the episode seed.
    name : the layout this episode was drawn as (one of ``fuzzy_q_ros.task.LAYOUTS`` but ``mixed``; ``random`` with
        its obstacle count as ``random:K``), or ``""`` for an explicit layout.
    """

    arena_size: float
    obstacles: tuple[Obstacle, ...] = ()
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float] | None = None
    name: str = ""

    def wall_distance(self, x: float, y: float) -> float:
        """Distance from ``(x, y)`` to the nearest wall's inner face (m; negative outside the arena)."""
        return self.arena_size / 2.0 - max(abs(x), abs(y))

    def free_distance(self, x: float, y: float) -> float:
        """Distance from ``(x, y)`` to the nearest obstacle surface or wall (m)."""
        return min([self.wall_distance(x, y), *(o.distance(x, y) for o in self.obstacles)])


def episode_layout(config: WorldConfig, rng: np.random.Generator, fixed: Layout | None = None) -> Layout:
    """The layout of one episode: obstacles (named or random) with a start and a goal, all drawn from ``rng``.

    ``fixed`` (an explicit layout) replaces ``config.layout``; its start and goal are kept when given. ``mixed``
    first draws the episode's layout from :data:`~fuzzy_q_ros.task.MIXED_LAYOUTS` and, for ``random``, its obstacle
    count from :data:`~fuzzy_q_ros.task.MIXED_OBSTACLES`, then draws that layout from the same ``rng``.
    Raises FuzzyQError when the configuration leaves no room to place everything.
    """
    if fixed is not None:
        start, goal = _start_goal(config, rng, fixed)
        return Layout(fixed.arena_size, fixed.obstacles, start, goal, fixed.name)
    name, count = config.layout, config.obstacle_count
    if name == "mixed":
        name = MIXED_LAYOUTS[int(rng.integers(len(MIXED_LAYOUTS)))]
        count = int(rng.integers(MIXED_OBSTACLES[0], MIXED_OBSTACLES[1] + 1)) if name == "random" else count
    if name in ("random", "cluttered"):
        start, goal = _start_goal(config, rng, Layout(config.arena_size))
        count, size_max = ((count, config.obstacle_size_max) if name == "random" else
                           (CLUTTERED_COUNT, scaled_length(CLUTTERED_SIZE_MAX, config.layout_scale)))
        obstacles = _random_obstacles(config, rng, count, size_max, (start, goal))
        return Layout(config.arena_size, obstacles, start, goal, f"random:{count}" if name == "random" else name)
    base = Layout(config.arena_size, named_obstacles(name, config.arena_size, config.layout_scale))
    start, goal = _start_goal(config, rng, base)
    return Layout(base.arena_size, base.obstacles, start, goal, name)


def named_obstacles(name: str, arena_size: float, scale: float) -> tuple[Obstacle, ...]:
    """The fixed obstacles of a named layout: ``empty`` (none) or ``corridor``.

    ``corridor``: two thin walls parallel to x, 5/8 of the arena long, ``2 CORRIDOR_HALF_WIDTH`` (1.6 m for the omni
    robot) apart, forming a corridor through the middle with open ends 3/16 of the arena wide at both sides; its width
    and wall thickness are scaled by the robot's layout ``scale`` (:attr:`WorldConfig.layout_scale`).
    """
    if name == "empty":
        return ()
    if name == "corridor":
        half_length = arena_size * 5.0 / 16.0
        half_thickness = scaled_length(CORRIDOR_HALF_THICKNESS, scale)
        half_width = scaled_length(CORRIDOR_HALF_WIDTH, scale)
        offset = half_width + half_thickness
        return tuple(Obstacle("box", 0.0, side * offset, (half_length, half_thickness)) for side in (-1.0, 1.0))
    raise FuzzyQError(f"layout must be one of {LAYOUTS}, got {name!r}")


def _start_goal(config: WorldConfig, rng: np.random.Generator, layout: Layout) -> tuple[tuple, tuple]:
    """A start pose and a goal point in free space, ``min_start_goal_distance`` apart; the layout's own are kept."""
    if layout.start is not None and layout.goal is not None:
        return layout.start, layout.goal
    margin = config.robot_radius + config.clearance
    half = config.arena_size / 2.0 - margin
    for _ in range(MAX_TRIES):
        sx, sy, gx, gy = (float(v) for v in rng.uniform(-half, half, size=4))
        yaw = float(rng.uniform(-math.pi, math.pi)) if config.random_start_yaw else 0.0
        start = layout.start or (sx, sy, yaw)
        goal = layout.goal or (gx, gy)
        if math.dist(start[:2], goal) < config.min_start_goal_distance:
            continue
        if layout.free_distance(*start[:2]) >= margin and layout.free_distance(*goal) >= margin:
            return start, goal
    raise FuzzyQError(
        f"could not place a start and a goal {config.min_start_goal_distance} m apart with clearance "
        f"{config.clearance} m in {MAX_TRIES} tries: lower min_start_goal_distance or clearance"
    )


def _random_obstacles(
    config: WorldConfig, rng: np.random.Generator, count: int, size_max: float, keep_free: tuple[tuple, tuple]
) -> tuple[Obstacle, ...]:
    """``count`` random cylinders and boxes keeping ``keep_free`` (start, goal) clear, with ``min_gap`` passages.

    Candidates are drawn in batches of ``CANDIDATE_BATCH`` (one numpy call per quantity) and accepted in order.
    """
    half = config.arena_size / 2.0
    margin = config.robot_radius + config.clearance
    size_min = min(config.obstacle_size_min, size_max)
    placed: list[Obstacle] = []
    circles: list[tuple[float, float, float]] = []
    if count == 0:
        return ()
    for _ in range(0, count * MAX_TRIES, CANDIDATE_BATCH):
        boxes = rng.random(CANDIDATE_BATCH) < config.box_fraction
        sizes = rng.uniform(size_min, size_max, size=(CANDIDATE_BATCH, 2))
        yaws = rng.uniform(-math.pi / 2.0, math.pi / 2.0, size=CANDIDATE_BATCH)
        centres = rng.uniform(-half, half, size=(CANDIDATE_BATCH, 2))
        for box, (hx, hy), yaw, (x, y) in zip(boxes.tolist(), sizes.tolist(), yaws.tolist(), centres.tolist(),
                                              strict=True):
            r = math.hypot(hx, hy) if box else hx
            if half - max(abs(x), abs(y)) - r < config.min_gap or any(
                math.hypot(x - ox, y - oy) - r - orad < config.min_gap for ox, oy, orad in circles
            ):
                continue
            candidate = Obstacle("box", x, y, (hx, hy), yaw) if box else Obstacle("cylinder", x, y, (hx, hx))
            if all(candidate.distance(p[0], p[1]) >= margin for p in keep_free):
                placed.append(candidate)
                circles.append((x, y, r))
                if len(placed) == count:
                    return tuple(placed)
    raise FuzzyQError(
        f"could not place {count} obstacles with min_gap {config.min_gap} m in a {config.arena_size} m arena: "
        "lower obstacle_count, obstacle_size_max or min_gap"
    )

"""The settings of the navigation world (:class:`WorldConfig`), validated on construction.

Apart from :mod:`sim_node.world` so that the layouts, the gym environment and the learner's state design can read
the settings without the simulator; every field is also a ``sim_node`` ROS parameter of the same name and type.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError, check_choice, check_number
from fuzzy_q_ros.geometry import TWO_PI
from fuzzy_q_ros.task import (
    CONTROL_PERIOD,
    GOAL_RADIUS,
    LAYOUTS,
    MAX_SPEED,
    MAX_YAW_RATE,
    NUM_RAYS,
    OBSTACLE_COUNT,
    REWARD_LIMIT,
    ROBOT_RADIUS,
    ROBOTS,
)

COMMAND_LIMIT = 1000.0
"""Largest magnitude of a commanded velocity component the world takes (m/s for ``vx``, ``vy``; rad/s for ``wz``).
Within it a command is clamped to ``max_speed`` and ``max_yaw_rate``; beyond it (an absurd value such as 1e308,
whose speed overflows) it is refused. Far above any speed the robot can be configured to reach."""

_POSITIVE_FIELDS = ("arena_size", "robot_radius", "control_period", "max_speed", "goal_radius", "ray_range",
                    "obstacle_size_min", "sweep_spacing", "step_limit", "num_rays")
_NON_NEGATIVE_FIELDS = ("obstacle_count", "clearance", "min_start_goal_distance", "max_yaw_rate", "ray_noise_std",
                        "ray_range_min")
_BOUNDS: dict[str, dict[str, float | bool]] = {
    **{name: {"low": 0, "low_open": True} for name in _POSITIVE_FIELDS},
    **{name: {"low": 0} for name in _NON_NEGATIVE_FIELDS},
    "box_fraction": {"low": 0, "high": 1},
}
"""The admissible interval of each numeric :class:`WorldConfig` field that has one (keywords of ``check_number``);
the bounds between fields are checked in ``WorldConfig.__post_init__``."""


@dataclass(frozen=True)
class WorldConfig:
    """Every setting of the world; validated on construction (FuzzyQError naming the field).

    Attributes
    ----------
    arena_size : inner side length of the square walled arena (m).
    layout : ``random`` (``obstacle_count`` obstacles redrawn every episode), ``cluttered`` (14 smaller random
        obstacles, 0.3-0.45 m for the omni robot, redrawn every episode), ``corridor`` (two fixed walls forming a
        corridor 1.6 m wide for the omni robot), ``empty`` or ``mixed`` (each episode one of ``random`` with 4-10
        obstacles, ``cluttered``, ``corridor``, drawn from the episode seed); the named layouts' lengths follow the
        robot (:attr:`layout_scale`). Start and goal are drawn from the episode seed in every layout.
    obstacle_count : number of obstacles in the ``random`` layout.
    obstacle_size_min, obstacle_size_max : range of a cylinder's radius and of a box's half side lengths (m).
    box_fraction : probability that a random obstacle is a box rather than a cylinder.
    min_gap : least distance between the bounding circles of two obstacles and between an obstacle's bounding
        circle and a wall (m); larger than the robot's diameter, so every layout leaves the start and goal connected.
    clearance : least free distance between the robot's disc at the start or at the goal and any obstacle or wall (m).
    min_start_goal_distance : least distance between the start and the goal (m).
    random_start_yaw : draw the start heading uniformly in [-pi, pi) (else 0).
    robot : ``omni`` (the paper's robot: the commanded ``(vx, vy)`` is its velocity) or ``diff_drive`` (unicycle:
        it moves along its heading at ``vx`` clamped to ``±max_speed`` and turns at ``wz``; a ``vy`` is ignored and
        counted as clamped). :data:`ROBOT_PRESETS` holds the settings of each robot and its scaled layout.
    robot_radius : radius of the robot's cylinder (m).
    control_period : duration of one step (s).
    max_speed : largest planar speed (m/s); faster commands are scaled down to it, keeping their direction.
    max_yaw_rate : largest yaw rate magnitude (rad/s); larger ones are clipped.
    goal_radius : the goal is reached within this distance of the goal point (m).
    step_limit : steps after which the episode is truncated (outcome ``timeout``).
    num_rays : number ``K`` of direction–distance rays.
    ray_range : largest distance a ray measures (m).
    ray_range_min : smallest distance a ray measures (m, < ``ray_range``); a nearer return reads ``ray_range_min``
        in the observation and ``-inf`` on ``/scan`` (REP 117: too close to measure).
    ray_noise_std : standard deviation of the Gaussian noise added to the ray returns (m); 0 for none.
    reward_goal : reward of the step that reaches the goal.
    reward_collision : reward of the step that collides.
    progress_weight : weight of the progress towards the goal (m) in the shaping reward of the other steps.
    step_cost : constant subtracted from the shaping reward of every other step.
    sweep_spacing : largest distance between two collision tests along a step's path (m).
    seed : seed of the sequence of episode seeds used when ``reset()`` is called without one.
    """

    arena_size: float = 8.0
    layout: str = LAYOUTS[0]
    obstacle_count: int = OBSTACLE_COUNT
    obstacle_size_min: float = 0.3
    obstacle_size_max: float = 0.7
    box_fraction: float = 0.5
    min_gap: float = 0.5
    clearance: float = 0.3
    min_start_goal_distance: float = 3.0
    random_start_yaw: bool = True
    robot: str = ROBOTS[0]
    robot_radius: float = ROBOT_RADIUS
    control_period: float = CONTROL_PERIOD
    max_speed: float = MAX_SPEED
    max_yaw_rate: float = MAX_YAW_RATE
    goal_radius: float = GOAL_RADIUS
    step_limit: int = 200
    num_rays: int = NUM_RAYS
    ray_range: float = 4.0
    ray_range_min: float = 0.0
    ray_noise_std: float = 0.0
    reward_goal: float = 1.0
    reward_collision: float = -1.0
    progress_weight: float = 0.1
    step_cost: float = 0.002
    sweep_spacing: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if field.type == "bool":
                if not isinstance(value, bool):
                    raise FuzzyQError(f"{field.name} must be a bool, got {value!r}")
            elif field.name == "layout":
                check_choice(field.name, value, LAYOUTS)
            elif field.name == "robot":
                check_choice(field.name, value, ROBOTS)
            else:
                check_number(field.name, value, integer=field.type == "int", **_BOUNDS.get(field.name, {}))
        if self.obstacle_size_max < self.obstacle_size_min:
            raise FuzzyQError(
                f"obstacle_size_max ({self.obstacle_size_max}) must be >= obstacle_size_min ({self.obstacle_size_min})"
            )
        if self.min_gap <= 2.0 * self.robot_radius:
            raise FuzzyQError(
                f"min_gap ({self.min_gap}) must exceed the robot's diameter ({2.0 * self.robot_radius}) "
                "so that obstacles never wall off the start or the goal"
            )
        if self.ray_range_min >= self.ray_range:
            raise FuzzyQError(f"ray_range_min ({self.ray_range_min}) must be < ray_range ({self.ray_range})")
        if self.sweep_spacing > self.robot_radius:
            raise FuzzyQError(f"sweep_spacing ({self.sweep_spacing}) must be <= robot_radius ({self.robot_radius})")
        shaping = abs(self.progress_weight) * self.max_speed * self.control_period + abs(self.step_cost)
        largest = max(abs(self.reward_goal), abs(self.reward_collision), shaping)
        if largest > REWARD_LIMIT:
            raise FuzzyQError(
                f"the rewards (reward_goal {self.reward_goal}, reward_collision {self.reward_collision}, shaping up to "
                f"{shaping:.6g}) must stay within +-{REWARD_LIMIT}, the bound of /fuzzy_q/step"
            )
        reachable = self.arena_size - 2.0 * (self.robot_radius + self.clearance)
        if reachable <= 0 or self.min_start_goal_distance > reachable * math.sqrt(2.0):
            raise FuzzyQError(
                f"min_start_goal_distance ({self.min_start_goal_distance}) does not fit in an arena of "
                f"{self.arena_size} m with robot_radius + clearance = {self.robot_radius + self.clearance} m"
            )

    @property
    def ray_angles(self) -> np.ndarray:
        """Robot-frame ray angles ``-pi + 2 pi i / K``, shape (K,)."""
        return -math.pi + TWO_PI * np.arange(self.num_rays) / self.num_rays

    @property
    def arena_diagonal(self) -> float:
        """Length of the arena's diagonal (m): the largest goal distance."""
        return self.arena_size * math.sqrt(2.0)

    @property
    def layout_scale(self) -> float:
        """The robot's radius over the omni robot's (:data:`~fuzzy_q_ros.task.ROBOT_RADIUS`): the factor every length
        of a layout given for the omni robot is scaled by (:func:`scaled_length`), 1 for the omni robot."""
        return self.robot_radius / ROBOT_RADIUS


LAYOUT_LENGTHS = ("arena_size", "obstacle_size_min", "obstacle_size_max", "min_gap", "clearance",
                  "min_start_goal_distance", "goal_radius")
"""The :class:`WorldConfig` fields that are lengths of the layout: a robot's preset scales them from the omni robot's
defaults (:func:`scaled_layout`), as :mod:`sim_node.layouts` scales the lengths of the named layouts."""


def scaled_length(length: float, scale: float) -> float:
    """``length`` (m, as given for the omni robot) times ``scale``, rounded to two significant figures: the one rule
    by which a layout's lengths follow the robot (:attr:`WorldConfig.layout_scale`)."""
    return float(f"{length * scale:.2g}")


def scaled_layout(scale: float) -> dict[str, float]:
    """The :data:`LAYOUT_LENGTHS` of the default (omni) world, each scaled by ``scale`` (:func:`scaled_length`)."""
    defaults = WorldConfig()
    return {name: scaled_length(getattr(defaults, name), scale) for name in LAYOUT_LENGTHS}


DIFF_DRIVE_RADIUS = 0.105
"""The differential-drive robot's radius (m), TurtleBot3 Burger's."""

ROBOT_PRESETS: dict[str, dict[str, object]] = {
    "omni": {},
    "diff_drive": {
        "robot": "diff_drive", "robot_radius": DIFF_DRIVE_RADIUS, "max_speed": 0.22, "max_yaw_rate": 2.84,
        "num_rays": 360, "ray_range": 3.5, "ray_range_min": 0.12, **scaled_layout(DIFF_DRIVE_RADIUS / ROBOT_RADIUS),
        "sweep_spacing": 0.05, "control_period": 0.5, "step_limit": 240,
    },
}
"""The :class:`WorldConfig` fields of each robot that differ from the defaults (the defaults are the omni robot's).

``diff_drive`` is TurtleBot3-Burger-like (radius 0.105 m, 0.22 m/s, 2.84 rad/s, a 360-beam 0.12-3.5 m lidar) in the
default layout scaled to it: every length of the layout (:data:`LAYOUT_LENGTHS`: arena, obstacle sizes, gaps,
clearance, start-goal distance, goal radius) times its radius ratio 0.105 / 0.2 = 0.525, rounded to two significant
figures (:func:`scaled_layout`: a 4.2 m arena, obstacles of 0.16-0.37 m, gaps of 0.26 m, ...), so that the arena is
the same 40 robot radii across with the same obstacles in robot radii; the named layouts (``cluttered``,
``corridor``) scale their lengths by the same ratio (:attr:`WorldConfig.layout_scale`), so every layout exists for
every robot; a control period of 0.5 s, so that a step at full speed covers 0.11 m = 1.05 radii (the omni robot:
0.25 m = 1.25 radii), and a step limit of 240 steps, so that an episode allows the same path length in radii as the
omni robot's 200 steps (docs/decisions/0018-diff-drive-design.md)."""


def robot_world(robot: str = "omni", **overrides: object) -> WorldConfig:
    """The :class:`WorldConfig` of ``robot`` (its :data:`ROBOT_PRESETS` entry) with ``overrides`` on top."""
    check_choice("robot", robot, ROBOTS)
    return WorldConfig(**{**ROBOT_PRESETS[robot], **overrides})

"""The driving contract without ROS: a trained policy on what any ROS 2 robot offers (docs/deploy.md).

A robot gives a laser scan of any beam count, angular range and direction, its odometry pose and a goal pose in
the odometry frame; it takes a velocity command. :class:`DrivingPolicy` turns them into the state of
:class:`~fuzzy_q_ros.navigation.state.StateDesign` that the lockstep learner builds from the simulator's topics, acts
greedily on a checkpoint and maps the chosen heading to the robot's command, within its limits. The node
``policy_node`` is a thin adapter over it.

* **Beams by angle.** Beam i points at ``angle_min + i·angle_increment + scan_yaw`` in the robot frame (a negative
  increment is a clockwise scan; ``scan_yaw`` is the yaw of the scan frame in ``base_link``). The beams come read
  by the REP 117 rule every decoder shares (``msg_tools.beams``): ``+inf`` (nothing within ``range_max``) counts as
  ``range_max``; ``-inf`` (too close to measure) counts as ``range_min``; a beam that is not a measurement (``NaN``,
  a finite value outside ``[range_min, range_max]``) is left out.
* **Sectors.** Each goal-aligned sector takes the smallest range of the beams within its angles, by the rule of
  the learner's :func:`~fuzzy_q_ros.navigation.state.sector_clearances`. A sector that no measured beam
  covers (a partial field of view, or a scan whose every beam is NaN there) takes ``unseen_clearance`` (default 0 m:
  the policy treats space it cannot see as blocked and does not head into it).
* **Goal.** Bearing and distance of the goal position in the robot frame, from the odometry pose
  ``(x, y, yaw)`` and the goal ``(x, y)`` in the same frame.
* **State design.** The sets of the sectors, the goal distance, the memory and the actions are the checkpoint's
  (``state_design: checkpoint``, the default: a checkpoint of ``fuzzy_q train --robot diff_drive`` needs no design
  parameter), or the design parameters' (``parameters``, checked against the checkpoint). The robot's own
  quantities (radius, speed and yaw-rate limits, control period) are always the parameters'.
* **Memory.** The previous commanded heading, as in the learner (diff_drive: the part of it still to turn to); a new
  goal starts a new episode (memory 0; diff_drive: the robot's own heading). With the episode's memory (``progress``,
  ``side``: the ``memory`` design) the progress deficit and the follow side come from the goal distance of
  ``/odom`` and ``/goal_pose`` and the commands, by the learner's own
  :class:`~fuzzy_q_ros.navigation.state.EpisodeMemory`; a new goal forgets them.
* **Commands.** The mapping the checkpoint was trained with (``drive``, the robot the checkpoint names, see
  :func:`~fuzzy_q_ros.navigation.state.StateBuilder.command`): ``omni`` (the paper's robot):
  ``max_linear_speed · (cos θ, sin θ)`` in ``base_link``, θ the chosen heading in the robot frame. ``diff_drive``
  (a robot that cannot move sideways): :func:`~fuzzy_q_ros.navigation.state.turn_then_drive`,
  ``ω = clip(θ / control_period, ±max_angular_speed)`` and ``v = max_linear_speed · max(cos θ, 0)``; its memory
  dimension is the heading it still turns to, relative to the goal. Both are clamped to ``max_linear_speed``
  (keeping the direction) and ``max_angular_speed``.
* **Safety** (:meth:`DrivingPolicy.status`): the command is zero when no goal is set (``idle``), when the goal is
  within ``goal_tolerance`` (``reached``, until a new goal arrives) and when the last scan or odometry is older than
  ``input_timeout`` or has never come (``stale_input``); otherwise the policy drives (``active``). A scan with no
  usable beam (:func:`has_usable_beam`: every beam NaN or outside its limits, a blind sensor) is no scan: it
  replaces the last one, so the goal is ``stale_input`` until a scan with a measurement comes (every sector would
  read as blocked, and still the policy would pick a heading and drive at full speed, blind).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose
from fuzzy_q_ros.navigation.checkpoints import load_learner
from fuzzy_q_ros.navigation.defaults import POLICIES
from fuzzy_q_ros.navigation.state import PARTITION_FIELDS, TWO_PI, StateBuilder, StateDesign, wrap
from fuzzy_q_ros.navigation.trained_task import design_of, require_robot
from fuzzy_q_ros.task import CONTROL_PERIOD, GOAL_RADIUS, MAX_SPEED, MAX_YAW_RATE, ROBOTS

DRIVES = ROBOTS
"""Command mappings: the omnidirectional robot of the paper (vx, vy), or a differential-drive robot (v, ω)."""
FROM_SETTINGS = {"max_speed": "max_linear_speed", "robot": "drive", "max_yaw_rate": "max_angular_speed",
                 "control_period": "control_period"}
"""The :class:`StateDesign` fields the policy node takes from its :class:`DriveSettings` (design field -> setting)."""
TRIGGERS = ("timer", "scan")
"""When the policy decides: every ``control_period`` on the node clock, or on every received scan."""
STATE_DESIGNS = ("checkpoint", "parameters")
"""Where the learned policy's partitions (:data:`~fuzzy_q_ros.navigation.state.PARTITION_FIELDS`) come from: the
checkpoint's own (a parameter set away from its default must agree with them), or the parameters (which must
match the checkpoint)."""
GOAL_STATUSES = ("idle", "active", "reached", "stale_input")
"""What the policy is doing: no goal, driving to it, at it, or stopped because an input is missing or old."""
_EDGE = 1e-9
"""Angle tolerance of a sector edge (rad), that of :func:`~fuzzy_q_ros.navigation.state.sector_clearances`."""


@dataclass(frozen=True)
class DriveSettings:
    """The policy node's own parameters (its state design is :class:`StateDesign`); validated on construction."""

    policy: str = "learned"
    """``learned`` (greedy on ``checkpoint``) or ``straight`` (head for the goal: checks a robot's plumbing)."""
    checkpoint: str = ""
    """The trained checkpoint (full or reduced); required by the learned policy."""
    drive: str = "omni"
    """The robot the checkpoint was trained for (it must name it): ``omni`` ((vx, vy) in base_link) or
    ``diff_drive`` ((v, ω), turn-then-drive)."""
    state_design: str = "checkpoint"
    """:data:`STATE_DESIGNS`: ``checkpoint`` takes the sets of the state and the actions from the checkpoint;
    ``parameters`` takes them from the design parameters. The straight policy uses the parameters."""
    stamped: bool = False
    """Publish ``/cmd_vel`` as ``geometry_msgs/TwistStamped`` (diff_drive_controller on Jazzy) instead of Twist."""
    trigger: str = "timer"
    """``timer``: decide every ``control_period`` from the newest inputs; ``scan``: decide on every received scan
    (the sensor sets the rate; the timer still enforces the safety rules)."""
    control_period: float = CONTROL_PERIOD
    """Period of the decision timer on the node clock (s; sim time under ``use_sim_time``), > 0."""
    input_timeout: float = 0.5
    """A scan or odometry older than this (s, node clock) stops the robot, > 0."""
    goal_tolerance: float = GOAL_RADIUS
    """The goal is reached within this distance (m), >= 0."""
    max_linear_speed: float = MAX_SPEED
    """The robot's largest linear speed (m/s), > 0: the speed of every action, and the clamp."""
    max_angular_speed: float = MAX_YAW_RATE
    """The robot's largest yaw rate (rad/s), > 0."""
    unseen_clearance: float = 0.0
    """Clearance (m) of a sector that no measured beam covers, >= 0."""
    scan_yaw: float = 0.0
    """Yaw of the scan frame in ``base_link`` (rad), finite."""
    odom_frame: str = "odom"
    """The odometry frame: ``/odom`` and ``/goal_pose`` must carry it as ``header.frame_id``."""
    robot_frame: str = "base_link"
    """``header.frame_id`` of a TwistStamped command."""
    latency_window: int = 1000
    """Decisions of the decision-latency percentiles on ``/diagnostics``, >= 1."""

    def __post_init__(self) -> None:
        for name, choices in (("policy", POLICIES), ("drive", DRIVES), ("trigger", TRIGGERS),
                              ("state_design", STATE_DESIGNS)):
            if getattr(self, name) not in choices:
                raise FuzzyQError(f"{name} must be one of {choices}, got {getattr(self, name)!r}")
        if self.policy == "learned" and not self.checkpoint:
            raise FuzzyQError("checkpoint must name a trained checkpoint (or set policy: straight)")
        for name in ("control_period", "input_timeout", "max_linear_speed", "max_angular_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise FuzzyQError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("goal_tolerance", "unseen_clearance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise FuzzyQError(f"{name} must be a finite number >= 0, got {value!r}")
        if not math.isfinite(self.scan_yaw):
            raise FuzzyQError(f"scan_yaw must be finite, got {self.scan_yaw!r}")
        if not self.odom_frame:
            raise FuzzyQError("odom_frame must not be empty")
        if self.latency_window < 1:
            raise FuzzyQError(f"latency_window must be >= 1, got {self.latency_window}")


def policy_node_parameters() -> dict[str, Any]:
    """Every parameter of the policy node with its default, as declared (tuples as lists): the
    :class:`DriveSettings`, then the :class:`StateDesign` fields but those of :data:`FROM_SETTINGS` (the actions
    run at ``max_linear_speed`` and ``max_angular_speed``, for the ``drive`` robot, over ``control_period``)."""
    values = {field.name: field.default for field in dataclasses.fields(DriveSettings)}
    values.update((name, value) for name, value in dataclasses.asdict(StateDesign()).items()
                  if name not in FROM_SETTINGS)
    return {name: list(value) if isinstance(value, tuple) else value for name, value in values.items()}


def split_parameters(values: dict[str, Any]) -> tuple[DriveSettings, StateDesign]:
    """The settings and the state design of the node's parameter values (:func:`policy_node_parameters` names)."""
    drive = {field.name: values[field.name] for field in dataclasses.fields(DriveSettings)}
    design = {field.name: values[field.name] for field in dataclasses.fields(StateDesign)
              if field.name not in FROM_SETTINGS}
    settings = DriveSettings(**drive)
    return settings, StateDesign(**design, **{name: getattr(settings, setting)
                                              for name, setting in FROM_SETTINGS.items()})


class RangeScan(NamedTuple):
    """A decoded laser scan: ``ranges`` (K,) finite m, ``measured`` (K,) bool (False where the beam is not a
    measurement, to be left out), beam i at ``angle_min + i·angle_increment`` rad in the scan frame."""

    ranges: np.ndarray
    measured: np.ndarray
    angle_min: float
    angle_increment: float


class Beams(NamedTuple):
    """The measured beams of a scan: ``ranges`` (M,) finite m in ``[range_min, range_max]`` at robot-frame
    ``angles`` (M,) rad, M <= K (beams that are not measurements left out)."""

    ranges: np.ndarray
    angles: np.ndarray


class GoalGeometry(NamedTuple):
    """The goal seen from the robot: ``bearing`` rad in [-π, π) in the robot frame, ``distance`` m."""

    bearing: float
    distance: float


class Decision(NamedTuple):
    """One decision: the state (N,), the action index, the chosen heading θ (rad, robot frame) and the command
    ``(vx, vy, wz)`` (m/s, m/s, rad/s in base_link) after the robot's limits."""

    state: np.ndarray
    action: int
    heading: float
    command: tuple[float, float, float]


def has_usable_beam(measured: np.ndarray) -> bool:
    """Whether a scan whose beams are measurements where ``measured`` (K,) is True has any: a scan with none is no
    scan (module docstring, Safety)."""
    return bool(np.any(measured))


def measured_beams(scan: RangeScan, scan_yaw: float = 0.0) -> Beams:
    """The measured beams of ``scan`` at robot-frame angles (module docstring); non-finite angle fields ->
    FuzzyQError."""
    if not (math.isfinite(scan.angle_min) and math.isfinite(scan.angle_increment)):
        raise FuzzyQError(f"scan angles must be finite, got {scan.angle_min}, {scan.angle_increment}")
    ranges = np.asarray(scan.ranges, dtype=np.float64)
    angles = scan.angle_min + scan_yaw + scan.angle_increment * np.arange(ranges.size)
    keep = np.asarray(scan.measured, dtype=bool)
    return Beams(ranges[keep], angles[keep])


def goal_geometry(pose: PlanarPose, goal_x: float, goal_y: float) -> GoalGeometry:
    """The goal ``(goal_x, goal_y)`` (odometry frame, m) seen from the robot at ``pose``."""
    dx, dy = goal_x - pose.x, goal_y - pose.y
    return GoalGeometry(float(wrap(math.atan2(dy, dx) - pose.yaw)), math.hypot(dx, dy))


def sector_state(beams: Beams, goal_bearing: float, sectors: int, robot_radius: float,
                 unseen_clearance: float) -> np.ndarray:
    """The S goal-aligned sector clearances (m), shape (S,), of the measured ``beams`` (M,).

    The rule of the learner's :func:`~fuzzy_q_ros.navigation.state.sector_clearances` (sector j centred at
    ``goal_bearing + 2πj/S``, half width π/S, edges within 1e-9 rad included; the smallest range minus
    ``robot_radius``, floored at 0), computed as one (S, M) table so that scans of hundreds of beams cost tens of
    µs; a sector that holds no beam takes ``unseen_clearance``.
    """
    if beams.ranges.size == 0:
        return np.full(sectors, float(unseen_clearance))
    centres = goal_bearing + TWO_PI * np.arange(sectors) / sectors
    inside = np.abs(wrap(beams.angles[None, :] - centres[:, None])) <= math.pi / sectors + _EDGE
    smallest = np.where(inside, beams.ranges[None, :], np.inf).min(axis=1)
    clearances = np.maximum(smallest - robot_radius, 0.0)
    clearances[~inside.any(axis=1)] = unseen_clearance
    return clearances


def checkpoint_partitions(design: StateDesign, value_function: object) -> StateDesign:
    """``design`` with the :data:`~fuzzy_q_ros.navigation.state.PARTITION_FIELDS` the ``value_function``'s
    partitions describe (``state_design: checkpoint``); FuzzyQError when one of them is set in ``design`` away from
    its default and differs from the value function's (a parameter given by hand that the checkpoint contradicts)."""
    found = design_of(value_function)
    default = StateDesign()
    for name in PARTITION_FIELDS:
        given, theirs = getattr(design, name), getattr(found, name)
        if not _same(given, getattr(default, name)) and not _same(given, theirs):
            raise FuzzyQError(f"parameter {name} is {list(given) if isinstance(given, tuple) else given} but the "
                              f"checkpoint's design has {list(theirs) if isinstance(theirs, tuple) else theirs}: "
                              "leave it at its default (state_design: checkpoint) or give the checkpoint's")
    return dataclasses.replace(design, **{name: getattr(found, name) for name in PARTITION_FIELDS})


def _same(a: object, b: object) -> bool:
    """Equal design values (tuples of centres to 1e-9)."""
    if isinstance(a, tuple) and isinstance(b, tuple) and len(a) == len(b):
        return bool(np.allclose(a, b, rtol=0.0, atol=1e-9))
    return a == b


def clamp_command(command: tuple[float, float, float], settings: DriveSettings) -> tuple[float, float, float]:
    """``command`` with its planar speed scaled down to ``max_linear_speed`` (direction kept) and its yaw rate
    clipped to ``max_angular_speed``."""
    vx, vy, wz = command
    speed = math.hypot(vx, vy)
    if speed > settings.max_linear_speed:
        vx, vy = vx * settings.max_linear_speed / speed, vy * settings.max_linear_speed / speed
    return vx, vy, max(-settings.max_angular_speed, min(settings.max_angular_speed, wz))


class DrivingPolicy:
    """The greedy policy of a checkpoint on a robot's scan, odometry and goal (module docstring).

    Parameters
    ----------
    settings : DriveSettings
    design : StateDesign
        Its robot must be the checkpoint's and ``settings.drive``, its ``max_speed`` is
        ``settings.max_linear_speed``; its partitions are replaced by the checkpoint's (``state_design:
        checkpoint``, :func:`checkpoint_partitions`) or must match them (``parameters``).
    learner : FuzzyQLearner, optional
        The learner to act with; by default the one in ``settings.checkpoint`` (``None`` for the straight policy).
    """

    def __init__(self, settings: DriveSettings, design: StateDesign, learner: FuzzyQLearner | None = None) -> None:
        if design.robot != settings.drive:
            raise FuzzyQError(f"drive is {settings.drive!r} but the state design's robot is {design.robot!r}")
        if settings.policy == "learned":
            if learner is None:
                learner = load_learner(settings.checkpoint)
                require_robot(settings.checkpoint, settings.drive)
            if settings.state_design == "checkpoint":
                design = checkpoint_partitions(design, learner.value_function)
            if not design.matches(learner.value_function):
                raise FuzzyQError(f"checkpoint {settings.checkpoint}: its partitions do not match the state design "
                                  f"parameters ({', '.join(PARTITION_FIELDS)})")
        else:
            learner = None
        self.settings, self.design, self.learner = settings, design, learner
        self.builder = StateBuilder(design)
        self.goal: tuple[float, float] | None = None
        self.reached = False

    def set_goal(self, x: float, y: float) -> None:
        """A new goal in the odometry frame (m): a new episode (memory 0), not yet reached."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise FuzzyQError(f"goal position must be finite, got ({x}, {y})")
        self.goal = (float(x), float(y))
        self.reached = False
        self.builder.reset()

    def status(self, now: float, scan_time: float | None, odom_time: float | None, pose: PlanarPose | None) -> str:
        """The goal status at time ``now`` (s) with the receipt times (s, same clock) of the last scan and odometry
        and the last pose (:data:`GOAL_STATUSES`, module docstring); marks the goal reached once within
        ``goal_tolerance``."""
        if self.goal is None:
            return "idle"
        timeout = self.settings.input_timeout
        if scan_time is None or odom_time is None or pose is None or now - scan_time > timeout \
                or now - odom_time > timeout:
            return "stale_input"
        if not self.reached and goal_geometry(pose, *self.goal).distance <= self.settings.goal_tolerance:
            self.reached = True
        return "reached" if self.reached else "active"

    def decide(self, scan: RangeScan, pose: PlanarPose) -> Decision:
        """The greedy decision on one scan at one pose towards the current goal (a goal must be set)."""
        if self.goal is None:
            raise FuzzyQError("no goal to decide for")
        d = self.design
        goal = goal_geometry(pose, *self.goal)
        clearances = sector_state(measured_beams(scan, self.settings.scan_yaw), goal.bearing, d.sectors,
                                  d.robot_radius, self.settings.unseen_clearance)
        state = self.builder.state_of(clearances, goal.bearing, goal.distance)
        action = d.actions // 2 if self.learner is None else self.learner.greedy_action(state)
        heading = goal.bearing + float(d.action_angles[action])
        command = self.builder.command(action, goal.bearing)
        return Decision(state, action, heading, clamp_command(command, self.settings))

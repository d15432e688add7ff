"""The state and action design of the navigation task (paper §3.3): goal-aligned clearances, goal distance, memory.

State s (N = sectors + 1, + 1 with memory, + 1 with progress, + 1 with side), all in the robot frame:

* ``s_0 … s_{S-1}``: the **clearance of S goal-aligned sectors**. Sector j is centred at the goal bearing
  φ + j·2π/S and spans ± π/S; its value is the smallest range among the rays inside it, minus the robot radius
  (metres of free space before contact; a ray with no return counts as ``range_max``). Rotating the sectors with the
  goal removes the goal bearing from the state: the rule base learns one goal-relative policy for every direction.
  Ruspini centres ``clearance_centres`` (default [0, 0.4, 1.5] m: "touching", "within two steps", "free").
* ``s_S``: the **goal distance** (m), centres ``distance_centres`` (default [0, 0.3, 1.0, 3.0]; the first two
  bracket the 0.3 m goal radius, farther goals clamp to 3 m).
* ``s_{S+1}`` (``memory``): the **previous motion heading relative to the current goal bearing**, wrapped into
  [-π, π), centres ``memory_centres`` (default [-π, -π/2, 0, π/2, π]); 0 ("I was heading for the goal") at the
  first step of an episode. It lets the policy keep going round an obstacle on the side it chose, which breaks the
  left-right oscillation a memoryless goal-relative policy falls into in front of an obstacle.
* then (``progress``) the **progress deficit** δ = d − d_best (m): the goal distance now minus the smallest goal
  distance of the episode so far, this state's included (so δ >= 0, and 0 while the robot keeps reaching new best
  distances), centres ``progress_centres``;
* then (``side``) the **follow side** σ ∈ {−1, 0, +1}: 0 while δ = 0; in a run of states with δ > 0, the side of
  the goal bearing (+1 left, −1 right) the last command headed to at the run's first state whose last command
  headed to a side (not straight to or away from the goal), held until δ is 0 again; centres ``side_centres``.

  δ and σ are the variables of the leave condition of the Bug family of planners (a robot follows an obstacle's
  boundary on the side it chose until it is nearer the goal than where it started losing ground): they tell a
  policy that has gone round a wall which way it went and how much it gave up, which the instantaneous state does
  not, so it can keep going instead of turning back to the goal and looping. Both come from the goal distance and
  the commands alone, so the policy node builds them from ``/odom`` and ``/goal_pose`` exactly as the learner does
  (docs/decisions/0025-memory-inputs.md).

Action u of U: a **heading relative to the goal bearing**, the core ``action_centres[u]`` = -π + 2π·u/U (u = U/2 is
"straight to the goal"). It maps to the robot-frame velocity ``max_speed·(cos θ, sin θ)`` with θ = φ + angle,
yaw rate 0: the omnidirectional robot translates, its heading never changes.

The ``diff_drive`` robot (``robot``; a unicycle, it cannot move sideways) maps the same heading θ by
:func:`turn_then_drive`: it turns onto θ within the step as far as its yaw rate allows and drives forward only as
far as it faces θ. Its memory dimension is the heading it is still turning to, relative to the goal bearing: the
last commanded θ minus the turn the command made (``ω·control_period``), in the robot frame after the step, so 0
once the robot faces θ; at an episode's first step its own heading. It says both where the robot faces and which
way it is turning, which breaks the left-right turning on the spot that the robot's heading alone leaves
(docs/decisions/0018-diff-drive-design.md).

The reasons for these defaults (the memory dimension, four distance sets, U = 16, the clearance centres) are in
docs/decisions/. The default rule base has 3^8·4·5 = 131,220 state rules × 16 actions ≈ 2.1 M consequents, of
which at most 2^10 = 1024 rules fire per step (2^k for the k sector clearances between two cores).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import TWO_PI
from fuzzy_q_ros.task import CONTROL_PERIOD, MAX_SPEED, MAX_YAW_RATE, ROBOT_RADIUS, ROBOTS


def wrap(angle: ArrayLike) -> np.ndarray | float:
    """Angles wrapped into [-π, π) (array or float)."""
    return (np.asarray(angle) + math.pi) % TWO_PI - math.pi


def _centres(name: str, values: tuple[float, ...]) -> None:
    try:
        RuspiniPartition(values)
    except FuzzyQError as error:
        raise FuzzyQError(f"StateDesign.{name}: {error}") from None


@dataclass(frozen=True)
class StateDesign:
    """The configurable state and action design (module docstring); validated on construction."""

    sectors: int = 8
    """S, the number of goal-aligned clearance sectors (>= 1)."""
    clearance_centres: tuple[float, ...] = (0.0, 0.4, 1.5)
    """Ruspini centres of each sector clearance (m)."""
    distance_centres: tuple[float, ...] = (0.0, 0.3, 1.0, 3.0)
    """Ruspini centres of the goal distance (m)."""
    memory: bool = True
    """Include the previous motion heading relative to the goal bearing as the last state dimension."""
    memory_centres: tuple[float, ...] = (-math.pi, -math.pi / 2.0, 0.0, math.pi / 2.0, math.pi)
    """Ruspini centres of the memory dimension (rad)."""
    progress: bool = False
    """Include the progress deficit δ = d − d_best of the episode as a state dimension (after the memory)."""
    progress_centres: tuple[float, ...] = (0.0, 0.5, 2.0)
    """Ruspini centres of the progress deficit (m)."""
    side: bool = False
    """Include the follow side σ (module docstring) as the last state dimension."""
    side_centres: tuple[float, ...] = (-1.0, 0.0, 1.0)
    """Ruspini centres of the follow side."""
    actions: int = 16
    """U, the number of goal-relative headings (>= 2)."""
    robot_radius: float = ROBOT_RADIUS
    """Subtracted from the ranges (measured from the robot centre) to give clearances (m, >= 0)."""
    max_speed: float = MAX_SPEED
    """Speed of every action (m/s, > 0)."""
    robot: str = ROBOTS[0]
    """The robot the actions command (:data:`~fuzzy_q_ros.task.ROBOTS`): ``omni`` translates along the
    heading, ``diff_drive`` turns and drives (:func:`turn_then_drive`) and remembers the heading it still turns to."""
    max_yaw_rate: float = MAX_YAW_RATE
    """``diff_drive``: the largest yaw rate of a command (rad/s, > 0)."""
    control_period: float = CONTROL_PERIOD
    """``diff_drive``: the duration of one command (s, > 0), over which it turns onto the heading."""

    def __post_init__(self) -> None:
        for name in ("sectors", "actions"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < (1 if name == "sectors" else 2):
                raise FuzzyQError(f"StateDesign.{name} must be an integer >= {1 if name == 'sectors' else 2}, "
                                  f"got {value!r}")
        for name in ("clearance_centres", "distance_centres", "memory_centres", "progress_centres", "side_centres"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
            _centres(name, getattr(self, name))
        for name in ("memory", "progress", "side"):
            if not isinstance(getattr(self, name), bool):
                raise FuzzyQError(f"StateDesign.{name} must be a bool, got {getattr(self, name)!r}")
        if not (math.isfinite(self.robot_radius) and self.robot_radius >= 0):
            raise FuzzyQError(f"StateDesign.robot_radius must be a finite number >= 0, got {self.robot_radius!r}")
        for name in ("max_speed", "max_yaw_rate", "control_period"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value)
                                                                                   and value > 0):
                raise FuzzyQError(f"StateDesign.{name} must be a finite number > 0, got {value!r}")
        if self.robot not in ROBOTS:
            raise FuzzyQError(f"StateDesign.robot must be one of {ROBOTS}, got {self.robot!r}")

    @property
    def n_dimensions(self) -> int:
        """N = S + 1 (+ 1 each with memory, progress and side)."""
        return self.sectors + 1 + int(self.memory) + int(self.progress) + int(self.side)

    @property
    def action_angles(self) -> np.ndarray:
        """(U,) goal-relative headings -π + 2π·u/U (rad)."""
        return -math.pi + TWO_PI * np.arange(self.actions) / self.actions

    def partitions(self) -> list[RuspiniPartition]:
        """The N state partitions in state order."""
        parts = [RuspiniPartition(self.clearance_centres)] * self.sectors + [RuspiniPartition(self.distance_centres)]
        for included, centres in ((self.memory, self.memory_centres), (self.progress, self.progress_centres),
                                  (self.side, self.side_centres)):
            if included:
                parts.append(RuspiniPartition(centres))
        return parts

    def rule_base(self) -> RuleBase:
        """A zero-initialised full rule base of shape (3, …, 3, 4, 5, U) for this design."""
        return RuleBase(self.partitions(), RuspiniPartition(self.action_angles))

    def matches(self, value_function: object) -> bool:
        """True when a value function's partitions are those of this design (used when resuming a checkpoint)."""
        partitions = getattr(value_function, "partitions", None)
        action = getattr(value_function, "action_partition", None)
        return (partitions is not None and tuple(partitions) == tuple(self.partitions())
                and action == RuspiniPartition(self.action_angles))

    def refined_by(self, value_function: object) -> bool:
        """True when a value function reads this design's states: its actions are the design's and each state
        mode's partition holds the design's centres, and maybe more (a rule base refined by set insertion,
        :meth:`~fuzzy_q_ros.reduced_learning.learning.ReducedValueFunction.insert_set`, acts on the same states)."""
        partitions = getattr(value_function, "partitions", None)
        action = getattr(value_function, "action_partition", None)
        own = self.partitions()
        return (partitions is not None and len(partitions) == len(own)
                and action == RuspiniPartition(self.action_angles)
                and all(np.isin(mine.centres, theirs.centres).all() and mine.centres[[0, -1]].tolist()
                        == theirs.centres[[0, -1]].tolist() for mine, theirs in zip(own, partitions, strict=True)))


PARTITION_FIELDS = ("sectors", "clearance_centres", "distance_centres", "memory", "memory_centres", "progress",
                    "progress_centres", "side", "side_centres", "actions")
"""The :class:`StateDesign` fields that fix the rule base's sets (what :meth:`StateDesign.matches` compares); the
others are the robot's (radius, speed, yaw rate, control period)."""


def sector_clearances(ranges: np.ndarray, angles: np.ndarray, goal_bearing: float, sectors: int,
                      robot_radius: float) -> np.ndarray:
    """The S goal-aligned sector clearances (m), shape (S,), from K rays ``ranges`` (K,) at ``angles`` (K,) rad.

    Sector j (centre goal_bearing + 2πj/S, half width π/S, both edges included: a ray within 1e-9 rad of an edge
    belongs to both sectors) takes the smallest range of its rays minus ``robot_radius``, floored at 0. A sector
    with no ray (S > K) takes the ray nearest its centre. A NaN range, angle or bearing raises FuzzyQError.

    One pass over the rays: a ray at p = (angle - bearing)·S/2π sector widths from sector 0's centre lies in sector
    round(p) mod S, and only when |p - round(p)| is within the edge tolerance also in the neighbour, which is then
    decided by |remainder(angle - centre, 2π)| <= π/S + 1e-9. Cost O(K + S) scalar operations: for K = 16 rays
    plain Python beats an (S, K) numpy table, whose call overhead dominates.
    """
    scale = sectors / TWO_PI
    half_width = math.pi / sectors + 1e-9
    edge = 0.5 - 2e-9 * scale
    smallest = [math.inf] * sectors
    seen = [False] * sectors
    distances = ranges.tolist()
    if any(map(math.isnan, distances)):
        raise FuzzyQError("sector clearances: a ray range is NaN")
    try:
        for angle, distance in zip(angles.tolist(), distances, strict=True):
            p = (angle - goal_bearing) * scale
            j = round(p)
            sector = j % sectors
            seen[sector] = True
            smallest[sector] = min(smallest[sector], distance)
            if abs(p - j) >= edge:
                other = (j + 1 if p > j else j - 1) % sectors
                if abs(math.remainder(angle - (goal_bearing + TWO_PI * other / sectors), TWO_PI)) <= half_width:
                    seen[other] = True
                    smallest[other] = min(smallest[other], distance)
    except (ValueError, OverflowError) as error:
        raise FuzzyQError(f"sector clearances need finite ray angles and goal bearing ({error})") from None
    clearances = np.array(smallest)
    if not all(seen):
        empty = np.flatnonzero(~np.array(seen))
        centres = goal_bearing + TWO_PI * empty / sectors
        offsets = np.abs(wrap(angles[None, :] - centres[:, None]))
        nearest = offsets == offsets.min(axis=1, keepdims=True)
        clearances[empty] = np.where(nearest, ranges[None, :], np.inf).min(axis=1)
    clearances -= robot_radius
    return np.maximum(clearances, 0.0, out=clearances)


class StateBuilder:
    """Builds the state of :class:`StateDesign` step by step and turns actions into velocity commands.

    It holds the history of the episode the state needs: the robot-frame heading of the last command (diff_drive:
    the part of it the robot still has to turn to after the step), the goal-relative angle of the last action, the
    best goal distance and the follow side.
    """

    def __init__(self, design: StateDesign) -> None:
        self.design = design
        self._angles = design.action_angles
        self.previous_heading: float | None = None
        self.memory = EpisodeMemory()

    def reset(self) -> None:
        """Start an episode: the memory dimension reads 0 (heading for the goal) at its first state, the episode's
        best distance and follow side are forgotten."""
        self.previous_heading = None
        self.memory = EpisodeMemory()

    def state(self, ranges: np.ndarray, angles: np.ndarray, goal_bearing: float, goal_distance: float) -> np.ndarray:
        """The state (N,) of one observation: K ``ranges`` (finite, m) at robot-frame ``angles`` (rad), the goal.

        Returns a fresh array (the learner keeps it as the previous state).
        """
        d = self.design
        return self.state_of(sector_clearances(ranges, angles, goal_bearing, d.sectors, d.robot_radius),
                             goal_bearing, goal_distance)

    def state_of(self, clearances: np.ndarray, goal_bearing: float, goal_distance: float) -> np.ndarray:
        """The state (N,) of S sector ``clearances`` (m), the goal bearing (rad) and distance (m): a fresh array."""
        d = self.design
        state = np.empty(d.n_dimensions)
        state[: d.sectors] = clearances
        state[d.sectors] = goal_distance
        if d.memory:
            if self.previous_heading is not None:
                previous = self.previous_heading
            else:
                previous = 0.0 if d.robot == "diff_drive" else goal_bearing
            memory = (previous - goal_bearing + math.pi) % TWO_PI - math.pi
            state[d.sectors + 1] = memory if memory < math.pi else -math.pi
        if d.progress or d.side:
            deficit, side = self.memory.update(goal_distance)
            if d.progress:
                state[d.sectors + 1 + int(d.memory)] = deficit
            if d.side:
                state[-1] = side
        return state

    def command(self, action: int, goal_bearing: float) -> tuple[float, float, float]:
        """The robot-frame velocity (vx, vy, wz) of ``action`` at this goal bearing; remembered for the memory."""
        heading = goal_bearing + float(self._angles[action])
        self.memory.last_angle = float(self._angles[action])
        d = self.design
        if d.robot == "diff_drive":
            command = turn_then_drive(heading, d)
            self.previous_heading = (heading + math.pi) % TWO_PI - math.pi - command[2] * d.control_period
            return command
        self.previous_heading = heading
        return d.max_speed * math.cos(heading), d.max_speed * math.sin(heading), 0.0

    def straight(self, goal_bearing: float) -> tuple[float, float, float]:
        """The baseline command: full speed straight at the goal."""
        return self.command(self.design.actions // 2, goal_bearing)


class EpisodeMemory:
    """The progress deficit and follow side of one episode (module docstring), updated state by state."""

    def __init__(self) -> None:
        self.best_distance = math.inf
        """The smallest goal distance of the episode so far (m)."""
        self.side = 0.0
        """The follow side σ of the last state."""
        self.last_angle = 0.0
        """The goal-relative angle (rad, [-π, π)) of the last command; 0 before the first."""

    def update(self, goal_distance: float) -> tuple[float, float]:
        """(δ, σ) of the state at ``goal_distance`` (m), which becomes part of the episode's history."""
        self.best_distance = min(self.best_distance, goal_distance)
        deficit = goal_distance - self.best_distance
        if deficit <= 0.0:
            self.side = 0.0
        elif self.side == 0.0 and abs(self.last_angle) < math.pi:
            self.side = float(np.sign(self.last_angle))
        return deficit, self.side


def turn_then_drive(heading: float, design: StateDesign) -> tuple[float, float, float]:
    """The diff_drive command ``(v, 0, ω)`` (m/s, rad/s, robot frame) towards the robot-frame ``heading`` θ (rad):
    ``ω = clip(θ / control_period, ±max_yaw_rate)`` (onto θ within one step when the yaw rate allows) and
    ``v = max_speed · max(cos θ, 0)`` (forward only as far as the robot faces θ: on the spot for |θ| >= π/2), θ
    wrapped into [-π, π)."""
    error = (heading + math.pi) % TWO_PI - math.pi
    limit = design.max_yaw_rate
    return design.max_speed * max(math.cos(error), 0.0), 0.0, max(-limit, min(limit, error / design.control_period))

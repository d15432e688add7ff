"""Greedy evaluation of a policy on fresh seeded worlds, the state design a rule base describes and the robot a
checkpoint was trained for."""

from __future__ import annotations

import dataclasses
import math
import os
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from fuzzy_q_ros.core.checkpoint import read_task
from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.defaults import EVAL_SEED, OBSTACLES, ROBOT_NAMES, robot_design
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.navigation.training import run_episode
from sim_node.world import World, WorldConfig


@dataclass(frozen=True)
class EvaluationResult:
    """The outcome of :func:`evaluate`: rates over the episodes of seeds ``seeds[0] … seeds[1]``."""

    episodes: int
    success_rate: float
    collision_rate: float
    timeout_rate: float
    mean_steps: float
    """Mean episode length (steps)."""
    mean_return: float
    seeds: tuple[int, int]
    """First and last episode seed."""
    layout: str
    obstacles: int
    outcomes: tuple[str, ...]
    """Per-episode outcome, in seed order."""

    def to_dict(self, *, outcomes: bool = False) -> dict[str, Any]:
        """The result as JSON-able values (``seeds`` a list), with the per-episode ``outcomes`` if asked."""
        values = dataclasses.asdict(self)
        values["seeds"] = list(self.seeds)
        values["outcomes"] = list(self.outcomes)
        if not outcomes:
            del values["outcomes"]
        return values


def evaluate(policy: FuzzyQLearner | str, episodes: int, seed: int = EVAL_SEED, *, layout: str = "random",
             obstacles: int = OBSTACLES, world: WorldConfig | None = None,
             design: StateDesign | None = None) -> EvaluationResult:
    """Greedy evaluation on the fresh worlds of seeds ``seed, seed + 1, …`` (no learning).

    ``policy`` is a learner (its value function full or reduced) or ``"straight"``. The design defaults to the one
    the learner's partitions describe for the world's robot (:func:`design_of`), or for the straight policy the
    robot's design (:func:`~fuzzy_q_ros.navigation.defaults.robot_design`).
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise FuzzyQError(f"episodes must be an integer >= 1, got {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FuzzyQError(f"seed must be an integer >= 0, got {seed!r}")
    config = dataclasses.replace(world or WorldConfig(), layout=layout, obstacle_count=obstacles)
    if isinstance(policy, str):
        if policy != "straight":
            raise FuzzyQError(f"policy must be a learner or 'straight', got {policy!r}")
        agent = NavigationAgent(None, design or robot_design(config), learn=False, policy="straight")
    else:
        design = design or design_of(policy.value_function, world=config)
        agent = NavigationAgent(policy, design, learn=False)
    with World(config) as env:
        played = [run_episode(env, agent, seed + i) for i in range(episodes)]
    counts = Counter(episode.outcome for episode in played)
    return EvaluationResult(
        episodes=episodes, success_rate=counts["goal"] / episodes, collision_rate=counts["collision"] / episodes,
        timeout_rate=counts["timeout"] / episodes, mean_steps=float(np.mean([e.length for e in played])),
        mean_return=float(np.mean([e.episode_return for e in played])), seeds=(seed, seed + episodes - 1),
        layout=layout, obstacles=obstacles, outcomes=tuple(episode.outcome for episode in played))


def design_of(value_function: object, robot_radius: float = WorldConfig.robot_radius,
              max_speed: float = WorldConfig.max_speed, *, world: WorldConfig | None = None) -> StateDesign:
    """The :class:`StateDesign` a value function's partitions describe; FuzzyQError when they fit none.

    ``world``, when given, supplies the robot, its radius, speed, yaw rate and control period (else the omni robot
    with ``robot_radius`` and ``max_speed``). The last partition is the memory dimension when its centres span
    [-π, π]; the one before it (or the last) is the goal distance; the others are the sectors (identical
    partitions).
    """
    partitions = list(getattr(value_function, "partitions", ()))
    action = getattr(value_function, "action_partition", None)
    if len(partitions) < 2 or action is None:
        raise FuzzyQError("the value function has no state/action partitions to infer the state design from")
    memory = bool(np.isclose(partitions[-1].centres[0], -math.pi) and np.isclose(partitions[-1].centres[-1], math.pi))
    sectors = len(partitions) - 1 - int(memory)
    values = {"sectors": sectors, "clearance_centres": tuple(partitions[0].centres),
              "distance_centres": tuple(partitions[sectors].centres), "memory": memory, "actions": action.size}
    if memory:
        values["memory_centres"] = tuple(partitions[-1].centres)
    if world is None:
        design = StateDesign(**values, robot_radius=robot_radius, max_speed=max_speed)
    else:
        design = robot_design(world, **values)
    if not design.matches(value_function):
        raise FuzzyQError("the value function's partitions do not describe a navigation state design "
                          f"({[p.size for p in partitions]} sets, {action.size} actions)")
    return design


def checkpoint_robot(path: str | os.PathLike) -> str:
    """The robot (:data:`~fuzzy_q_ros.navigation.defaults.ROBOT_NAMES`) a learner checkpoint was trained for: its
    ``task.robot``, ``omni`` for a checkpoint that names none."""
    robot = read_task(path).get("robot", ROBOT_NAMES[0])
    if robot not in ROBOT_NAMES:
        raise FuzzyQError(f"checkpoint {path}: task robot {robot!r} is not one of {ROBOT_NAMES}")
    return robot


def require_robot(path: str | os.PathLike, robot: str) -> None:
    """FuzzyQError unless the checkpoint at ``path`` was trained for ``robot`` (its actions would command another
    robot's motion)."""
    trained = checkpoint_robot(path)
    if trained != robot:
        raise FuzzyQError(f"checkpoint {path} was trained for the {trained} robot, not {robot}: use robot "
                          f"{trained} (or a checkpoint trained for {robot})")

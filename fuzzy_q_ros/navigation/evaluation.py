"""Greedy evaluation of a policy on fresh seeded worlds, in process (the world of :mod:`sim_node.world`)."""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.defaults import EVAL_SEED, robot_design
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.navigation.trained_task import design_of
from fuzzy_q_ros.navigation.training import run_episode
from fuzzy_q_ros.task import OBSTACLE_COUNT
from sim_node.world import World, WorldConfig
from sim_node.world_config import robot_world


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
             obstacles: int = OBSTACLE_COUNT, world: WorldConfig | None = None,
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


def robot_settings(robot: str) -> tuple[WorldConfig, StateDesign]:
    """The world (:func:`~sim_node.world_config.robot_world`) and the state design
    (:func:`~fuzzy_q_ros.navigation.defaults.robot_design`) of ``robot``."""
    world = robot_world(robot)
    return world, robot_design(world)


def greedy_success(episodes: int, seed: int = EVAL_SEED, *, layout: str = "random", obstacles: int = OBSTACLE_COUNT,
                   world: WorldConfig | None = None,
                   design: StateDesign | None = None) -> Callable[[FuzzyQLearner], float]:
    """A measure of a learner during training: the greedy success of a snapshot of it (the same value function, its
    own counters) on the ``episodes`` held-out worlds of seeds ``seed`` … (:func:`evaluate`), leaving the learner, its
    counters and its generators as they were."""

    def measure(learner: FuzzyQLearner) -> float:
        snapshot = FuzzyQLearner(learner.value_function, learner.config)
        return evaluate(snapshot, episodes, seed, layout=layout, obstacles=obstacles, world=world,
                        design=design).success_rate

    return measure

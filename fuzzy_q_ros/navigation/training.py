"""The episode loop between the navigation world and a fuzzy Q-learner, in one process (no ROS).

Seeds. Training episodes of a run with seed S are drawn by ``World.reset()`` from ``WorldConfig(seed=S)``'s
sequence of 63-bit episode seeds (as the sim node does); evaluation episodes use the seeds ``seed + i`` from
:data:`~fuzzy_q_ros.navigation.defaults.EVAL_SEED` = 10^6 (:mod:`fuzzy_q_ros.navigation.evaluation`). The chance
that one of 10^4 training seeds falls among 10^3 evaluation seeds is about 10^7 / 2^63, so evaluation is on unseen
worlds.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.defaults import CURVE_EVERY, DEFAULT_STEPS, ROLLING_WINDOW
from fuzzy_q_ros.navigation.lifecycle import RuleBaseLifecycle, learner_options
from fuzzy_q_ros.navigation.metrics import EpisodeStats
from fuzzy_q_ros.navigation.state import StateDesign
from sim_node.world import World, WorldConfig


class Episode(NamedTuple):
    """How one episode went."""

    outcome: str
    """One of :data:`~fuzzy_q_ros.navigation.metrics.OUTCOMES`."""
    episode_return: float
    """The sum of the episode's rewards."""
    length: int
    """Steps (commands) of the episode."""


def run_episode(world: World, agent: NavigationAgent, seed: int | None = None) -> Episode:
    """One episode of ``agent`` in ``world`` (reset with ``seed``)."""
    obs = world.reset(seed)
    command = agent.start(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance)
    while True:
        obs, reward, terminated, truncated, info = world.step(command)
        command = agent.step(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance, reward=reward,
                             terminated=terminated, truncated=truncated)
        if command is None:
            return Episode(info["outcome"], agent.episode_return, agent.episode_length)


@dataclass(frozen=True)
class TrainConfig:
    """An in-process training run."""

    steps: int = DEFAULT_STEPS
    """Learning steps (transitions); the run stops at the first episode end at or after this count."""
    seed: int = 0
    """Run seed: world episode seeds and the learner's exploration."""
    world: WorldConfig = field(default_factory=WorldConfig)
    """The world (its ``seed`` is replaced by the run seed)."""
    design: StateDesign = field(default_factory=StateDesign)
    """The state design (its robot radius and speed should match the world)."""
    rule_base: str = "full"
    """The form that learns (:data:`~fuzzy_q_ros.navigation.defaults.RULE_BASES`), built and switched by the
    learner node's :class:`~fuzzy_q_ros.navigation.lifecycle.RuleBaseLifecycle` with its recipe."""
    parameters: Mapping[str, Any] = field(default_factory=dict)
    """Learner node parameters over the form's recipe and the defaults (e.g. ``growth_threshold``,
    ``reduce_after_steps``, ``reduction_ranks``; :func:`~fuzzy_q_ros.navigation.lifecycle.learner_options`)."""
    fql: FQLConfig | None = None
    """Hyper-parameters that replace the recipe's and the defaults (None: those of
    :func:`~fuzzy_q_ros.navigation.lifecycle.learner_options` for ``steps`` and ``seed``)."""
    window: int = ROLLING_WINDOW
    """Episodes of the rolling rates in the learning curve."""
    curve_every: int = CURVE_EVERY
    """Record a learning-curve point every this many episodes."""
    held_out_every: int = 0
    """Measure the greedy policy on held-out worlds at the first episode end after every this many learning steps
    (``train``'s ``held_out``; 0: never)."""


@dataclass
class TrainResult:
    """The trained learner, the learning curve and the wall-clock rate."""

    learner: FuzzyQLearner
    curve: list[dict[str, float]]
    episodes: int
    steps: int
    seconds: float
    totals: dict[str, int]
    held_out: list[tuple[int, float]] = field(default_factory=list)
    """(learning steps, held-out greedy success) every ``held_out_every`` steps (:class:`TrainConfig`)."""

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.seconds if self.seconds > 0 else math.inf


def train(config: TrainConfig, learner: FuzzyQLearner | None = None,
          progress: Callable[[dict[str, float]], None] | None = None,
          held_out: Callable[[FuzzyQLearner], float] | None = None) -> TrainResult:
    """Train (or continue training ``learner``) in-process for ``config.steps`` steps; see :class:`TrainConfig`.
    Without ``learner`` the learner and the life of its rule base are the learner node's
    (:class:`~fuzzy_q_ros.navigation.lifecycle.RuleBaseLifecycle` from the same options), so the graph and this
    loop learn the same rule base from the same seed. ``held_out`` measures the learner (e.g.
    :func:`~fuzzy_q_ros.navigation.evaluation.greedy_success` on held-out worlds) every ``held_out_every`` steps;
    it must leave the learner as it found it (it is given the learner itself, between episodes)."""
    world_config = dataclasses.replace(config.world, seed=config.seed)
    lifecycle = None
    if learner is None:
        values = {**dataclasses.asdict(config.design), "rule_base": config.rule_base, "seed": config.seed,
                  "checkpoint_out": "", "reduce_every_episodes": 0, **config.parameters}
        settings, design, fql = learner_options(values, config.steps)
        lifecycle = RuleBaseLifecycle(settings, design, config.fql or fql)
        agent = lifecycle.agent
    else:
        agent = NavigationAgent(learner, config.design, learn=True)
    stats = EpisodeStats(config.window)
    curve: list[dict[str, float]] = []
    measured: list[tuple[int, float]] = []
    learner = agent.learner
    start_steps, episodes = learner.global_step, 0
    began = time.perf_counter()
    with World(world_config) as world:
        while learner.global_step - start_steps < config.steps:
            outcome, _, _ = run_episode(world, agent)
            if lifecycle is not None:
                lifecycle.end_episode(outcome)
            learner = agent.learner
            stats.add(outcome)
            episodes += 1
            done = learner.global_step - start_steps
            if held_out is not None and config.held_out_every and done >= (len(measured) + 1) * config.held_out_every:
                measured.append((done, held_out(learner)))
            if episodes % config.curve_every == 0:
                point = {"episode": episodes, "global_step": learner.global_step, "epsilon": learner.epsilon,
                         **stats.rates()}
                curve.append(point)
                if progress is not None:
                    progress(point)
    seconds = time.perf_counter() - began
    return TrainResult(learner, curve, episodes, learner.global_step - start_steps, seconds, dict(stats.totals),
                       measured)

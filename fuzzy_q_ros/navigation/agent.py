"""The learner side of one step of the navigation task (paper §3.3), shared by the in-process loop and the node.

:class:`NavigationAgent` serves both :func:`fuzzy_q_ros.navigation.training.train` and ``learner_node``, so the
graph learns exactly what the in-process loop learns: from an observation it builds the state
(:mod:`fuzzy_q_ros.navigation.state`), learns eq. 7 from the previous transition (terminated: not bootstrapped;
truncated by the time limit: bootstrapped), chooses the next action (ε-greedy while training, eq. 4 greedy
otherwise) and returns the velocity command.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fuzzy_q_ros.core.fuzzy_q_learning import Evaluation, FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import POLICIES
from fuzzy_q_ros.navigation.state import StateBuilder, StateDesign


class TaskObservation(NamedTuple):
    """The task's decoded observation, what :meth:`NavigationAgent.observe` makes of the sensed one (the world's is
    :class:`sim_node.world.WorldObservation`): the state (N,), the goal bearing (rad) the command is relative to, and
    the state's :class:`~fuzzy_q_ros.core.fuzzy_q_learning.Evaluation` (learned policy)."""

    state: np.ndarray
    goal_bearing: float
    evaluation: Evaluation | None


class NavigationAgent:
    """One learner's side of the episode loop: observation in, velocity command out.

    Parameters
    ----------
    learner : FuzzyQLearner or None
        The learner (full or reduced value function). ``None`` only with ``policy="straight"``.
    design : StateDesign
        Must match the learner's partitions, or be refined by them (:meth:`StateDesign.refined_by`).
    learn : bool
        Apply eq. 7 and explore (train mode); otherwise act greedily without learning (eval mode).
    policy : ``learned`` or ``straight`` (always head straight for the goal, the baseline).
    """

    def __init__(self, learner: FuzzyQLearner | None, design: StateDesign, *, learn: bool,
                 policy: str = "learned") -> None:
        if policy not in POLICIES:
            raise FuzzyQError(f"policy must be one of {POLICIES}, got {policy!r}")
        if policy == "learned":
            if learner is None:
                raise FuzzyQError("the learned policy needs a learner")
            if not design.refined_by(learner.value_function):
                raise FuzzyQError("the rule base's partitions do not match the state design")
        elif learn:
            raise FuzzyQError("the straight policy cannot learn")
        self.learner, self.design, self.learning, self.policy = learner, design, learn, policy
        self.builder = StateBuilder(design)
        self.state: np.ndarray | None = None
        self._evaluation: Evaluation | None = None
        self.action = 0
        self.episode_return = 0.0
        self.episode_length = 0
        self.transitions = 0

    def start(self, ranges: np.ndarray, angles: np.ndarray, goal_bearing: float,
              goal_distance: float) -> tuple[float, float, float]:
        """The reset observation of an episode: returns the first command (a learner drops the multi-step updates of
        an episode interrupted before its end)."""
        self.builder.reset()
        if self.learning:
            self.learner.start_episode()
        self.episode_return, self.episode_length = 0.0, 0
        self.state = self.builder.state(ranges, angles, goal_bearing, goal_distance)
        self._evaluation = self.learner.evaluate(self.state) if self.policy == "learned" else None
        return self._command(goal_bearing)

    def observe(self, ranges: np.ndarray, angles: np.ndarray, goal_bearing: float,
                goal_distance: float) -> TaskObservation:
        """The part of a step that needs only the observation (no reward, no end flags): the next state, as the
        continuation of the episode, and for the learned policy its firing and Q̃(s', ·).

        ``learner_node`` calls it as soon as the scan and goal of a step are in, while the step's reward is still
        on its way; :meth:`step_observed` then finishes the step with the same results as :meth:`step`."""
        state = self.builder.state(ranges, angles, goal_bearing, goal_distance)
        evaluation = None
        if self.policy == "learned":
            evaluation = self.learner.evaluate(state)
            self.learner.q_values(evaluation)
        return TaskObservation(state, goal_bearing, evaluation)

    def step(self, ranges: np.ndarray, angles: np.ndarray, goal_bearing: float, goal_distance: float,
             *, reward: float, terminated: bool, truncated: bool) -> tuple[float, float, float] | None:
        """The observation after a command with its reward; learns (train mode) and returns the next command,
        or ``None`` when the episode ended (terminated or truncated): :meth:`observe`, then :meth:`step_observed`."""
        return self.step_observed(self.observe(ranges, angles, goal_bearing, goal_distance), reward=reward,
                                  terminated=terminated, truncated=truncated)

    def step_observed(self, observation: TaskObservation, *, reward: float, terminated: bool,
                      truncated: bool) -> tuple[float, float, float] | None:
        """Finish a step from its :meth:`observe` result (made after the last command) and its reward and end flags.

        The new state is fired once and handed to ``learn`` (bootstrap), ``act`` and the next step's ``learn``
        (:meth:`~fuzzy_q_ros.core.fuzzy_q_learning.FuzzyQLearner.evaluate`; the learner recomputes Q̃ when an update came
        in between, and fires again when its value function changed)."""
        if self.state is None:
            raise FuzzyQError("a step arrived before the episode's reset observation")
        next_state = observation.state
        following: np.ndarray | Evaluation = next_state if observation.evaluation is None else observation.evaluation
        if self.learning:
            self.learner.learn(self._current(), self.action, reward, following, terminated=terminated,
                               truncated=truncated)
        self.transitions += 1
        self.episode_return += reward
        self.episode_length += 1
        if terminated or truncated:
            self.state = None
            if not self.learning and self.learner is not None:
                self.learner.end_episode()
            return None
        self.state = next_state
        self._evaluation = following if isinstance(following, Evaluation) else None
        return self._command(observation.goal_bearing)

    def _current(self) -> np.ndarray | Evaluation:
        """The current state's evaluation (or the state, when ``state`` was replaced from outside)."""
        evaluation = self._evaluation
        return evaluation if evaluation is not None and evaluation.state is self.state else self.state

    def _command(self, goal_bearing: float) -> tuple[float, float, float]:
        if self.policy == "straight":
            self.action = self.design.actions // 2
        elif self.learning:
            self.action = self.learner.act(self._current())
        else:
            self.action = self.learner.greedy_action(self._current())
        return self.builder.command(self.action, goal_bearing)

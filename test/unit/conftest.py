"""The unit tier imports no rclpy: a session that collected only unit tests and finds rclpy imported names the
offence (one of the modules collected needs the ros tier). ``trained_learner`` gives the checkpoint tests a learner
with every field of a checkpoint set."""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np
import pytest

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.core.ruspini import RuspiniPartition


def pytest_collection_finish(session: pytest.Session) -> None:
    if session.items and all(item.get_closest_marker("unit") for item in session.items) and "rclpy" in sys.modules:
        raise pytest.UsageError("rclpy was imported while collecting the unit tier: a test that needs rclpy belongs "
                                "in test/ros or test/e2e")


def trained_learner(seed: int = 0) -> FuzzyQLearner:
    """A learner on an uneven 3 x 4 x 2 rule base with 5 actions after 300 random transitions (10 episodes), with
    per-rule visit counts and Boltzmann exploration, so that a checkpoint of it holds every field."""
    rng = np.random.default_rng(seed)
    partitions = [RuspiniPartition([0.0, 0.4, 1.0]), RuspiniPartition.uniform(-1.0, 1.0, 4), RuspiniPartition([0, 2])]
    rule_base = RuleBase(partitions, RuspiniPartition.uniform(-np.pi, np.pi, 5))
    config = FQLConfig(step_size_schedule="visits", exploration="boltzmann", temperature=0.2, seed=seed)
    learner = FuzzyQLearner(rule_base, config)
    for step in range(300):
        state = rng.uniform([0, -1, 0], [1, 1, 2])
        action = learner.act(state)
        learner.learn(state, action, float(rng.normal()), rng.uniform([0, -1, 0], [1, 1, 2]),
                      terminated=step % 30 == 29)
    return learner


@pytest.fixture(scope="session", name="trained_learner")
def trained_learner_fixture() -> Callable[[int], FuzzyQLearner]:
    """:func:`trained_learner`, called with a seed."""
    return trained_learner

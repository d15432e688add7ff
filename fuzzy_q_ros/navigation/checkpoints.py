"""Loading a navigation learner's checkpoint of any kind its value function may have.

:mod:`fuzzy_q_ros.core.checkpoint` reads a checkpoint and rebuilds its value function with the reader its kind's
layer registered when imported; the core imports no layer above it. This module imports every layer that defines a
kind a navigation learner holds, so a checkpoint of each loads here whatever else was imported, and checks the
checkpoint's task labels against its value function (:func:`~fuzzy_q_ros.navigation.trained_task.check_labels`).
"""

from __future__ import annotations

import os

from fuzzy_q_ros.core import checkpoint
from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.navigation.trained_task import check_labels
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
from fuzzy_q_ros.reduction.reduced_rule_base import ReducedRuleBase

VALUE_FUNCTIONS = (RuleBase, ReducedRuleBase, ReducedValueFunction)
"""The value functions a navigation learner holds, one per checkpoint kind: ``full``, ``reduced``,
``reduced_learning``."""


def load_learner(path: str | os.PathLike) -> FuzzyQLearner:
    """:func:`fuzzy_q_ros.core.checkpoint.load_learner` with every kind of :data:`VALUE_FUNCTIONS` registered;
    FuzzyQError when the checkpoint's task labels are not those of its arrays."""
    learner = checkpoint.load_learner(path)
    check_labels(path, learner.value_function)
    return learner

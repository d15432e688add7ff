"""Fuzzy Q-learning with an HOSVD-compressed rule base, and the §3.3 navigation task it learns (docs/api.md).

The public API is re-exported here, lowest layer first: the core maths (Ruspini partitions, the learner of eq. 5–7,
the rule base, checkpoints), the tensor algebra and reduction (HOSVD, Method 1; the SN/NN/NO transforms, Remark
1; n-mode fast adaption, Method 2), learning in the reduced form, and the navigation task (state design, training,
evaluation). None of it imports rclpy. The names resolve on first use (PEP 562), so that importing
:mod:`fuzzy_q_ros.errors` (which ``sim_node`` and ``msg_tools`` do) costs nothing and the navigation layer, which
builds on ``sim_node``, can be imported from it without a cycle.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from fuzzy_q_ros.errors import FuzzyQError

try:
    __version__ = version("fuzzy_q_ros")
except PackageNotFoundError as error:
    raise ImportError("fuzzy_q_ros is not installed: run `make test` or `pip install -e .`") from error

_EXPORTS = {
    "fuzzy_q_ros.core.ruspini": ("RuspiniPartition",),
    "fuzzy_q_ros.core.fuzzy_q_learning": ("FQLConfig", "FuzzyQLearner"),
    "fuzzy_q_ros.core.rule_base": ("RuleBase",),
    "fuzzy_q_ros.core.checkpoint": ("save_learner",),
    "fuzzy_q_ros.reduction.tensor": ("mode_product", "multi_mode_product", "unfold"),
    "fuzzy_q_ros.reduction.hosvd": ("hosvd", "reduce_rule_base", "ranks_for_tolerance", "truncation_bound"),
    "fuzzy_q_ros.reduction.reduced_rule_base": ("ReducedRuleBase",),
    "fuzzy_q_ros.reduction.snnn": ("snnn",),
    "fuzzy_q_ros.reduction.fast_adaption": ("ModeAdapter", "fast_adapt"),
    "fuzzy_q_ros.reduction.refinement": ("refine_reduced",),
    "fuzzy_q_ros.reduction.cost": ("reduction_cost",),
    "fuzzy_q_ros.reduced_learning.learning": ("ReducedValueFunction",),
    "fuzzy_q_ros.reduced_learning.refinement": ("choose_refinement",),
    "fuzzy_q_ros.navigation.state": ("StateDesign",),
    "fuzzy_q_ros.navigation.agent": ("NavigationAgent",),
    "fuzzy_q_ros.navigation.defaults": ("learner_config",),
    "fuzzy_q_ros.navigation.training": ("TrainConfig", "TrainResult", "train"),
    "fuzzy_q_ros.navigation.evaluation": ("EvaluationResult", "evaluate"),
    "fuzzy_q_ros.navigation.lifecycle": ("LearnerSettings", "RuleBaseLifecycle", "build_learner", "form_recipe",
                                         "learner_options"),
    "fuzzy_q_ros.navigation.checkpoints": ("load_learner",),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [
    "EvaluationResult",
    "FQLConfig",
    "FuzzyQError",
    "FuzzyQLearner",
    "LearnerSettings",
    "ModeAdapter",
    "NavigationAgent",
    "ReducedRuleBase",
    "ReducedValueFunction",
    "RuleBase",
    "RuleBaseLifecycle",
    "RuspiniPartition",
    "StateDesign",
    "TrainConfig",
    "TrainResult",
    "__version__",
    "build_learner",
    "choose_refinement",
    "evaluate",
    "fast_adapt",
    "form_recipe",
    "hosvd",
    "learner_config",
    "learner_options",
    "load_learner",
    "mode_product",
    "multi_mode_product",
    "ranks_for_tolerance",
    "reduce_rule_base",
    "reduction_cost",
    "refine_reduced",
    "save_learner",
    "snnn",
    "train",
    "truncation_bound",
    "unfold",
]


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'fuzzy_q_ros' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_MODULE_OF))

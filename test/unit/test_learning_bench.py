"""`fuzzy_q bench learning`: the fuzzy learners of the quick protocol in the real world (the whole quick benchmark
is in test/e2e/test_learning_bench_quick.py)."""

import math

import pytest

from fuzzy_q_ros.benchmarks import learning
from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
from fuzzy_q_ros.navigation.evaluation import evaluate
from fuzzy_q_ros.navigation.state import StateDesign

FUZZY = ("full", "reduced_fixed", "reduced_adaptive")


@pytest.fixture(scope="module")
def fuzzy_quick():
    return learning.fuzzy_runs(learning.SEEDS[0], learning.QUICK)


@pytest.mark.slow
def test_quick_fuzzy_runs_learn_in_the_reduced_form(fuzzy_quick):
    untrained = evaluate(FuzzyQLearner(StateDesign().rule_base()), learning.QUICK["eval_episodes"])
    assert untrained.success_rate == 0.0, "zero consequents head away from the goal"
    initial = learning.QUICK["initial"]
    shared = [point for point in fuzzy_quick["full"]["curve"] if point[0] <= initial]
    assert shared, "the curve has points in the initial full-learning phase"
    for name in FUZZY:
        values = fuzzy_quick[name]
        assert values["success"] > untrained.success_rate, name
        assert values["success"] + values["collision"] + values["timeout"] == pytest.approx(1.0), name
        assert values["success"] * learning.QUICK["eval_episodes"] == pytest.approx(
            round(values["success"] * learning.QUICK["eval_episodes"])), name
        assert values["curve"][:len(shared)] == shared, f"{name} continues the full learner's initial phase"
        assert values["steps"] >= learning.QUICK["budget"], name
        assert values["curve"] and math.isfinite(values["step_us"]), name
    assert fuzzy_quick["full"]["params"] == 3**8 * 4 * 5 * 16
    assert fuzzy_quick["reduced_adaptive"]["params"] < fuzzy_quick["full"]["params"] / 10
    assert tuple(fuzzy_quick["reduced_fixed"]["ranks"]) == learning.FIXED_RANKS


@pytest.mark.slow
def test_rank_adaptive_learner_grows_ranks_in_the_navigation_world(fuzzy_quick):
    start = learning.FIXED_RANKS
    budget = learning.BUDGET_FRACTION * fuzzy_quick["full"]["params"]
    values = fuzzy_quick["reduced_adaptive"]
    assert values["growths"], "no rank growth"
    assert any(rank > first for rank, first in zip(values["ranks"], start, strict=True))
    assert all(rank >= first for rank, first in zip(values["ranks"], start, strict=True))
    assert values["params"] <= budget

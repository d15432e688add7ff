"""The rank-one visit model of the ``visits`` schedule in the reduced form (fuzzy_q_ros.reduced_learning.visits),
against the full rule base's per-rule count tensor as the oracle: its marginals are the model's counts, its estimate is
the rank-one tensor of those marginals at the fired state, and the reduced update takes the schedule's α there."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.core.checkpoint import load_learner, save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner, StepSize
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction

DESIGN = StateDesign(sectors=2, clearance_centres=(0.0, 0.4, 1.5), distance_centres=(0.0, 1.0, 3.0), memory=False,
                     actions=4)
LOW, HIGH = np.array([0.0, 0.0, 0.0]), np.array([1.5, 1.5, 3.0])


def reduced(ranks: tuple[int, ...] = (2, 2, 2, 2)) -> ReducedValueFunction:
    return ReducedValueFunction.from_scratch(DESIGN.partitions(), RuspiniPartition(DESIGN.action_angles), ranks,
                                             track_residuals=False)


@given(st.integers(0, 10_000), st.integers(1, 60))
@settings(max_examples=30, deadline=None)
def test_the_model_is_the_rank_one_tensor_of_the_full_count_tensors_marginals(seed: int, visits: int) -> None:
    full, model = DESIGN.rule_base(), reduced()
    rng = np.random.default_rng(seed)
    for state, action in zip(rng.uniform(LOW, HIGH, (visits, 3)), rng.integers(4, size=visits), strict=True):
        full.visit(full.firing(state), int(action))
        model.visit(model.firing(state), int(action))
    counts = full.visits
    total = counts.sum()
    assert math.isclose(model.visit_counts.total, total, rel_tol=1e-12)
    marginals = [counts.sum(axis=tuple(k for k in range(counts.ndim) if k != mode)) for mode in range(counts.ndim)]
    for mode, marginal in enumerate(marginals):
        np.testing.assert_allclose(model.visit_counts.counts[mode], marginal, atol=1e-9)
    rank_one = total * np.einsum("i,j,k,u->ijku", *(m / total for m in marginals))
    for probe, action in zip(rng.uniform(LOW, HIGH, (5, 3)), rng.integers(4, size=5), strict=True):
        memberships = full.antecedents.memberships(probe)
        expected = np.einsum("ijk,i,j,k->", rank_one[..., action], *memberships)
        firing = model.firing(probe)
        assert math.isclose(model.visit_counts.estimate(firing.lower, firing.upper_weights, int(action)), expected,
                            rel_tol=1e-9, abs_tol=1e-12)


def test_a_reduced_update_under_the_visits_schedule_takes_alpha_at_the_estimate() -> None:
    constant, decaying = reduced(), reduced()
    rng = np.random.default_rng(2)
    for state in rng.uniform(LOW, HIGH, (40, 3)):
        for value_function in (constant, decaying):
            value_function.visit(value_function.firing(state), 1)
    probe = constant.firing(np.array([0.2, 1.0, 2.0]))
    estimate = decaying.visit_counts.estimate(probe.lower, probe.upper_weights, 1)
    assert estimate > 1.0
    constant.rank_adaptive_td_update(probe, 1, 1.0, StepSize(0.5, 0.0))
    decaying.rank_adaptive_td_update(decaying.firing(np.array([0.2, 1.0, 2.0])), 1, 1.0, StepSize(0.5, 0.6))
    np.testing.assert_allclose(decaying.core, constant.core * (1.0 + estimate) ** -0.6, rtol=1e-12)


def test_visit_marginals_survive_a_checkpoint(tmp_path: Path) -> None:
    config = FQLConfig(step_size=0.4, step_size_schedule="visits", step_size_exponent=0.5, seed=1)
    learner = FuzzyQLearner(reduced(), config)
    rng = np.random.default_rng(3)
    for state, following in itertools.pairwise(rng.uniform(LOW, HIGH, (50, 3))):
        learner.learn(state, int(rng.integers(4)), float(rng.normal()), following, terminated=False)
    save_learner(tmp_path / "visits.npz", learner)
    restored = load_learner(tmp_path / "visits.npz").value_function
    assert restored.visit_counts.total == learner.value_function.visit_counts.total == 49
    for ours, theirs in zip(restored.visit_counts.counts, learner.value_function.visit_counts.counts, strict=True):
        np.testing.assert_array_equal(ours, theirs)

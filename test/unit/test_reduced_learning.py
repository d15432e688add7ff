"""Learning in the reduced form: equal to full learning on full bases, rank growth only outside the span, and the
refine step placed where the residual is."""

from pathlib import Path

import numpy as np
import pytest

from fuzzy_q_ros.core.checkpoint import load_learner, save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner, StepSize
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
from fuzzy_q_ros.reduced_learning.refinement import choose_refinement
from fuzzy_q_ros.reduction.hosvd import hosvd
from fuzzy_q_ros.reduction.tensor import multi_mode_product

PARTITIONS = [RuspiniPartition.uniform(0, 1, 3), RuspiniPartition([0.0, 0.2, 0.7, 1.0]),
              RuspiniPartition.uniform(0, 1, 3)]
ACTIONS = RuspiniPartition.uniform(-np.pi, np.pi * 0.75, 4)


def random_orthogonal(rng, size):
    return np.linalg.qr(rng.normal(size=(size, size)))[0]


def transitions(rng, count):
    for _ in range(count):
        yield (rng.uniform(-0.1, 1.1, 3), int(rng.integers(4)), float(rng.normal()), rng.uniform(-0.1, 1.1, 3),
               bool(rng.random() < 0.1), bool(rng.random() < 0.05))


@pytest.mark.parametrize("trace_decay", [0.0, 0.8])
def test_reduced_learning_on_full_bases_equals_full_learning(trace_decay):
    rng = np.random.default_rng(0)
    q = rng.normal(size=(3, 4, 3, 4))
    full = RuleBase(PARTITIONS, ACTIONS, q)
    bases = [random_orthogonal(rng, size) for size in q.shape]
    core = multi_mode_product(q, [basis.T for basis in bases])
    reduced = ReducedValueFunction(core, bases, PARTITIONS, ACTIONS, growth_threshold=1e-6)
    config = FQLConfig(step_size_schedule="constant", trace_decay=trace_decay, seed=3)
    learners = FuzzyQLearner(full, config), FuzzyQLearner(reduced, config)
    for state, action, reward, next_state, terminated, truncated in transitions(rng, 300):
        errors = [learner.learn(state, action, reward, next_state, terminated=terminated, truncated=truncated)
                  for learner in learners]
        assert errors[0] == pytest.approx(errors[1], abs=1e-10)
        for learner in learners:
            learner.act(next_state)
    np.testing.assert_allclose(reduced.to_tensor(), full.q, rtol=0, atol=1e-10)
    assert reduced.ranks == q.shape
    assert reduced.growths == []
    assert max(reduced.residual_norms) == 0.0


def partial_value_function(threshold):
    """Mode 0 spans only the first two sets of its partition (m_0 in span iff s_0 <= 0.5); other modes are full."""
    rng = np.random.default_rng(1)
    bases = [np.eye(3)[:, :2], random_orthogonal(rng, 4), random_orthogonal(rng, 3), random_orthogonal(rng, 4)]
    core = rng.normal(size=(2, 4, 3, 4))
    return ReducedValueFunction(core, bases, PARTITIONS, ACTIONS, growth_threshold=threshold)


def test_updates_inside_the_span_never_grow_a_rank():
    value_function = partial_value_function(threshold=1e-3)
    rng = np.random.default_rng(2)
    for _ in range(200):
        state = np.array([rng.uniform(-0.5, 0.5), *rng.uniform(0, 1, 2)])
        value_function.rank_adaptive_td_update(value_function.firing(state), int(rng.integers(4)), 10.0 * rng.normal(),
                                 StepSize(0.5, 0.0))
    assert value_function.ranks == (2, 4, 3, 4)
    assert value_function.growths == []
    assert value_function.residual_norms[0] == pytest.approx(0.0, abs=1e-12)


def test_an_update_outside_the_span_grows_the_rank_and_is_absorbed_exactly():
    value_function = partial_value_function(threshold=1e-3)
    before = value_function.to_tensor()
    state = np.array([0.8, 0.3, 0.6])
    firing = value_function.firing(state)
    value_function.rank_adaptive_td_update(firing, 2, 1.5, StepSize(0.2, 0.0))
    assert value_function.ranks == (3, 4, 3, 4)
    assert [(g.mode, g.rank) for g in value_function.growths] == [(0, 3)]
    memberships = [p.memberships(x) for p, x in zip(PARTITIONS, state, strict=True)]
    full_update = 0.2 * 1.5 * np.einsum("i,j,k,u->ijku", *memberships, np.eye(4)[2])
    np.testing.assert_allclose(value_function.to_tensor(), before + full_update, rtol=0, atol=1e-12)
    basis = value_function.bases[0]
    np.testing.assert_allclose(basis.T @ basis, np.eye(3), atol=1e-12)
    assert value_function.residual_norms[0] == pytest.approx(0.0, abs=1e-12)


def test_a_small_residual_accumulates_until_it_crosses_the_threshold():
    value_function = partial_value_function(threshold=1.0)
    state = np.array([0.6, 0.3, 0.6])
    step = StepSize(0.1, 0.0)
    growth_at = None
    for update in range(100):
        value_function.rank_adaptive_td_update(value_function.firing(state), 1, 1.0, step)
        if value_function.ranks[0] == 3:
            growth_at = update
            break
    assert growth_at is not None and growth_at > 0
    assert value_function.growths[0].residual_norm > 1.0
    np.testing.assert_allclose(value_function.singular_values()[0],
                               hosvd(value_function.to_tensor()).singular_values[0][:3], rtol=1e-8, atol=1e-10)


def test_fixed_rank_tracks_residuals_without_growing():
    value_function = partial_value_function(threshold=None)
    value_function.rank_adaptive_td_update(value_function.firing(np.array([1.0, 0.5, 0.5])), 0, 5.0, StepSize(0.5, 0.0))
    assert value_function.ranks == (2, 4, 3, 4)
    assert value_function.residual_norms[0] > 0
    assert value_function.residual_profile(0).argmax() == 2


def test_refinement_keeps_q_values_and_learning_continues(tmp_path: Path):
    rng = np.random.default_rng(4)
    q = rng.normal(size=(3, 4, 3, 4))
    value_function = ReducedValueFunction.from_reduced(hosvd(q, ranks=(2, 2, 2, 3)), PARTITIONS, ACTIONS,
                                                       growth_threshold=0.5)
    learner = FuzzyQLearner(value_function, FQLConfig(seed=1))
    for state, action, reward, next_state, terminated, truncated in transitions(rng, 50):
        learner.learn(state, action, reward, next_state, terminated=terminated, truncated=truncated)
    states = rng.uniform(-0.2, 1.2, size=(30, 3))
    before = np.array([learner.q_values(s) for s in states])
    value_function.refine(1, [0.1, 0.45])
    assert value_function.partitions[1].centres.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.45, 0.7, 1.0])
    np.testing.assert_allclose(np.array([learner.q_values(s) for s in states]), before, rtol=0, atol=1e-10)
    for basis in value_function.bases:
        np.testing.assert_allclose(basis.T @ basis, np.eye(basis.shape[1]), atol=1e-12)
    for state, action, reward, next_state, terminated, truncated in transitions(rng, 50):
        learner.learn(state, action, reward, next_state, terminated=terminated, truncated=truncated)
    restored = load_learner(save_learner(tmp_path / "reduced.npz", learner)).value_function
    assert isinstance(restored, ReducedValueFunction)
    np.testing.assert_array_equal(restored.to_tensor(), value_function.to_tensor())
    assert restored.residual_norms == value_function.residual_norms
    assert restored.growths == value_function.growths


def test_bad_use_raises():
    with pytest.raises(FuzzyQError, match="growth_threshold"):
        partial_value_function(threshold=-1.0)
    with pytest.raises(FuzzyQError, match="do not fit"):
        ReducedValueFunction(np.zeros((2, 2, 2, 2)), [np.eye(2)] * 4, PARTITIONS, ACTIONS)


def test_batched_residuals_and_growth_match_update_by_update_tracking(monkeypatch):
    from fuzzy_q_ros.reduced_learning import residuals as reduced_learning

    def run(batch):
        monkeypatch.setattr(reduced_learning, "RESIDUAL_BATCH", batch)
        value_function = partial_value_function(threshold=0.8)
        rng = np.random.default_rng(7)
        for _ in range(150):
            value_function.rank_adaptive_td_update(value_function.firing(rng.uniform(-0.1, 1.1, 3)),
                                                   int(rng.integers(4)), float(rng.normal()), StepSize(0.3, 0.0))
        return value_function

    batched, single = run(64), run(1)
    assert [(g.update, g.mode, g.rank) for g in batched.growths] == [(g.update, g.mode, g.rank) for g in single.growths]
    assert batched.growths
    np.testing.assert_allclose(batched.to_tensor(), single.to_tensor(), rtol=0, atol=1e-12)
    for mine, oracle in zip(batched.residuals, single.residuals, strict=True):
        np.testing.assert_allclose(mine, oracle, rtol=0, atol=1e-12)


def test_untracked_residuals_learn_the_same_core():
    tracked, untracked = partial_value_function(threshold=None), partial_value_function(threshold=None)
    untracked = ReducedValueFunction(untracked.core, untracked.bases, PARTITIONS, ACTIONS, track_residuals=False)
    rng = np.random.default_rng(8)
    for _ in range(50):
        state, action, td_error = rng.uniform(-0.1, 1.1, 3), int(rng.integers(4)), float(rng.normal())
        for value_function in (tracked, untracked):
            value_function.rank_adaptive_td_update(value_function.firing(state), action, td_error, StepSize(0.3, 0.0))
    np.testing.assert_array_equal(untracked.core, tracked.core)
    assert tracked.residual_norms[0] > 0
    with pytest.raises(FuzzyQError, match="not tracked"):
        _ = untracked.residual_norms
    with pytest.raises(FuzzyQError, match="track_residuals"):
        ReducedValueFunction(tracked.core, tracked.bases, PARTITIONS, ACTIONS, growth_threshold=1.0,
                             track_residuals=False)


def test_growth_stays_within_the_stored_parameter_budget():
    grown = partial_value_function(threshold=1e-3)
    room = grown.stored_parameters + grown.core.size // 2 + 3
    for budget, expected in ((room - 1, (2, 4, 3, 4)), (room, (3, 4, 3, 4))):
        value_function = ReducedValueFunction(grown.core, grown.bases, PARTITIONS, ACTIONS, growth_threshold=1e-3,
                                              max_parameters=budget)
        value_function.rank_adaptive_td_update(value_function.firing(np.array([0.8, 0.3, 0.6])), 2, 1.5,
                                               StepSize(0.2, 0.0))
        assert value_function.ranks == expected
        assert value_function.stored_parameters <= budget
    assert value_function.residual_norms[0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(FuzzyQError, match="max_parameters"):
        ReducedValueFunction(grown.core, grown.bases, PARTITIONS, ACTIONS, max_parameters=10)

def test_refinement_goes_where_the_residual_is():
    rng = np.random.default_rng(0)
    bases = [np.eye(3)[:, :1], np.eye(4)[:, :1], np.linalg.qr(rng.normal(size=(4, 4)))[0]]
    actions = RuspiniPartition.uniform(-np.pi, np.pi / 2, 4)
    value_function = ReducedValueFunction(rng.normal(size=(1, 1, 4)), bases, PARTITIONS[:2], actions)
    with pytest.raises(FuzzyQError, match="nothing says where"):
        choose_refinement(value_function)
    for _ in range(20):
        value_function.rank_adaptive_td_update(value_function.firing(np.array([0.0, 0.8])), 1, 1.0, StepSize(0.5, 0.0))
    norms = value_function.residual_norms
    assert norms[0] == pytest.approx(0.0, abs=1e-12) and norms[1] > 0
    assert choose_refinement(value_function) == (1, pytest.approx(0.85))

"""Set insertion while learning in the reduced form (paper §3.2, rule density by Method 2): Q̃ unchanged at every
state, a Ruspini partition, no SVD, visit counts interpolated, a direction of the new set's own, the budget, and the
site the greedy disagreement picks."""

import contextlib
import copy
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.core.checkpoint import save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner, StepSize
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.checkpoints import load_learner
from fuzzy_q_ros.navigation.defaults import DEFAULT_RANKS
from fuzzy_q_ros.navigation.designs import DESIGNS
from fuzzy_q_ros.navigation.evaluation import evaluate
from fuzzy_q_ros.navigation.trained_task import design_of
from fuzzy_q_ros.reduced_learning.insertion import choose_insertion
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction

ACTIONS = RuspiniPartition.uniform(-np.pi, np.pi / 2, 4)
DECAYING = StepSize(0.3, 0.5)

coordinate = st.floats(-5, 5, allow_nan=False).map(lambda x: round(x, 2))


@st.composite
def learned_value_function(draw):
    """A reduced value function of 2-3 state modes at random ranks and residual kinds, on polynomial bases or on a
    coarser partition's embedded ones (with its update metrics), after 40 random updates."""
    modes = draw(st.integers(2, 3))
    centres = [sorted(draw(st.sets(coordinate, min_size=2, max_size=4))) for _ in range(modes)]
    partitions = [RuspiniPartition(c) for c in centres]
    embedded = draw(st.booleans())
    ranks = [draw(st.integers(1, 2 if embedded else len(c))) for c in centres] + [draw(st.integers(1, ACTIONS.size))]
    residuals = draw(st.sampled_from(["exact", "sketch", "none"]))
    options = {"exact": {}, "sketch": {"residual_sketch": 4}, "none": {"track_residuals": False}}[residuals]
    if embedded:
        options["coarse"] = [*(RuspiniPartition([c[0], c[-1]]) for c in centres), ACTIONS]
    value_function = ReducedValueFunction.from_scratch(partitions, ACTIONS, ranks, **options)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    for _ in range(40):
        firing = value_function.firing(rng.uniform(-6, 6, modes))
        action = int(rng.integers(ACTIONS.size))
        value_function.visit(firing, action)
        value_function.rank_adaptive_td_update(firing, action, float(rng.normal()), DECAYING)
    mode = draw(st.integers(0, modes - 1))
    centre = draw(coordinate.filter(lambda c: c not in centres[mode]))
    return value_function, mode, centre, rng


def q_table(value_function, states):
    return np.array([value_function.q_values(value_function.firing(state)) for state in states])


def step_estimates(value_function, states):
    estimates = []
    for state in states:
        firing = value_function.firing(state)
        estimates.append([value_function.visit_counts.estimate(firing.lower, firing.upper_weights, action)
                          for action in range(ACTIONS.size)])
    return np.array(estimates)


@contextlib.contextmanager
def no_decomposition():
    """Every SVD and eigendecomposition numpy and scipy offer (HOSVD's eigh among them) raises inside."""

    def refuse(*_args, **_kwargs):
        raise AssertionError("set insertion called an SVD or an eigendecomposition")

    with pytest.MonkeyPatch.context() as patch:
        for module, name in ((np.linalg, "svd"), (np.linalg, "eigh"), (np.linalg, "eig"), (np.linalg, "eigvalsh"),
                             (scipy.linalg, "svd"), (scipy.linalg, "eigh"), (scipy.linalg, "eig")):
            patch.setattr(module, name, refuse)
        yield


@settings(max_examples=60, deadline=None)
@given(learned_value_function())
def test_an_inserted_set_keeps_q_and_the_step_sizes_at_every_state_without_an_svd(problem):
    value_function, mode, centre, rng = problem
    modes = len(value_function.partitions)
    old = value_function.partitions[mode].centres.copy()
    states = rng.uniform(-7, 7, (40, modes))
    states[:8, mode] = np.resize(old, 8)
    states[8:10, mode] = centre
    q_before, steps_before = q_table(value_function, states), step_estimates(value_function, states)
    counts_before = value_function.visit_counts.counts[mode].copy()
    ranks, stored, cost = value_function.ranks, value_function.stored_parameters, value_function.insertion_cost(mode)
    with no_decomposition():
        value_function.insert_set(mode, centre)
    scale = max(1.0, np.abs(q_before).max())
    np.testing.assert_allclose(q_table(value_function, states), q_before, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(step_estimates(value_function, states), steps_before, rtol=1e-10, atol=1e-12)
    refined = value_function.partitions[mode]
    assert refined.centres.tolist() == sorted([*old.tolist(), centre])
    memberships = refined.memberships(states[:, mode])
    assert np.all(memberships >= 0) and np.all(np.count_nonzero(memberships, axis=1) <= 2)
    np.testing.assert_allclose(memberships.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(refined.memberships(refined.centres), np.eye(refined.size))
    new = int(np.searchsorted(refined.centres, centre))
    counts = value_function.visit_counts.counts[mode]
    expected = RuspiniPartition(old).memberships(centre) @ counts_before
    assert counts[new] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(np.delete(counts, new), counts_before, rtol=0, atol=1e-12)
    if expected > 0:
        assert counts[new] > 0, "a set in a visited region inherits its visits"
    basis = value_function.bases[mode]
    np.testing.assert_allclose(basis.T @ basis, np.eye(basis.shape[1]), rtol=0, atol=1e-12)
    own = np.eye(refined.size)[new]
    assert np.linalg.norm(own - basis @ (basis.T @ own)) < 1e-10, "the new set has a direction of its own"
    assert value_function.ranks == tuple(r + (k == mode) for k, r in enumerate(ranks))
    assert value_function.stored_parameters == stored + cost


@settings(max_examples=25, deadline=None)
@given(learned_value_function())
def test_an_update_at_the_new_centre_moves_q_there_more_than_interpolated_rows_alone(problem):
    """The interpolated rows keep the coarse function class, whose projection of the new set's membership is
    shorter than 1; with its own direction the update at its centre is the full one along that mode."""
    value_function, mode, centre, rng = problem
    interpolated_only = copy.deepcopy(value_function)
    value_function.insert_set(mode, centre)
    interpolated_only.refine(mode, [centre])
    state = rng.uniform(-5, 5, len(value_function.partitions))
    state[mode] = centre
    moved = []
    for learner in (value_function, interpolated_only):
        before = learner.q_values(learner.firing(state))[1]
        learner.rank_adaptive_td_update(learner.firing(state), 1, 1.0, StepSize(0.5, 0.0))
        moved.append(learner.q_values(learner.firing(state))[1] - before)
    assert moved[0] > moved[1] + 1e-9
    if value_function.track_residuals and value_function.sketch is None:
        projected = value_function.bases[mode].T @ value_function.residuals[mode]
        np.testing.assert_allclose(projected, 0.0, atol=1e-10)


def test_the_cost_is_what_the_rule_base_grows_by_and_the_budget_refuses_more():
    partitions = [RuspiniPartition([0.0, 1.0, 2.0]), RuspiniPartition([0.0, 0.5, 1.0, 1.5])]
    value_function = ReducedValueFunction.from_scratch(partitions, ACTIONS, (2, 3, 2), track_residuals=False)
    stored = value_function.stored_parameters
    # r_0 = 2: the interpolated row (2), the new column (3 + 1 sets), the core slice (3 * 2)
    assert value_function.insertion_cost(0) == 2 + 4 + 6
    value_function.insert_set(0, 0.5)
    assert value_function.stored_parameters == stored + 12
    assert value_function.shape == (4, 4, 4) and value_function.ranks == (3, 3, 2)
    tight = ReducedValueFunction(value_function.core, value_function.bases, value_function.partitions, ACTIONS,
                                 track_residuals=False, max_parameters=value_function.stored_parameters + 10)
    with pytest.raises(FuzzyQError, match="needs 14 more stored parameters"):  # 3 + (4 + 1) + 3 * 2
        tight.insert_set(1, 0.25)
    with pytest.raises(FuzzyQError, match="repeat"):
        value_function.insert_set(1, 0.5)
    with pytest.raises(FuzzyQError, match="not a state dimension"):
        value_function.insert_set(2, 0.3)


def test_the_site_is_the_midpoint_where_the_greedy_action_changes_and_within_the_budget():
    """Action 2 is greedy for x_0 >= 2 and action 0 below, whatever x_1: mode 0's interval [1, 2] disagrees on
    every probe, its other intervals and mode 1 never."""
    partitions = [RuspiniPartition([0.0, 1.0, 2.0, 3.0]), RuspiniPartition([0.0, 1.0, 2.0])]
    q = np.zeros((4, 3, ACTIONS.size))
    q[:2, :, 0] = 1.0
    q[2:, :, 2] = 1.0
    bases = [np.eye(4), np.eye(3), np.eye(ACTIONS.size)]
    value_function = ReducedValueFunction(q, bases, partitions, ACTIONS, track_residuals=False)
    site = choose_insertion(value_function)
    assert (site.mode, site.centre) == (0, 1.5)
    assert site.score == pytest.approx(1.0 / 3.0), "every probe disagrees, on one of three equally visited intervals"
    firing = value_function.firing(np.array([1.2, 0.0]))
    for _ in range(30):
        value_function.visit(firing, 0)
    assert choose_insertion(value_function).score == pytest.approx(0.5 * (0.8 + 0.2) * 1.0), "visits weigh it"
    with pytest.raises(FuzzyQError, match="fits the budget"):
        choose_insertion(value_function, budget=value_function.stored_parameters + 3)
    flat = ReducedValueFunction(np.zeros_like(q), bases, partitions, ACTIONS, track_residuals=False)
    with pytest.raises(FuzzyQError, match="nothing says where"):
        choose_insertion(flat)


@given(st.floats(0.01, 0.99))
@settings(max_examples=20, deadline=None)
def test_a_set_between_two_centres_inherits_their_interpolated_visits(t):
    assume(round(t, 6) not in (0.0, 1.0))
    partitions = [RuspiniPartition([0.0, 1.0, 3.0]), RuspiniPartition([0.0, 1.0])]
    value_function = ReducedValueFunction.from_scratch(partitions, ACTIONS, (3, 2, 2), track_residuals=False)
    for state, times in (((0.5, 0.0), 10), ((1.0, 1.0), 4), ((2.5, 0.5), 6)):
        for _ in range(times):
            value_function.visit(value_function.firing(np.array(state)), 0)
    before = value_function.visit_counts.counts[0].copy()
    centre = 1.0 + 2.0 * t
    value_function.insert_set(0, centre)
    counts = value_function.visit_counts.counts[0]
    assert counts[2] == pytest.approx((1 - t) * before[1] + t * before[2], rel=1e-12)
    assert value_function.visit_counts.total == 20


def test_a_refined_rule_base_acts_on_its_design_states_and_is_evaluated_from_its_checkpoint(tmp_path: Path):
    design = DESIGNS["default"]
    value_function = ReducedValueFunction.from_scratch(design.partitions(), RuspiniPartition(design.action_angles),
                                                       DEFAULT_RANKS, track_residuals=False)
    value_function.insert_set(1, 0.95)
    assert not design.matches(value_function) and design.refined_by(value_function)
    learner = load_learner(save_learner(tmp_path / "refined.npz", FuzzyQLearner(value_function, FQLConfig(seed=0))))
    assert learner.value_function.partitions[1].centres.tolist() == [0.0, 0.4, 0.95, 1.5]
    assert design_of(learner.value_function) == design
    assert evaluate(learner, 2, 9_000_000).episodes == 2
    coarser = ReducedValueFunction.from_scratch(
        [RuspiniPartition([0.0, 1.5]), *design.partitions()[1:]], RuspiniPartition(design.action_angles),
        (1, *DEFAULT_RANKS[1:]), track_residuals=False)
    assert not design.refined_by(coarser), "a set of the design missing"
    with pytest.raises(FuzzyQError, match="do not match the state design"):
        NavigationAgent(FuzzyQLearner(coarser, FQLConfig(seed=0)), design, learn=False)

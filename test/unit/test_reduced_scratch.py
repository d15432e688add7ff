"""Learning in the reduced form from scratch (paper §3.2, §4): at full ranks it is full learning, exactly; on a
dense design it never allocates the full tensor."""

from __future__ import annotations

import itertools
import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
from fuzzy_q_ros.reduced_learning.scratch import embedded_basis, polynomial_basis

SMALL = StateDesign(sectors=2, clearance_centres=(0.0, 0.4, 1.5), distance_centres=(0.0, 1.0, 3.0), memory=False,
                    actions=4)
CONSTANT = FQLConfig(step_size=0.3, step_size_schedule="constant", discount=0.9, seed=5)


@given(st.lists(st.floats(-5, 5), min_size=1, max_size=12, unique=True), st.data())
@settings(max_examples=50, deadline=None)
def test_polynomial_bases_are_orthonormal_and_start_with_the_constant(points: list[float], data: st.DataObject) -> None:
    centres = np.sort(np.array(points))
    rank = data.draw(st.integers(1, centres.size))
    basis = polynomial_basis(centres, rank)
    assert basis.shape == (centres.size, rank)
    np.testing.assert_allclose(basis.T @ basis, np.eye(rank), atol=1e-9)
    np.testing.assert_allclose(basis[:, 0], np.full(centres.size, 1 / math.sqrt(centres.size)), atol=1e-9)


def test_from_scratch_at_full_ranks_learns_exactly_what_the_full_rule_base_learns() -> None:
    partitions, actions = SMALL.partitions(), RuspiniPartition(SMALL.action_angles)
    full = FuzzyQLearner(SMALL.rule_base(), CONSTANT)
    scratch = ReducedValueFunction.from_scratch(partitions, actions, [p.size for p in partitions] + [actions.size])
    reduced = FuzzyQLearner(scratch, CONSTANT)
    assert np.all(scratch.to_tensor() == 0.0)
    rng = np.random.default_rng(0)
    states = rng.uniform([0, 0, 0], [1.5, 1.5, 3.0], (400, 3))
    for state, following, action, reward in zip(states[:-1], states[1:], rng.integers(4, size=399),
                                                rng.normal(size=399), strict=True):
        full.learn(state, int(action), float(reward), following, terminated=False)
        reduced.learn(state, int(action), float(reward), following, terminated=False)
    np.testing.assert_allclose(scratch.to_tensor(), full.value_function.q, atol=1e-10)
    assert np.abs(full.value_function.q).max() > 0.1, "it learned something"


@pytest.mark.slow
def test_a_dense_design_learns_without_the_full_tensor() -> None:
    dense = StateDesign(sectors=12, clearance_centres=(0.0, 0.2, 0.4, 0.8, 1.5), distance_centres=(0.0, 0.3, 0.6,
                        1.0, 2.0, 3.0), memory_centres=tuple(np.linspace(-math.pi, math.pi, 8)), actions=16)
    partitions, actions = dense.partitions(), RuspiniPartition(dense.action_angles)
    consequents = math.prod(p.size for p in partitions) * actions.size
    assert consequents >= 10**10, "a full rule base of this design would not fit in memory"
    tracemalloc.start()
    try:
        value_function = ReducedValueFunction.from_scratch(partitions, actions, (2,) * 12 + (2, 2, 4),
                                                           growth_threshold=5e-4, max_parameters=200_000)
        learner = FuzzyQLearner(value_function, CONSTANT)
        rng = np.random.default_rng(1)
        low, high = np.r_[[0.0] * 12, 0.0, -math.pi], np.r_[[1.5] * 12, 3.0, math.pi]
        states = rng.uniform(low, high, (120, 14))
        for state, following in itertools.pairwise(states):
            learner.learn(state, int(rng.integers(16)), float(rng.normal()), following, terminated=False)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert value_function.growths, "the residuals grew some ranks"
    full_gib = 8 * consequents / 2**30
    assert peak < 300 * 2**20, f"peak {peak / 2**20:.0f} MiB while the full tensor would take {full_gib:.0f} GiB"
    assert value_function.stored_parameters <= 200_000


@given(st.lists(st.floats(-3, 3), min_size=2, max_size=6, unique=True), st.lists(st.floats(-3, 3), max_size=6),
       st.lists(st.floats(-4, 4), min_size=1, max_size=20), st.data())
@settings(max_examples=60, deadline=None)
def test_an_embedded_basis_spans_the_coarse_rule_bases_inside_the_fine_partition(
        coarse_points: list[float], extra: list[float], states: list[float], data: st.DataObject) -> None:
    coarse = RuspiniPartition(sorted(coarse_points))
    fine_centres = np.unique(np.r_[coarse_points, extra])
    assume(np.min(np.diff(fine_centres)) > 1e-3)
    fine = RuspiniPartition(fine_centres)
    rank = data.draw(st.integers(1, coarse.size))
    basis = embedded_basis(fine, coarse, rank)
    np.testing.assert_allclose(basis.T @ basis, np.eye(rank), atol=1e-9)
    core = np.array(data.draw(st.lists(st.floats(-5, 5), min_size=rank, max_size=rank)))
    x = np.array(states)
    coarse_values = coarse.memberships(x) @ (polynomial_basis(coarse.centres, rank) @ core)
    fine_consequents = coarse.memberships(fine.centres) @ (polynomial_basis(coarse.centres, rank) @ core)
    np.testing.assert_allclose(fine.memberships(x) @ fine_consequents, coarse_values, atol=1e-9)
    inside = basis @ (basis.T @ fine_consequents)
    np.testing.assert_allclose(inside, fine_consequents, atol=1e-8, err_msg="the embedded coarse rule base lies "
                               "in the span of the basis")


def test_a_dense_learner_on_coarse_bases_learns_exactly_what_the_coarse_learner_learns() -> None:
    fine = StateDesign(sectors=2, clearance_centres=(0.0, 0.2, 0.4, 0.8, 1.5), distance_centres=(0.0, 0.5, 1.0, 3.0),
                       memory=False, actions=8)
    partitions, actions = fine.partitions(), RuspiniPartition(fine.action_angles)
    coarse = [*SMALL.partitions(), RuspiniPartition(SMALL.action_angles)]
    ranks = (2, 3, 2, 3)
    dense = ReducedValueFunction.from_scratch(partitions, actions, ranks, coarse=coarse)
    reference = ReducedValueFunction.from_scratch(coarse[:-1], coarse[-1], ranks)
    learners = [FuzzyQLearner(dense, CONSTANT), FuzzyQLearner(reference, CONSTANT)]
    rng = np.random.default_rng(3)
    states = rng.uniform([0, 0, 0], [1.5, 1.5, 3.0], (300, 3))
    for state, following in itertools.pairwise(states):
        coarse_action = int(rng.integers(4))
        reward = float(rng.normal())
        learners[0].learn(state, 2 * coarse_action, reward, following, terminated=False)
        learners[1].learn(state, coarse_action, reward, following, terminated=False)
    probes = rng.uniform([0, 0, 0], [1.5, 1.5, 3.0], (50, 3))
    ours = np.array([dense.q_values(dense.firing(p))[::2] for p in probes])
    theirs = np.array([reference.q_values(reference.firing(p)) for p in probes])
    assert np.abs(theirs).max() > 0.1, "it learned something"
    np.testing.assert_allclose(ours, theirs, atol=1e-9, err_msg="the coarse learner, held in the fine partition")
    with pytest.raises(FuzzyQError, match="one partition per mode"):
        ReducedValueFunction.from_scratch(partitions, actions, ranks, coarse=coarse[:-1])

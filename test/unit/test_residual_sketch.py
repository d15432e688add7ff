"""Sketched residuals (fuzzy_q_ros.reduced_learning.sketch) against the exact accumulators as the oracle: Y_n = R_n Ω_n
exactly, the norm estimates close for a wide sketch, growth that leaves Q̃ unchanged and keeps the bases
orthonormal, checkpoints that resume the same run."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.core.checkpoint import load_learner, save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
from fuzzy_q_ros.reduction.tensor import multi_mode_product

DESIGN = StateDesign(sectors=3, clearance_centres=(0.0, 0.2, 0.4, 0.8, 1.5), distance_centres=(0.0, 1.0, 2.0, 3.0),
                     memory=False, actions=8)
RANKS = (2, 2, 3, 2, 3)
CONFIG = FQLConfig(step_size=0.3, step_size_schedule="constant", discount=0.9, seed=5)
LOW, HIGH = np.array([0.0, 0.0, 0.0, 0.0]), np.array([1.5, 1.5, 1.5, 3.0])


def make(**options: object) -> ReducedValueFunction:
    return ReducedValueFunction.from_scratch(DESIGN.partitions(), RuspiniPartition(DESIGN.action_angles), RANKS,
                                             **options)


def learn(value_functions: list[ReducedValueFunction], seed: int, steps: int) -> list[FuzzyQLearner]:
    learners = [FuzzyQLearner(vf, CONFIG) for vf in value_functions]
    rng = np.random.default_rng(seed)
    states = rng.uniform(LOW, HIGH, (steps + 1, 4))
    for state, following in itertools.pairwise(states):
        action, reward = int(rng.integers(DESIGN.actions)), float(rng.normal())
        for learner in learners:
            learner.learn(state, action, reward, following, terminated=False)
    return learners


def khatri_rao(tests: list[np.ndarray]) -> np.ndarray:
    """(∏ r_k, p): column j is the Kronecker product of the tests' columns j, first mode slowest."""
    product = np.ones((1, tests[0].shape[1]))
    for test in tests:
        product = np.einsum("ip,jp->ijp", product, test).reshape(-1, test.shape[1])
    return product


@given(st.integers(0, 10_000), st.integers(1, 12))
@settings(max_examples=15, deadline=None)
def test_each_sketch_is_the_exact_residual_times_its_khatri_rao_test_matrix(seed: int, width: int) -> None:
    exact, sketched = make(), make(residual_sketch=width, sketch_seed=seed)
    learn([exact, sketched], seed, 60)
    np.testing.assert_array_equal(exact.core, sketched.core)
    for mode, residual in enumerate(exact.residuals):
        others = [test for k, test in enumerate(sketched.sketch.tests) if k != mode]
        np.testing.assert_allclose(sketched.sketch.sketches[mode], residual @ khatri_rao(others), atol=1e-10)


def test_a_wide_sketch_estimates_the_norms_and_profiles() -> None:
    exact, sketched = make(), make(residual_sketch=512, sketch_seed=3)
    learn([exact, sketched], 1, 300)
    np.testing.assert_allclose(sketched.residual_norms, exact.residual_norms, rtol=0.1)
    for mode in range(len(RANKS)):
        profile, estimate = exact.residual_profile(mode), sketched.residual_profile(mode)
        np.testing.assert_allclose(estimate, profile, rtol=0.3, atol=0.1 * profile.max())


def test_sketched_growth_adds_nothing_to_q_and_keeps_the_bases_orthonormal_within_the_budget() -> None:
    value_function = make(residual_sketch=16, growth_threshold=0.05, max_parameters=2_000)
    learner = FuzzyQLearner(value_function, CONFIG)
    rng = np.random.default_rng(4)
    states = rng.uniform(LOW, HIGH, (401, 4))
    grown_steps = 0
    for state, following in itertools.pairwise(states):
        ranks, bases, before = value_function.ranks, list(value_function.bases), value_function.to_tensor()
        learner.learn(state, int(rng.integers(DESIGN.actions)), float(rng.normal()), following, terminated=False)
        if value_function.ranks != ranks:
            grown_steps += 1
            change = value_function.to_tensor() - before
            inside = multi_mode_product(multi_mode_product(change, [b.T for b in bases]), bases)
            np.testing.assert_allclose(inside, change, atol=1e-12, err_msg="the step changed Q̃ only by its own "
                                       "update, inside the old span: the new directions start at zero")
    assert grown_steps and value_function.growths, "the sketched residuals grew some ranks"
    for basis in value_function.bases:
        np.testing.assert_allclose(basis.T @ basis, np.eye(basis.shape[1]), atol=1e-10)
    assert value_function.stored_parameters <= 2_000


def test_a_sketched_checkpoint_resumes_the_same_run(tmp_path: Path) -> None:
    value_function = make(residual_sketch=8, growth_threshold=0.05, max_parameters=5_000)
    learner = learn([value_function], 2, 150)[0]
    path = tmp_path / "sketched.npz"
    save_learner(path, learner)
    resumed = load_learner(path)
    np.testing.assert_array_equal(resumed.value_function.sketch.sketches[0], value_function.sketch.sketches[0])
    rng = np.random.default_rng(9)
    states = rng.uniform(LOW, HIGH, (101, 4))
    for state, following in itertools.pairwise(states):
        action, reward = int(rng.integers(DESIGN.actions)), float(rng.normal())
        learner.learn(state, action, reward, following, terminated=False)
        resumed.learn(state, action, reward, following, terminated=False)
    assert resumed.value_function.ranks == value_function.ranks
    np.testing.assert_allclose(resumed.value_function.core, value_function.core, atol=1e-12)


def test_bad_sketch_options_raise() -> None:
    with pytest.raises(FuzzyQError, match="residual_sketch"):
        make(residual_sketch=-1)
    with pytest.raises(FuzzyQError, match="residual_sketch"):
        make(residual_sketch=4, track_residuals=False)
    with pytest.raises(FuzzyQError, match="sketched"):
        _ = make(residual_sketch=4).residuals

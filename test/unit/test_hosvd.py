"""HOSVD (Method 1): TensorLy as the oracle, recovered multilinear ranks, the Remark 2 bound, reduced inference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import tensorly as tl
from hypothesis import given, settings
from hypothesis import strategies as st
from tensorly.decomposition import tucker

from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.hosvd import ZERO_RTOL, hosvd, ranks_for_tolerance, reduce_factored
from fuzzy_q_ros.reduction.tensor import GRAM_BLOCK_ELEMENTS, mode_gram, mode_grams, multi_mode_product, unfold


def low_rank_tensor(rng: np.random.Generator, shape: tuple[int, ...], ranks: tuple[int, ...]) -> np.ndarray:
    """A tensor whose n-mode unfoldings have rank exactly ranks[n] (random core and full-column-rank factors)."""
    core = rng.standard_normal(ranks)
    factors = [rng.standard_normal((size, rank)) for size, rank in zip(shape, ranks, strict=True)]
    return multi_mode_product(core, factors)


def learned_like(rng: np.random.Generator, sizes: tuple[int, ...], actions: int) -> np.ndarray:
    """Consequents of a smooth value over a grid of states in [0, 1]^N for each action, plus a little noise."""
    grids = np.meshgrid(*[np.linspace(0.0, 1.0, s) for s in sizes], indexing="ij")
    headings = np.linspace(-np.pi, np.pi, actions, endpoint=False)
    distance = sum(g for g in grids) / len(grids)
    value = np.stack([np.cos(h - 2.0 * grids[0]) * (1.0 - distance) for h in headings], axis=-1)
    return value + 0.01 * rng.standard_normal(value.shape)


def tensorly_error(tensor: np.ndarray, ranks: tuple[int, ...]) -> float:
    core, factors = tucker(tl.tensor(tensor), rank=list(ranks), n_iter_max=0)
    return float(np.linalg.norm(tensor - tl.tucker_to_tensor((core, factors))))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_reconstruction_error_as_tensorly_on_random_tensors(seed: int) -> None:
    rng = np.random.default_rng(seed)
    tensor = rng.standard_normal((4, 3, 5, 6))
    ranks = (2, 2, 3, 4)
    reduced = hosvd(tensor, ranks=ranks)
    ours = float(np.linalg.norm(tensor - reduced.to_tensor()))
    reference = tensorly_error(tensor, ranks)
    assert abs(ours - reference) <= 1e-8 * np.linalg.norm(tensor)
    assert abs(reduced.frobenius_error - ours) <= 1e-8 * np.linalg.norm(tensor)
    assert ours <= reduced.error_bound


def test_same_reconstruction_error_as_tensorly_on_a_learned_like_rule_base() -> None:
    rng = np.random.default_rng(3)
    tensor = learned_like(rng, (3, 3, 3, 3, 3), 8)
    for ranks in [(2, 2, 2, 2, 2, 4), (1, 2, 3, 1, 2, 8), (3, 3, 3, 3, 3, 2)]:
        reduced = hosvd(tensor, ranks=ranks)
        ours = float(np.linalg.norm(tensor - reduced.to_tensor()))
        assert abs(ours - tensorly_error(tensor, ranks)) <= 1e-8 * np.linalg.norm(tensor)


def test_singular_values_match_numpy_svd_of_every_unfolding() -> None:
    rng = np.random.default_rng(4)
    tensor = low_rank_tensor(rng, (6, 5, 7, 4), (3, 2, 4, 2)) * 1e3
    reduced = hosvd(tensor, ranks=(3, 2, 4, 2))
    for mode, values in enumerate(reduced.singular_values):
        reference = np.linalg.svd(unfold(tensor, mode), compute_uv=False)
        np.testing.assert_allclose(values[: reference.size], reference, rtol=0, atol=1e-11 * reference[0])
        assert values.shape == (tensor.shape[mode],)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.lists(st.integers(1, 9), min_size=1, max_size=6), st.data())
def test_mode_gram_is_the_gram_matrix_of_the_unfolding(seed: int, shape: list[int], data: st.DataObject) -> None:
    tensor = np.random.default_rng(seed).standard_normal(shape)
    mode = data.draw(st.integers(0, len(shape) - 1))
    wide = unfold(tensor, mode)
    np.testing.assert_allclose(mode_gram(tensor, mode), wide @ wide.T, rtol=1e-12, atol=1e-12 * np.sum(tensor**2))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.lists(st.integers(1, 6), min_size=1, max_size=7))
def test_mode_grams_of_grouped_modes_are_those_of_each_unfolding(seed: int, shape: list[int]) -> None:
    tensor = np.random.default_rng(seed).standard_normal(shape)
    grams = mode_grams(tensor)
    assert len(grams) == len(shape)
    for mode, gram in enumerate(grams):
        wide = unfold(tensor, mode)
        np.testing.assert_allclose(gram, wide @ wide.T, rtol=1e-12, atol=1e-12 * np.sum(tensor**2))


def test_mode_grams_take_any_number_of_singleton_modes() -> None:
    tensor = np.random.default_rng(9).standard_normal((1,) * 15 + (3, 2) + (1,) * 14)
    for mode, gram in enumerate(mode_grams(tensor)):
        wide = unfold(tensor, mode)
        np.testing.assert_allclose(gram, wide @ wide.T, rtol=1e-12)


def test_mode_gram_sums_every_block_of_a_tensor_larger_than_one_block() -> None:
    tensor = np.random.default_rng(8).standard_normal((3 * GRAM_BLOCK_ELEMENTS // 40 + 7, 5, 8))
    wide = unfold(tensor, 1)
    np.testing.assert_allclose(mode_gram(tensor, 1), wide @ wide.T, rtol=1e-12)


def test_singular_values_spanning_twelve_decades_match_numpy_svd() -> None:
    rng = np.random.default_rng(5)
    shape = (7, 6, 5, 8)
    bases = [np.linalg.qr(rng.standard_normal((size, size)))[0] for size in shape]
    core = rng.standard_normal(shape) * np.logspace(0, -12, shape[0])[:, None, None, None]
    tensor = multi_mode_product(core, bases)
    reduced = hosvd(tensor)
    for mode, values in enumerate(reduced.singular_values):
        reference = np.linalg.svd(unfold(tensor, mode), compute_uv=False)
        np.testing.assert_allclose(values, reference, rtol=0, atol=1e-13 * reference[0])
    assert reduced.singular_values[0][-1] < 1e-10 * reduced.singular_values[0][0]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.lists(st.integers(1, 4), min_size=3, max_size=6))
def test_exact_reduction_recovers_known_multilinear_ranks(seed: int, ranks: list[int]) -> None:
    rng = np.random.default_rng(seed)
    shape = tuple(r + int(rng.integers(0, 3)) for r in ranks)
    # a rank r_n is only attainable when r_n <= the product of the other ranks
    ranks = [min(r, math.prod(ranks) // r) for r in ranks]
    tensor = low_rank_tensor(rng, shape, tuple(ranks))
    reduced = hosvd(tensor)
    assert reduced.ranks == tuple(ranks)
    assert np.max(np.abs(reduced.to_tensor() - tensor)) <= 1e-10 * max(1.0, np.linalg.norm(tensor))
    assert reduced.error_bound <= ZERO_RTOL * np.linalg.norm(tensor) * math.sqrt(sum(shape))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(3, 10), st.data())
def test_remark2_bound_holds_for_random_tensors_of_order_3_to_10(seed: int, order: int, data: st.DataObject) -> None:
    rng = np.random.default_rng(seed)
    shape = tuple(int(s) for s in rng.integers(2, 4 if order > 6 else 5, size=order))
    tensor = rng.standard_normal(shape) * rng.uniform(0.1, 10.0)
    ranks = tuple(data.draw(st.integers(1, s)) for s in shape)
    reduced = hosvd(tensor, ranks=ranks)
    difference = tensor - reduced.to_tensor()
    frobenius = float(np.linalg.norm(difference))
    slack = 1e-12 * np.linalg.norm(tensor)
    assert float(np.max(np.abs(difference))) <= frobenius + slack
    assert frobenius <= reduced.error_bound + slack
    assert abs(reduced.frobenius_error - frobenius) <= 1e-7 * np.linalg.norm(tensor)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 3.0))
def test_tolerance_truncation_meets_the_tolerance(seed: int, tol: float) -> None:
    rng = np.random.default_rng(seed)
    tensor = learned_like(rng, (3, 4, 3), 5) * 3.0
    reduced = hosvd(tensor, tol=tol)
    assert reduced.error_bound <= tol
    assert float(np.max(np.abs(tensor - reduced.to_tensor()))) <= tol + 1e-12
    # discarding one more singular value (the smallest kept one beyond the first) would break the tolerance
    smallest = [(float(v[r - 1]), n) for n, (v, r) in enumerate(zip(reduced.singular_values, reduced.ranks,
                                                                    strict=True)) if r > 1]
    if smallest:
        value, _ = min(smallest)
        assert math.hypot(reduced.error_bound, value) > tol


def test_ranks_for_tolerance_discards_the_smallest_values_first() -> None:
    values = (np.array([5.0, 0.3, 0.1]), np.array([4.0, 0.2]))
    assert ranks_for_tolerance(values, 0.0) == (3, 2)
    assert ranks_for_tolerance(values, 0.1) == (2, 2)
    assert ranks_for_tolerance(values, math.hypot(0.1, 0.2)) == (2, 1)
    assert ranks_for_tolerance(values, 100.0) == (1, 1)


def test_function_error_bound_holds_over_the_grid_and_random_states() -> None:
    rng = np.random.default_rng(5)
    sizes = (3, 4, 3, 5)
    tensor = learned_like(rng, sizes, 6)
    reduced = hosvd(tensor, ranks=(2, 2, 2, 2, 3))
    full = reduced.to_tensor()
    grid_error = float(np.max(np.abs(tensor - full)))
    centres = [np.linspace(0.0, 1.0, s) for s in sizes]
    states = rng.uniform(0.0, 1.0, size=(500, len(sizes)))
    indices, weights = sparse_memberships(centres, states)
    dense = [dense_memberships(c, states[:, n]) for n, c in enumerate(centres)]
    exact = full_inference(tensor, dense)
    approximate = reduced.q_values_sparse(indices, weights)
    state_error = float(np.max(np.abs(exact - approximate)))
    assert state_error <= grid_error + 1e-12 <= reduced.error_bound
    np.testing.assert_allclose(reduced.q_values_dense(dense), approximate, atol=1e-12)


def test_exact_reduction_reproduces_full_inference() -> None:
    rng = np.random.default_rng(6)
    sizes = (3, 3, 4)
    tensor = low_rank_tensor(rng, (*sizes, 8), (2, 3, 2, 4))
    reduced = hosvd(tensor)
    assert reduced.ranks == (2, 3, 2, 4)
    centres = [np.linspace(-1.0, 2.0, s) for s in sizes]
    states = rng.uniform(-1.5, 2.5, size=(200, 3))
    indices, weights = sparse_memberships(centres, states)
    dense = [dense_memberships(c, states[:, n]) for n, c in enumerate(centres)]
    expected = full_inference(tensor, dense)
    np.testing.assert_allclose(reduced.q_values_sparse(indices, weights), expected, rtol=0, atol=1e-10)
    for b in range(5):
        np.testing.assert_allclose(reduced.q_values_sparse(indices[b], weights[b]), expected[b], rtol=0, atol=1e-10)
        single = [m[b] for m in dense]
        np.testing.assert_allclose(reduced.q_values_dense(single), expected[b], rtol=0, atol=1e-10)


def test_stored_parameters_and_reduced_memberships() -> None:
    rng = np.random.default_rng(7)
    reduced = hosvd(rng.standard_normal((5, 4, 3)), ranks=(2, 3, 1))
    assert reduced.n_parameters == 2 * 3 * 1 + 5 * 2 + 4 * 3 + 3 * 1
    m = np.array([0.0, 0.25, 0.75, 0.0, 0.0])
    np.testing.assert_allclose(reduced.reduced_memberships(0, m), reduced.bases[0].T @ m)
    for basis in reduced.bases:
        np.testing.assert_allclose(basis.T @ basis, np.eye(basis.shape[1]), atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"ranks": (4, 2, 2)}, "rank 4 of mode 0"),
        ({"ranks": (0, 2, 2)}, "rank 0 of mode 0"),
        ({"ranks": (2, 2)}, "got 2 ranks"),
        ({"ranks": (2.0, 2, 2)}, "must be an integer"),
        ({"tol": -0.1}, "tol must be"),
        ({"tol": float("nan")}, "tol must be"),
        ({"tol": 0.1, "ranks": (1, 1, 1)}, "either ranks or tol"),
        ({"zero_rtol": -1.0}, "zero_rtol"),
    ],
)
def test_bad_parameters_raise(kwargs: dict, message: str) -> None:
    with pytest.raises(FuzzyQError, match=message):
        hosvd(np.ones((3, 3, 3)), **kwargs)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_tensor_raises(bad: float) -> None:
    tensor = np.ones((3, 2, 2))
    tensor[1, 0, 1] = bad
    with pytest.raises(FuzzyQError, match="non-finite"):
        hosvd(tensor)


def test_empty_or_non_numeric_tensor_raises() -> None:
    with pytest.raises(FuzzyQError, match="empty"):
        hosvd(np.ones((3, 0, 2)))
    with pytest.raises(FuzzyQError, match="numeric"):
        hosvd(np.array([["a", "b"]]))


def sparse_memberships(centres: list[np.ndarray], states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two-per-dimension Ruspini memberships of states (B, N): indices and weights (B, N, 2), written independently."""
    indices = np.empty((*states.shape, 2), dtype=np.int64)
    weights = np.empty((*states.shape, 2))
    for n, c in enumerate(centres):
        x = np.clip(states[:, n], c[0], c[-1])
        low = np.clip(np.searchsorted(c, x, side="right") - 1, 0, c.size - 2)
        t = (x - c[low]) / (c[low + 1] - c[low])
        indices[:, n] = np.stack([low, low + 1], axis=-1)
        weights[:, n] = np.stack([1.0 - t, t], axis=-1)
    return indices, weights


def dense_memberships(centres: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Triangular memberships (B, I) by interpolation of the identity (an independent formula)."""
    return np.stack([np.interp(x, centres, np.eye(centres.size)[i]) for i in range(centres.size)], axis=-1)


def full_inference(tensor: np.ndarray, memberships: list[np.ndarray]) -> np.ndarray:
    """Eq. 6 by brute force over every rule: (B, U)."""
    value = np.einsum("bi,i...->b...", memberships[0], tensor)
    for m in memberships[1:]:
        value = np.einsum("bi,bi...->b...", m, value)
    return value


@given(st.integers(0, 2**32 - 1), st.lists(st.tuples(st.integers(2, 6), st.integers(1, 6)), min_size=2, max_size=4),
       st.data())
@settings(max_examples=40, deadline=None)
def test_the_hosvd_of_a_factored_tensor_is_computed_from_its_core_and_bases(seed: int, modes: list,
                                                                           data: st.DataObject) -> None:
    rng = np.random.default_rng(seed)
    shape = tuple(size for size, _ in modes)
    stored = tuple(min(rank, size) for size, rank in modes)
    core = rng.standard_normal(stored)
    bases = [rng.standard_normal((size, rank)) for size, rank in zip(shape, stored, strict=True)]
    tensor = multi_mode_product(core, bases)
    ranks = tuple(data.draw(st.integers(1, rank)) for rank in stored)
    partitions = [RuspiniPartition(np.linspace(0.0, 1.0, size)) for size in shape[:-1]]
    factored = reduce_factored(core, bases, partitions, RuspiniPartition(np.linspace(0.0, 1.0, shape[-1])), ranks=ranks)
    direct = hosvd(tensor, ranks=ranks)
    assert factored.ranks == direct.ranks == ranks and factored.shape == shape
    scale = max(1.0, float(np.linalg.norm(tensor)))
    for ours, theirs in zip(factored.singular_values, direct.singular_values, strict=True):
        np.testing.assert_allclose(ours, theirs, atol=1e-9 * scale)
    assert factored.error_bound == pytest.approx(direct.error_bound, abs=1e-9 * scale)
    np.testing.assert_allclose(factored.to_tensor(), direct.to_tensor(), atol=1e-9 * scale)
    for basis in factored.bases:
        np.testing.assert_allclose(basis.T @ basis, np.eye(basis.shape[1]), atol=1e-9)


def test_a_factored_tensor_is_not_reduced_beyond_its_stored_ranks() -> None:
    rng = np.random.default_rng(0)
    core, bases = rng.standard_normal((2, 2)), [rng.standard_normal((4, 2)), rng.standard_normal((3, 2))]
    partition, action = RuspiniPartition(np.linspace(0, 1, 4)), RuspiniPartition(np.linspace(0, 1, 3))
    with pytest.raises(FuzzyQError, match=r"ranks \(3, 2\) exceed the ranks \(2, 2\)"):
        reduce_factored(core, bases, [partition], action, ranks=(3, 2))
    with pytest.raises(FuzzyQError, match="do not fit the partitions"):
        reduce_factored(core, bases, [action], action)

"""Method 2 (n-mode fast adaption, paper §3.2): exactness in the span, the error band ∇, rejection, rank growth."""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.fast_adaption import ModeAdapter, fast_adapt
from fuzzy_q_ros.reduction.hosvd import hosvd
from fuzzy_q_ros.reduction.tensor import mode_product, orthonormalise, unfold
from fuzzy_q_ros.reduction.tensor import multi_mode_product as reconstruct


def low_rank(rng, shape, ranks):
    """A random tensor of multilinear ranks ``ranks`` with its generating core and orthonormal bases."""
    core = rng.normal(size=ranks)
    bases = [np.linalg.qr(rng.normal(size=(size, rank)))[0] for size, rank in zip(shape, ranks, strict=True)]
    return reconstruct(core, bases), core, bases


def in_span_slices(rng, core, bases, mode, count):
    """``count`` new mode-``mode`` slices in the span of the bases: (core ×_n V) ×_{k≠n} Z_k for a random V."""
    rows = rng.normal(size=(count, core.shape[mode]))
    return reconstruct(mode_product(core, rows, mode), [np.eye(count) if k == mode else b for k, b in enumerate(bases)])


@st.composite
def reduced_problem(draw):
    order = draw(st.integers(2, 5))
    shape = tuple(draw(st.lists(st.integers(2, 5), min_size=order, max_size=order)))
    ranks = tuple(draw(st.integers(1, size)) for size in shape)
    mode = draw(st.integers(0, order - 1))
    count = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**32 - 1))
    return shape, ranks, mode, count, seed


@settings(max_examples=40, deadline=None)
@given(reduced_problem())
def test_in_span_adaption_equals_fresh_hosvd_of_the_extended_tensor(problem):
    shape, ranks, mode, count, seed = problem
    rng = np.random.default_rng(seed)
    B, _, _ = low_rank(rng, shape, ranks)
    reduced = hosvd(B)
    A = in_span_slices(rng, reduced.core, reduced.bases, mode, count)
    adaption = fast_adapt(reduced.core, reduced.bases, mode, A, 1e-9)
    extended = np.concatenate([B, A], axis=mode)
    fresh = hosvd(extended)
    assert adaption.rejected == ()
    np.testing.assert_array_equal(adaption.embedded, np.arange(count))
    np.testing.assert_allclose(adaption.to_tensor(), fresh.to_tensor(), rtol=0, atol=1e-10)
    np.testing.assert_allclose(adaption.to_tensor(), extended, rtol=0, atol=1e-10)
    assert adaption.core is reduced.core
    assert adaption.bases[mode].shape == (shape[mode] + count, reduced.ranks[mode])
    np.testing.assert_array_equal(adaption.bases[mode][: shape[mode]], reduced.bases[mode])


DECOMPOSITIONS = (
    (np.linalg, ("svd", "eig", "eigh", "eigvals", "eigvalsh", "pinv", "lstsq", "matrix_rank")),
    (scipy.linalg, ("svd", "svdvals", "eig", "eigh", "eigvals", "eigvalsh", "pinv", "lstsq", "null_space", "orth")),
)
"""Every SVD, eigendecomposition and SVD-based solver of numpy and scipy."""


def count_decompositions(monkeypatch) -> list[str]:
    """Wrap every function of :data:`DECOMPOSITIONS` so that each call is recorded (by name) and then made."""
    calls: list[str] = []

    def counting(label: str, original):
        def counted(*args, **kwargs):
            calls.append(label)
            return original(*args, **kwargs)

        return counted

    for module, names in DECOMPOSITIONS:
        for name in names:
            monkeypatch.setattr(module, name, counting(f"{module.__name__}.{name}", getattr(module, name)))
    return calls


def test_no_svd_or_eigendecomposition_during_adaption(monkeypatch):
    rng = np.random.default_rng(1)
    shape, ranks, mode = (4, 5, 3, 6), (2, 3, 2, 3), 1
    B, _, _ = low_rank(rng, shape, ranks)
    reduced = hosvd(B)
    A = in_span_slices(rng, reduced.core, reduced.bases, mode, 3)
    A[:, 0:1] += reconstruct(rng.normal(size=(2, 1, 2, 3)), [reduced.bases[0], np.ones((1, 1)), *reduced.bases[2:]])
    A[:, 2] += rng.normal(size=A[:, 2].shape)
    calls = count_decompositions(monkeypatch)
    adaption = fast_adapt(reduced.core, reduced.bases, mode, A, 1e-8, grow_rank=True)
    orthonormalise(adaption.core, adaption.bases)
    assert calls == [], "Method 2 adapts without a decomposition"
    assert adaption.grown == 1
    assert [r.index for r in adaption.rejected] == [2]
    hosvd(np.concatenate([B, A], axis=mode))
    assert calls, "the fresh HOSVD that Method 2 replaces decomposes, and the wrappers see it"


def least_squares_rows(core, bases, mode, A):
    """Independent oracle: V = argmin ‖A_(n) − V C_(n)‖ with numpy's SVD-based lstsq on the full unfolding."""
    C = reconstruct(core, [np.eye(core.shape[mode]) if k == mode else b for k, b in enumerate(bases)])
    return np.linalg.lstsq(unfold(C, mode).T, unfold(A, mode).T, rcond=None)[0].T


@pytest.mark.parametrize("seed", range(5))
def test_rows_are_the_least_squares_fit_even_for_non_orthonormal_bases(seed):
    rng = np.random.default_rng(seed)
    shape, ranks, mode = (5, 4, 3, 4), (3, 2, 2, 3), seed % 4
    _, core, bases = low_rank(rng, shape, ranks)
    skewed = [basis @ (np.eye(basis.shape[1]) + 0.5 * rng.normal(size=(basis.shape[1],) * 2)) for basis in bases]
    A = rng.normal(size=tuple(3 if k == mode else size for k, size in enumerate(shape)))
    rows = ModeAdapter(core, skewed, mode).rows(A)
    np.testing.assert_allclose(rows, least_squares_rows(core, skewed, mode, A), rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_slices_within_the_band_are_embedded_and_the_others_reported(seed):
    rng = np.random.default_rng(10 + seed)
    shape, ranks, mode, count = (4, 5, 3, 4), (2, 3, 2, 2), seed % 4, 6
    B, core, bases = low_rank(rng, shape, ranks)
    A = in_span_slices(rng, core, bases, mode, count)
    noise = rng.normal(size=A.shape) * np.where(rng.random(count) < 0.5, 1e-4, 1e-1).reshape(
        [count if k == mode else 1 for k in range(4)])
    A = A + noise
    lower = -rng.uniform(1e-3, 5e-3, size=A.shape)
    upper = rng.uniform(1e-3, 5e-3, size=A.shape)
    adaption = fast_adapt(core, bases, mode, A, (lower, upper))
    fitted = mode_product(reconstruct(core, [np.eye(r) if k == mode else b for k, (b, r) in
                                             enumerate(zip(bases, ranks, strict=True))]),
                          least_squares_rows(core, bases, mode, A), mode)
    error = fitted - A
    inside = [bool(np.all((np.take(error, i, mode) >= np.take(lower, i, mode))
                          & (np.take(error, i, mode) <= np.take(upper, i, mode)))) for i in range(count)]
    np.testing.assert_array_equal(adaption.embedded, np.flatnonzero(inside))
    assert [r.index for r in adaption.rejected] == list(np.flatnonzero(~np.asarray(inside)))
    for r in adaption.rejected:
        assert r.violation > 0
        assert r.max_error == pytest.approx(np.abs(np.take(error, r.index, mode)).max(), rel=1e-9)
    extended = adaption.to_tensor()
    np.testing.assert_allclose(np.take(extended, range(shape[mode]), mode), B, atol=1e-12)
    represented = np.take(extended, range(shape[mode], extended.shape[mode]), mode)
    embedded_error = represented - np.take(A, adaption.embedded, mode)
    assert np.all(embedded_error >= np.take(lower, adaption.embedded, mode))
    assert np.all(embedded_error <= np.take(upper, adaption.embedded, mode))


def test_rank_growth_embeds_a_slice_whose_residual_lies_in_the_other_modes_span():
    rng = np.random.default_rng(3)
    shape, ranks, mode = (5, 4, 6, 3), (2, 2, 3, 2), 2
    B, core, bases = low_rank(rng, shape, ranks)
    A = in_span_slices(rng, core, bases, mode, 3)
    other = [np.ones((1, 1)) if k == mode else b for k, b in enumerate(bases)]
    A[:, :, 1:2] += reconstruct(rng.normal(size=(2, 2, 1, 2)), other)
    A[:, :, 2] += 1e-1 * rng.normal(size=A[:, :, 2].shape)
    fixed = fast_adapt(core, bases, mode, A, 1e-9)
    assert [r.index for r in fixed.rejected] == [1, 2]
    assert fixed.grown == 0
    grown = fast_adapt(core, bases, mode, A, 1e-9, grow_rank=True)
    assert grown.grown == 1
    assert grown.core.shape == (2, 2, 4, 2)
    np.testing.assert_array_equal(grown.embedded, [0, 1])
    assert [r.index for r in grown.rejected] == [2]
    extended = grown.to_tensor()
    np.testing.assert_allclose(extended[:, :, :6], B, atol=1e-12)
    np.testing.assert_allclose(extended[:, :, 6:], A[:, :, :2], atol=1e-10)
    capped = fast_adapt(core, bases, mode, A, 1e-9, grow_rank=True, max_growth=0)
    assert capped.grown == 0
    assert [r.index for r in capped.rejected] == [1, 2]


def test_adaptions_chain_across_modes_and_orthonormalise_keeps_the_tensor():
    rng = np.random.default_rng(4)
    shape, ranks = (4, 5, 3), (2, 3, 2)
    _, core, bases = low_rank(rng, shape, ranks)
    first = fast_adapt(core, bases, 0, in_span_slices(rng, core, bases, 0, 2), 1e-10)
    intermediate = first.to_tensor()
    A = in_span_slices(rng, first.core, first.bases, 1, 2)
    second = fast_adapt(first.core, first.bases, 1, A, 1e-10)
    np.testing.assert_allclose(second.to_tensor(), np.concatenate([intermediate, A], axis=1), atol=1e-10)
    q_core, q_bases = orthonormalise(second.core, second.bases)
    np.testing.assert_allclose(reconstruct(q_core, q_bases), second.to_tensor(), atol=1e-12)
    for basis in q_bases:
        np.testing.assert_allclose(basis.T @ basis, np.eye(basis.shape[1]), atol=1e-12)


def test_bad_inputs_raise_clear_errors():
    rng = np.random.default_rng(5)
    _, core, bases = low_rank(rng, (3, 4, 2), (2, 2, 2))
    with pytest.raises(FuzzyQError, match="shape"):
        fast_adapt(core, bases, 1, np.zeros((3, 1, 3)), 0.1)
    with pytest.raises(FuzzyQError, match="NaN"):
        fast_adapt(core, bases, 1, np.full((3, 1, 2), np.nan), 0.1)
    with pytest.raises(FuzzyQError, match=">= 0"):
        fast_adapt(core, bases, 1, np.zeros((3, 1, 2)), -0.1)
    with pytest.raises(FuzzyQError, match="T_min > T_max"):
        fast_adapt(core, bases, 1, np.zeros((3, 1, 2)), (0.1, -0.1))
    with pytest.raises(FuzzyQError, match="broadcast"):
        fast_adapt(core, bases, 1, np.zeros((3, 1, 2)), (np.zeros(5), np.ones(5)))
    with pytest.raises(FuzzyQError, match="out of range"):
        fast_adapt(core, bases, 3, np.zeros((3, 4, 2)), 0.1)
    flat = core.copy()
    flat[1] = flat[0]
    with pytest.raises(FuzzyQError, match="rank deficient in mode 0"):
        fast_adapt(flat, bases, 0, np.zeros((1, 4, 2)), 0.1)

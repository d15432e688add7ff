"""Method 1 of the paper (§3.1): HOSVD reduction of the consequent tensor, with the error bound of Remark 2.

The consequent tensor B of shape (I_1, ..., I_N) (for the rule base: N-1 state modes and the action mode last) is
written as B = B^r ×_1 U_1 ×_2 ... ×_N U_N (Definition 1) with orthonormal bases U_n of shape (I_n, r_n) and the core
B^r = B ×_1 U_1ᵀ ... ×_N U_Nᵀ of shape (r_1, ..., r_N). Inference then runs on the reduced memberships
m_n^r = U_nᵀ m_n (eq. 8).

Numerics. The n-mode unfoldings B_(n) are short and wide (I_n rows, ∏_{k≠n} I_k columns), so the left singular
vectors come from the tiny Gram matrix B_(n) B_(n)ᵀ (an I_n × I_n symmetric eigenproblem), accumulated by BLAS
rank-k updates in one pass over B without forming the unfolding. Eigenvalues of a Gram matrix carry an absolute
error of about eps·σ_max², which would make small singular values inaccurate (a zero one would come out near
1e-8·σ_max), and mix their eigenvectors. So the singular values at least 0.01·σ_max are the eigenvalues' square
roots (accurate to about 1e-13·σ_max), and the rest come from the same decomposition of the unfolding projected on
their eigenvectors' subspace, σ_{n,i} = σ_i(V_sᵀ B_(n)), which is accurate to about eps·σ_max absolutely.

References
----------
L. De Lathauwer, B. De Moor, J. Vandewalle, "A multilinear singular value decomposition", SIAM J. Matrix Anal.
Appl. 21(4), 2000 (HOSVD and its truncation bound, Property 10).
N. Vannieuwenhoven, R. Vandebril, K. Meerbergen, "A new truncation strategy for the higher-order singular value
decomposition", SIAM J. Sci. Comput. 34(2), 2012 (the bound holds for any orthogonal projectors, Theorem 5.1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.reduced_rule_base import ReducedRuleBase
from fuzzy_q_ros.reduction.tensor import mode_gram, mode_grams, mode_product, multi_mode_product, orthonormalise

ZERO_RTOL = 1e-12
"""Exact reduction discards a singular value when it is at most ``ZERO_RTOL · ‖B‖_F`` (Definition 1's "zero").

The computed singular values are accurate to a few eps·‖B‖_F, so 1e-12 separates round-off from real content by
three orders of magnitude while a discarded value changes no consequent by more than about 1e-12·‖B‖_F.
"""


EIGENVALUE_FLOOR = 1e-4
"""A mode's singular value is the square root of its Gram eigenvalue when that is at least this fraction of the
largest (σ ≥ 0.01·σ_max: the eigenvalue's absolute error of a few eps·σ_max² moves σ by under 1e-13·σ_max);
below it, σ is recomputed from the projection of the unfolding."""


def mode_basis(tensor: np.ndarray, mode: int, gram: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """All left singular vectors (I_n, I_n) and singular values (I_n,) of B_(n), descending.

    The vectors are the eigenvectors of the Gram matrix B_(n) B_(n)ᵀ (``gram``, else :func:`mode_gram`: one pass
    over B; :func:`hosvd` passes those of :func:`~fuzzy_q_ros.reduction.tensor.mode_grams`). A value
    whose eigenvalue is at least ``EIGENVALUE_FLOOR`` of the largest is its square root. The eigenvectors of the
    smaller ones span the right subspace but mix within it at eps·σ_max² / gap, so B is projected on that subspace
    (B ×_n V_sᵀ, a tensor k/I_n the size of B) and the same decomposition of the projection, now relative to its own
    largest value, gives their vectors and values (see the module notes); the recursion ends because the largest
    value of each projection is never small. Each vector's largest entry is made positive.
    """
    eigenvalues, vectors = np.linalg.eigh(mode_gram(tensor, mode) if gram is None else gram)
    eigenvalues, vectors = eigenvalues[::-1], vectors[:, ::-1]
    values = np.sqrt(np.maximum(eigenvalues, 0.0))
    small = eigenvalues < EIGENVALUE_FLOOR * max(float(eigenvalues[0]), 0.0)
    if np.any(small):
        inner_vectors, inner_values = mode_basis(mode_product(tensor, vectors[:, small].T, mode), mode)
        vectors[:, small] = vectors[:, small] @ inner_vectors
        values[small] = inner_values
    order = np.argsort(-values, kind="stable")
    vectors, values = np.ascontiguousarray(vectors[:, order]), values[order]
    peaks = np.argmax(np.abs(vectors), axis=0)
    vectors *= np.where(vectors[peaks, np.arange(vectors.shape[1])] < 0, -1.0, 1.0)
    return vectors, values


def hosvd(
    tensor: np.ndarray,
    ranks: Sequence[int] | None = None,
    tol: float | None = None,
    zero_rtol: float = ZERO_RTOL,
) -> ReducedRuleBase:
    """Method 1: reduce ``tensor`` (I_1, ..., I_N) by HOSVD to a :class:`ReducedRuleBase`.

    Parameters
    ----------
    tensor : ndarray, shape (I_1, ..., I_N)
        The consequent tensor (finite values).
    ranks : sequence of int, optional
        Non-exact reduction to these multilinear ranks, 1 ≤ r_n ≤ I_n.
    tol : float, optional
        Non-exact reduction with the error bound at most ``tol`` (absolute, in the units of the consequents):
        the smallest singular values over all modes are discarded while Σ σ² ≤ tol², each mode keeping at least
        one. Then max_x |f(x) − f̂(x)| ≤ tol.
    zero_rtol : float
        With neither ``ranks`` nor ``tol``: exact reduction (Definition 1), discarding the singular values at most
        ``zero_rtol · ‖B‖_F``.

    Returns
    -------
    ReducedRuleBase
        Core, orthonormal bases, every mode's singular values, the Remark 2 bound and the Frobenius error.
    """
    tensor = _validated_tensor(tensor)
    if ranks is not None and tol is not None:
        raise FuzzyQError("give either ranks or tol, not both")
    decompositions = [mode_basis(tensor, mode, gram) for mode, gram in enumerate(mode_grams(tensor))]
    values = tuple(values for _, values in decompositions)
    norm = float(np.linalg.norm(tensor))
    if ranks is not None:
        kept = _validated_ranks(ranks, tensor.shape)
    elif tol is not None:
        kept = ranks_for_tolerance(values, tol)
    else:
        if not (math.isfinite(zero_rtol) and zero_rtol >= 0):
            raise FuzzyQError(f"zero_rtol must be a finite number >= 0, got {zero_rtol}")
        kept = tuple(max(1, int(np.count_nonzero(v > zero_rtol * norm))) for v in values)
    bases = tuple(
        np.ascontiguousarray(vectors[:, :rank]) for (vectors, _), rank in zip(decompositions, kept, strict=True)
    )
    core = multi_mode_product(tensor, [basis.T for basis in bases])
    bound = truncation_bound(values, kept)
    exact = math.sqrt(max(norm**2 - float(np.sum(core**2)), 0.0))
    return ReducedRuleBase(
        core=core,
        bases=bases,
        singular_values=values,
        error_bound=bound,
        frobenius_error=min(exact, bound),
        norm=norm,
    )


def truncation_bound(singular_values: Sequence[np.ndarray], ranks: Sequence[int]) -> float:
    """Remark 2: sqrt(Σ_n Σ_{i > r_n} σ_{n,i}²), an upper bound of ‖B − B̂‖_F for the truncated HOSVD."""
    return math.sqrt(sum(float(np.sum(v[r:] ** 2)) for v, r in zip(singular_values, ranks, strict=True)))


def ranks_for_tolerance(singular_values: Sequence[np.ndarray], tol: float) -> tuple[int, ...]:
    """The ranks that discard the smallest singular values over all modes while the bound stays ≤ ``tol``.

    Each mode keeps at least one singular value. Values are discarded in ascending order of σ², which removes the
    most basis vectors for the error budget.
    """
    if not (isinstance(tol, int | float) and math.isfinite(tol) and tol >= 0):
        raise FuzzyQError(f"tol must be a finite number >= 0, got {tol!r}")
    ranks = [len(v) for v in singular_values]
    candidates = sorted(
        (float(v[i]) ** 2, mode, i) for mode, v in enumerate(singular_values) for i in range(1, len(v))
    )
    budget = tol**2
    spent = 0.0
    for energy, mode, index in candidates:
        if spent + energy > budget:
            break
        if index == ranks[mode] - 1:
            spent += energy
            ranks[mode] -= 1
    return tuple(ranks)


def _validated_tensor(tensor: np.ndarray) -> np.ndarray:
    try:
        array = np.asarray(tensor, dtype=float)
    except (TypeError, ValueError) as error:
        raise FuzzyQError(f"the tensor must be numeric: {error}") from None
    if array.ndim < 1 or array.size == 0:
        raise FuzzyQError(f"the tensor must have at least one mode and no empty mode, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise FuzzyQError(f"the tensor has {int(np.sum(~np.isfinite(array)))} non-finite entries (NaN or inf)")
    return np.ascontiguousarray(array)


def _validated_ranks(ranks: Sequence[int], shape: tuple[int, ...]) -> tuple[int, ...]:
    ranks = tuple(ranks)
    if len(ranks) != len(shape):
        raise FuzzyQError(f"got {len(ranks)} ranks for a tensor with {len(shape)} modes {shape}")
    for mode, (rank, size) in enumerate(zip(ranks, shape, strict=True)):
        if isinstance(rank, bool) or not isinstance(rank, int | np.integer) or not 1 <= rank <= size:
            raise FuzzyQError(f"rank {rank!r} of mode {mode} must be an integer in [1, {size}] (the mode size)")
    return tuple(int(r) for r in ranks)


def reduce_rule_base(
    q: np.ndarray,
    partitions: Sequence[RuspiniPartition],
    action_partition: RuspiniPartition,
    ranks: Sequence[int] | None = None,
    tol: float | None = None,
) -> ReducedRuleBase:
    """:func:`hosvd` of a rule base's consequents q (I_1, …, I_N, U), keeping its partitions (for acting)."""
    partitions = tuple(partitions)
    expected = (*(p.size for p in partitions), action_partition.size)
    if np.shape(q) != expected:
        raise FuzzyQError(f"consequents of shape {np.shape(q)} do not fit the partitions {expected}")
    return replace(hosvd(q, ranks=ranks, tol=tol), partitions=partitions, action_partition=action_partition)


def reduce_factored(
    core: np.ndarray,
    bases: Sequence[np.ndarray],
    partitions: Sequence[RuspiniPartition],
    action_partition: RuspiniPartition,
    *,
    ranks: Sequence[int] | None = None,
    tol: float | None = None,
) -> ReducedRuleBase:
    """Method 1 on a rule base held in reduced form, q = G ×_1 U_1 … ×_N U_N (core (r_1, …, r_N), bases (I_n, r_n)),
    without forming q (a design whose full tensor would not fit in memory can be reduced).

    The bases are made orthonormal first (U_n = Q_n R_n, G ← G ×_n R_n). With orthonormal Q_n the n-mode unfolding
    of q is Q_n G_(n) (⊗ Q_k)ᵀ, whose left singular vectors are Q_n V_n and whose singular values are those of G_(n):
    so the HOSVD of q is the HOSVD of G, G = S ×_n V_n, with bases Q_n V_n, and every mode's singular values are G's,
    padded with zeros to I_n. ``ranks`` (at most the stored r_n: the singular values beyond are 0) and ``tol`` as for
    :func:`hosvd`; cost O(∏ r_n · Σ r_n + Σ I_n r_n²).
    """
    core, bases = orthonormalise(np.asarray(core, dtype=float), [np.asarray(basis, dtype=float) for basis in bases])
    shape = tuple(basis.shape[0] for basis in bases)
    expected = (*(p.size for p in partitions), action_partition.size)
    if shape != expected:
        raise FuzzyQError(f"bases of sizes {shape} do not fit the partitions {expected}")
    if ranks is not None:
        ranks = _validated_ranks(ranks, shape)
        if any(rank > stored for rank, stored in zip(ranks, core.shape, strict=True)):
            raise FuzzyQError(f"ranks {ranks} exceed the ranks {core.shape} the rule base is stored at (its singular "
                              "values beyond them are 0)")
    small = hosvd(core, ranks=ranks, tol=tol)
    return ReducedRuleBase(
        core=small.core,
        bases=tuple(np.ascontiguousarray(q @ v) for q, v in zip(bases, small.bases, strict=True)),
        singular_values=tuple(np.concatenate([values, np.zeros(size - values.size)])
                              for values, size in zip(small.singular_values, shape, strict=True)),
        error_bound=small.error_bound,
        frobenius_error=small.frobenius_error,
        norm=small.norm,
        partitions=tuple(partitions),
        action_partition=action_partition,
    )

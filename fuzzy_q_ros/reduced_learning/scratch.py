"""The scratch bases of learning in the reduced form: Q̃ = 0 held as a zero core on bases of smooth functions, never
the full tensor (paper §3.2, learning in the reduced form from the first step).

Per mode the first r_n orthonormal polynomials on the mode's centres (constant, linear, …), the functions a value
function is made of first; or, to start inside a coarser partition's function class, those polynomials on the coarse
centres embedded in the fine partition by the coarse memberships (the interpolation of Method 2 in reverse), with the
coarse rule base's metric for the updates (``update_metrics`` of the value function).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError


class Embedding(NamedTuple):
    """The QR ``Q R`` of a coarse partition's polynomials embedded in a fine one (:func:`embedding`)."""

    basis: np.ndarray
    """Q, (I_fine, rank) orthonormal."""
    factor: np.ndarray
    """R, (rank, rank) upper triangular with a positive diagonal: the coarse coordinates in the basis'."""


class ScratchStart(NamedTuple):
    """A reduced form of Q̃ = 0: the zero core (r_1, …, r_N, r_a), one basis (I_n, r_n) per mode (state modes, then
    actions), and per mode the update metric R Rᵀ of an embedding (None without ``coarse``)."""

    core: np.ndarray
    bases: list[np.ndarray]
    update_metrics: list[np.ndarray] | None


def scratch_start(partitions: Sequence[RuspiniPartition], action_partition: RuspiniPartition, ranks: Sequence[int],
                  coarse: Sequence[RuspiniPartition] | None = None) -> ScratchStart:
    """Q̃ = 0 at ``ranks`` on the polynomial bases of the partitions (:func:`polynomial_basis`), or on the bases of
    the ``coarse`` partitions (one per mode, state modes then actions) embedded in them (:func:`embedded_basis`),
    with the coarse metrics. FuzzyQError unless 1 <= r_n <= I_n for every mode."""
    shapes = [partition.size for partition in partitions] + [action_partition.size]
    if len(ranks) != len(shapes) or not all(1 <= int(r) <= size for r, size in zip(ranks, shapes, strict=True)):
        raise FuzzyQError(f"ranks {tuple(ranks)} must give 1 <= r_n <= I_n for the mode sizes {tuple(shapes)}")
    fine = [*partitions, action_partition]
    metrics = None
    if coarse is None:
        bases = [polynomial_basis(partition.centres, int(r)) for partition, r in zip(fine, ranks, strict=True)]
    elif len(coarse) != len(fine):
        raise FuzzyQError(f"coarse must give one partition per mode ({len(fine)}), got {len(coarse)}")
    else:
        embeddings = [embedding(partition, within, int(r))
                      for partition, within, r in zip(fine, coarse, ranks, strict=True)]
        bases = [q for q, _ in embeddings]
        metrics = [r @ r.T for _, r in embeddings]
    return ScratchStart(np.zeros([int(r) for r in ranks]), bases, metrics)


def embedded_basis(fine: RuspiniPartition, coarse: RuspiniPartition, rank: int) -> np.ndarray:
    """(I_fine, rank) orthonormal: the first ``rank`` polynomials on the coarse centres (:func:`polynomial_basis`),
    as functions on the fine sets through the coarse memberships at the fine centres, then made orthonormal (QR).

    When the coarse centres are among the fine ones, a fine rule base whose consequents are the embedded coarse ones
    is, between the fine centres, the coarse rule base exactly (both are piecewise linear with the same values at
    the fine centres). FuzzyQError when ``rank`` exceeds the coarse sets."""
    return embedding(fine, coarse, rank).basis


def embedding(fine: RuspiniPartition, coarse: RuspiniPartition, rank: int) -> Embedding:
    """The QR of the embedded coarse polynomials (:func:`embedded_basis`), R's diagonal positive."""
    if not 1 <= rank <= coarse.size:
        raise FuzzyQError(f"rank {rank} must lie in 1..{coarse.size}, the sets of the coarse partition")
    embedded = coarse.memberships(fine.centres) @ polynomial_basis(coarse.centres, rank)
    q, r = np.linalg.qr(embedded)
    signs = np.where(np.diag(r) < 0, -1.0, 1.0)
    return Embedding(q * signs, signs[:, None] * r)


def polynomial_basis(centres: ArrayLike, rank: int) -> np.ndarray:
    """The first ``rank`` orthonormal polynomials on the points ``centres`` (I,): the QR of the Vandermonde matrix
    of the centres scaled to [-1, 1], shape (I, rank), each column's first entry non-negative."""
    x = np.asarray(centres, dtype=float)
    span = x.max() - x.min()
    x = 2.0 * (x - x.min()) / span - 1.0 if span > 0 else np.zeros_like(x)
    q, _ = np.linalg.qr(np.vander(x, x.size, increasing=True))
    signs = np.where(q[0] < 0, -1.0, 1.0)
    return q[:, :rank] * signs[:rank]

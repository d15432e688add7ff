"""How a state fires in the reduced form (eq. 8): its sparse memberships and, against the current bases, the reduced
memberships ``m_nʳ = U_nᵀ m_n`` with the Kronecker factors a core update or contraction takes.

A state fires two adjacent sets per dimension (Ruspini partitions), so ``m_nʳ = (1 − w) U_n[k] + w U_n[k + 1]``
costs 2 r_n per mode. The core, viewed as a (∏_{n<h} r_n, ∏_{n≥h} r_n) matrix split where both sides are closest to
√∏ r (:func:`balanced_split`), meets a firing through the Kronecker products of its first h and its other reduced
memberships, so that neither an update nor a contraction ever forms a core-sized temporary.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from fuzzy_q_ros.reduction.tensor import kron


@dataclass
class ReducedFiring:
    """The sparse memberships of one state: per dimension the lower set index and the upper set's weight.

    ``lower`` (N,) int, ``upper_weights`` (N,). The reduced memberships are computed lazily against the current
    bases and recomputed when a basis has grown since (eligibility traces keep firings across updates).
    """

    lower: np.ndarray
    upper_weights: np.ndarray
    version: int = -1
    reduced: list[np.ndarray] = field(default_factory=list)
    stacked: np.ndarray | None = None
    """(N, max r_n) the reduced memberships, zero-padded to the largest rank."""
    left: np.ndarray | None = None
    """(∏_{n<h} r_n,) the Kronecker product of the first h reduced memberships (h of :func:`balanced_split`)."""
    right: np.ndarray | None = None
    """(∏_{h≤n<N} r_n,) the Kronecker product of the other state modes' reduced memberships."""
    update_left: np.ndarray | None = None
    """``left`` of the update vectors M_n m_nʳ (the same array without update metrics)."""
    update_right: np.ndarray | None = None
    """``right`` of the update vectors."""
    table: np.ndarray | None = None
    """(r_a,) the core contracted with every state mode's reduced membership, valid at update ``table_update``."""
    table_update: int = -1


class StackedBases(NamedTuple):
    """The state bases stacked row-wise and zero-padded to the largest rank, so all modes fire in two gathers."""

    rows: np.ndarray
    """(Σ I_n, max r_n) the rows of U_1, …, U_N."""
    offsets: np.ndarray
    """(N,) the first row of each mode."""
    ranks: tuple[int, ...]
    """(r_1, …, r_N)."""


def stack_bases(state_bases: Sequence[np.ndarray]) -> StackedBases:
    """:class:`StackedBases` of the state bases U_n (I_n, r_n)."""
    ranks = tuple(basis.shape[1] for basis in state_bases)
    rows = np.zeros((sum(basis.shape[0] for basis in state_bases), max(ranks)))
    offsets = np.cumsum([0, *(basis.shape[0] for basis in state_bases[:-1])])
    for offset, basis in zip(offsets, state_bases, strict=True):
        rows[offset:offset + basis.shape[0], :basis.shape[1]] = basis
    return StackedBases(rows, offsets, ranks)


def balanced_split(ranks: Sequence[int]) -> int:
    """h such that the core of ranks (r_1, …, r_N, r_a) as a (∏_{n<h} r_n, ∏_{n≥h} r_n) matrix is closest to square
    (both sides ~√∏ r): the Kronecker factors of an update or a contraction stay small next to the core."""
    logs = np.cumsum(np.log(ranks))
    return int(np.argmin(np.abs(2.0 * logs[:-1] - logs[-1]))) + 1


def fire_reduced(firing: ReducedFiring, bases: StackedBases, head: int,
                 state_metrics: Sequence[np.ndarray | None] | None, version: int) -> None:
    """Fill ``firing`` against the bases of ``version``: eq. 8's m_nʳ = (1 − w) U_n[k] + w U_n[k + 1] for every
    state mode at once (two gathers and one weighted sum, then per-mode views (r_n,)), their Kronecker factors split
    at ``head``, and those of the update vectors M_n m_nʳ when there are update metrics (``state_metrics``, one
    (r_n, r_n) matrix or None per state mode)."""
    rows, offsets, ranks = bases
    index = offsets + firing.lower
    weights = firing.upper_weights[:, None]
    stacked = (1.0 - weights) * rows[index] + weights * rows[index + 1]
    firing.reduced = [stacked[mode, :rank] for mode, rank in enumerate(ranks)]
    firing.stacked, firing.table = stacked, None
    firing.left, firing.right = kron(firing.reduced[:head]), kron(firing.reduced[head:])
    firing.update_left, firing.update_right = firing.left, firing.right
    if state_metrics is not None:
        moved = [v if m is None else m @ v for v, m in zip(firing.reduced, state_metrics, strict=True)]
        firing.update_left, firing.update_right = kron(moved[:head]), kron(moved[head:])
    firing.version = version

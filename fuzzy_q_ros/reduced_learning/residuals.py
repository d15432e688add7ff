"""The unrepresented updates of learning in the reduced form, and the rank growth they trigger (paper §3.2).

What the bases cannot represent. The projected update misses ``Δq − ΔG ×_k U_k``. Per mode ``n`` the part lost in
that mode alone is ``α δ · ρ_n ∘ (⊗_{k≠n} m_kʳ)`` with ``ρ_n = m_n − U_n m_nʳ`` the residual of the membership
vector outside ``span(U_n)``. It is accumulated, with its sign, in ``R_n`` of shape (I_n, ∏_{k≠n} r_k): opposite
updates cancel, consistent ones add up. When ``‖R_n‖_F`` exceeds ``growth_threshold`` (in units of Q̃) mode ``n``
grows by one: the dominant left singular vector ``w`` of ``R_n`` (eigenvector of the I_n × I_n matrix
``R_n R_nᵀ``), Gram-Schmidt-orthogonalised against ``U_n`` and normalised, becomes a new column of ``U_n``, and the
core gets the new slice ``wᵀ R_n``, i.e. the accumulated update along ``w`` is absorbed rather than lost (a core
padded with zeros would discard it). ``R_n`` keeps the rest; the other modes' accumulators get a
zero block for the new direction. Orthonormality is kept exactly, so the projection formula stays valid.

Cost. The core update is the outer product of the N + 1 small vectors (∏ r multiply-adds). The residual tracking
is batched: each update's vectors wait in a buffer of up to :data:`RESIDUAL_BATCH` rows, and the buffer is added
to the R_n in one product per mode (``R_n += Pᵀ O`` with P the scaled residual rows (B, I_n) and O the batched
leave-one-out outer products (B, ∏_{k≠n} r_k)), whenever the R_n are read (norms, profile, growth, refinement,
checkpoint) or the buffer is full. Growth is still decided at the very update where ‖R_n‖_F first exceeds the
threshold: an upper bound ‖R_n‖ + Σ |α δ| ‖ρ_n‖ ∏_{k≠n} ‖m_kʳ‖ is kept per mode for O(N) per update (with
‖ρ_n‖² = ‖m_n‖² − ‖m_nʳ‖², the bases being orthonormal), and the buffer is flushed and the exact norms checked
whenever the bound crosses the threshold. ``track_residuals=False`` (fixed ranks only) skips the tracking.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fuzzy_q_ros.reduced_learning.firing import ReducedFiring
from fuzzy_q_ros.reduction.tensor import mode_product

RESIDUAL_BATCH = 64
"""Most updates buffered before they are added to the residual accumulators (fewer when ∏ r is large)."""

BUFFER_ENTRIES = 1 << 21
"""Cap on buffered rows × ∏ r, so a flush's leave-one-out products stay within tens of MB: a large core still
batches a few rows, where one row per flush would cost a product per update."""

BOUND_SLACK = 1e-14
"""Added under the square root of ‖m_n‖² − ‖m_nʳ‖², so that rounding never lets the growth bound undershoot."""


@dataclass(frozen=True)
class RankGrowth:
    """One growth of a mode's rank: at which update, which mode, the new rank and ‖R_n‖_F that triggered it."""

    update: int
    mode: int
    rank: int
    residual_norm: float


class ResidualTracking:
    """The residual accumulators R_n and rank growth of a
    :class:`~fuzzy_q_ros.reduced_learning.learning.ReducedValueFunction` (module docstring).

    A base of that class only: the methods work on its core, bases, ranks, growth settings and ``_residuals``, and
    are apart from it because the batching and the growth bound are a concern of their own.
    """

    def _reset_buffer(self) -> None:
        """An empty update buffer for the current ranks; the growth bounds restart from the exact norms."""
        ranks = self.ranks
        self._capacity = max(1, min(RESIDUAL_BATCH, BUFFER_ENTRIES // self.core.size))
        self._starts = np.cumsum([0, *ranks])
        self._pending = 0
        self._pending_vectors = np.empty((self._capacity, self._starts[-1]))
        self._pending_lower = np.empty((self._capacity, len(self.partitions)), dtype=np.intp)
        self._pending_weights = np.empty((self._capacity, len(self.partitions)))
        self._pending_actions = np.empty(self._capacity, dtype=np.intp)
        self._pending_scales = np.empty(self._capacity)
        self._tracked_modes = [mode for mode, (rank, size) in enumerate(zip(ranks, self.shape, strict=True))
                               if rank < size]
        self._growable = [self._can_grow(mode) for mode in range(len(ranks))]
        self._bounds = [0.0] * len(ranks)
        if self.growth_threshold is not None and self.track_residuals:
            self._bounds = [math.sqrt(float(np.vdot(r, r))) for r in self._residuals]

    def _buffer(self, firing: ReducedFiring, action: int, vectors: list[np.ndarray], scale: float) -> None:
        """Queue one update's share of the residuals; flush and grow when needed (module docstring, Cost)."""
        row = self._pending
        flat = self._pending_vectors[row]
        np.concatenate(vectors, out=flat)
        self._pending_lower[row] = firing.lower
        self._pending_weights[row] = firing.upper_weights
        self._pending_actions[row] = action
        self._pending_scales[row] = scale
        self._pending = row + 1
        grow = self.growth_threshold is not None and self._bound_crossed(flat, firing.upper_weights.tolist(), scale)
        if grow or self._pending == self._capacity:
            self._flush()
            if grow:
                self._grow_where_needed()

    def _bound_crossed(self, flat: np.ndarray, weights: list[float], scale: float) -> bool:
        """Add this update's ‖ΔR_n‖_F = |α δ| ‖ρ_n‖ ∏_{k≠n} ‖m_kʳ‖ to each mode's bound; True if a growable mode's
        bound exceeds the threshold. ``flat`` holds the N + 1 vectors end to end. Python floats: N + 1 values
        are cheaper as scalars than as a dozen tiny numpy calls."""
        squares = np.add.reduceat(flat * flat, self._starts[:-1]).tolist()
        norms = [math.sqrt(square) for square in squares]
        before, product = [], 1.0
        for norm in norms:
            before.append(product)
            product *= norm
        factor, after, crossed = abs(scale) * (1.0 + 1e-12), 1.0, False
        bounds, growable, threshold, last = self._bounds, self._growable, self.growth_threshold, len(norms) - 1
        for mode in range(last, -1, -1):
            membership = 1.0 if mode == last else 1.0 - 2.0 * weights[mode] * (1.0 - weights[mode])
            outside = math.sqrt(max(membership - squares[mode], 0.0) + BOUND_SLACK)
            bounds[mode] += factor * outside * before[mode] * after
            crossed = crossed or (growable[mode] and bounds[mode] > threshold)
            after *= norms[mode]
        return crossed

    def _flush(self) -> None:
        """R_n += Σ_t α δ_t · ρ_n^t ∘ (⊗_{k≠n} m_kʳ,t) for the buffered updates, one product per tracked mode.

        The leave-one-out products come from batched prefix and suffix outer products (3 per mode, not N).
        """
        count = self._pending
        if not count:
            return
        self._pending = 0
        vectors = [self._pending_vectors[:count, start:stop] for start, stop in zip(self._starts[:-1],
                                                                                      self._starts[1:], strict=True)]
        prefixes, suffixes = [np.ones((count, 1))], [np.ones((count, 1))]
        for vector, reverse in zip(vectors[:-1], vectors[:0:-1], strict=True):
            prefixes.append((prefixes[-1][:, :, None] * vector[:, None, :]).reshape(count, -1))
            suffixes.append((reverse[:, :, None] * suffixes[-1][:, None, :]).reshape(count, -1))
        scales = self._pending_scales[:count, None]
        rows = np.arange(count)
        n_states = len(self.partitions)
        for mode in self._tracked_modes:
            others = (prefixes[mode][:, :, None] * suffixes[-mode - 1][:, None, :]).reshape(count, -1)
            basis = self.bases[mode]
            memberships = np.zeros((count, basis.shape[0]))
            if mode < n_states:
                lower, weights = self._pending_lower[:count, mode], self._pending_weights[:count, mode]
                memberships[rows, lower] += 1.0 - weights
                memberships[rows, lower + 1] += weights
            else:
                memberships[rows, self._pending_actions[:count]] = 1.0
            residual = memberships - vectors[mode] @ basis.T
            self._residuals[mode] += (scales * residual).T @ others

    def _transform_residual(self, other: int, mode: int, matrix: np.ndarray) -> np.ndarray:
        """R_other with its core coordinates of ``mode`` multiplied by ``matrix`` (r_new, r_old)."""
        shape = [rank for k, rank in enumerate(self.ranks) if k != other]
        position = mode if mode < other else mode - 1
        shape[position] = matrix.shape[1]
        tensor = self._residuals[other].reshape(self.shape[other], *shape)
        return mode_product(tensor, matrix, position + 1).reshape(self.shape[other], -1)

    def _grow_where_needed(self) -> None:
        """Grow every mode whose exact ‖R_n‖_F exceeds the threshold (buffer flushed); reset the bounds."""
        grown = False
        for mode in range(len(self.bases)):
            norm = math.sqrt(float(np.vdot(self._residuals[mode], self._residuals[mode])))
            if norm > self.growth_threshold and self._can_grow(mode):
                grown = self._grow(mode, norm) or grown
        if grown:
            self._reset_buffer()
        else:
            self._bounds = [math.sqrt(float(np.vdot(r, r))) for r in self._residuals]

    def _can_grow(self, mode: int) -> bool:
        """Below its rank cap, and one more column (I_n entries, a core slice) fits the stored-size budget."""
        rank = self.ranks[mode]
        if rank >= self.max_ranks[mode]:
            return False
        grown = self.stored_parameters + self.core.size // rank + self.shape[mode]
        return self.max_parameters is None or grown <= self.max_parameters

    def _grow(self, mode: int, norm: float) -> bool:
        """Add the dominant direction of R_mode to U_mode, absorb R_mode along it into the core (True if grown)."""
        residual = self._residuals[mode]
        _, vectors = np.linalg.eigh(residual @ residual.T)
        direction = unit_outside(vectors[:, -1], self.bases[mode])
        if direction is None:
            return False
        coefficients = direction @ residual
        other_shape = [rank for k, rank in enumerate(self.ranks) if k != mode]
        self._append_direction(mode, direction, np.moveaxis(coefficients.reshape(1, *other_shape), 0, mode), norm)
        self._residuals[mode] = residual - np.outer(direction, coefficients)
        embed = np.eye(self.ranks[mode], self.ranks[mode] - 1)
        for other in range(len(self.bases)):
            if other != mode:
                self._residuals[other] = self._transform_residual(other, mode, embed)
        return True

    def _append_direction(self, mode: int, direction: np.ndarray, core_slice: np.ndarray, norm: float) -> None:
        """Mode ``mode`` grows by the unit column ``direction`` (orthogonal to U_mode), the core by ``core_slice``
        (one more index along ``mode``), its update metric by 1 on the diagonal; the growth is recorded."""
        self.core = np.ascontiguousarray(np.concatenate([self.core, core_slice], axis=mode))
        self.bases[mode] = np.column_stack([self.bases[mode], direction])
        self._extend_metric(mode)
        self.version += 1
        self.growths.append(RankGrowth(self.updates, mode, self.ranks[mode], norm))


def unit_outside(direction: np.ndarray, basis: np.ndarray) -> np.ndarray | None:
    """``direction`` (I,) without its part in span(``basis``) (I, r), orthogonalised twice for rounding and
    normalised; None when nothing is left outside the span."""
    for _ in range(2):
        direction = direction - basis @ (basis.T @ direction)
    length = float(np.linalg.norm(direction))
    return direction / length if length > 1e-8 else None

"""The visit counts of the ``visits`` step-size schedule in a reduced form: a rank-one model of the count tensor.

The full rule base keeps a count per rule and action, N (I_1, …, I_N, U), as large as q itself; the schedule gives
each firing rule α / (1 + N_i)^κ. A reduced form cannot hold N. It keeps its marginals instead: per mode the summed
memberships ``c_n`` (I_n,) of every visit, and the visit total T, i.e. the rank-one (independent-modes) model

    N̂ = T · (c_1 / T) ∘ … ∘ (c_N / T) ∘ (c_a / T),

whose value at the fired state is N̂(s, u) = T ∏_n (c_n · m_n(s) / T) · c_a[u] / T (O(N)). The update of a step gets the
schedule's α at that estimate: one step size per update, which keeps the update rank one (the projected update of eq. 7
in :mod:`fuzzy_q_ros.reduced_learning.learning`). Where the visits concentrate on a few joint situations the model
underestimates their counts (it spreads the marginals over every combination), so steps stay larger there than the full
learner's, never smaller; the schedule still decays everywhere as T grows. Memory: Σ I_n + U numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.refinement import Refinement, refine_consequents


class MarginalVisits:
    """Per-mode marginal visit counts and their total (module docstring); ``shape`` (I_1, …, I_N, U).

    The state modes' counts are stored stacked and zero-padded, (N, max I_n), so that an estimate and a visit are a
    few array operations rather than a loop over the modes."""

    def __init__(self, shape: Sequence[int]) -> None:
        self._sizes = tuple(int(size) for size in shape)
        self._states = np.zeros((len(self._sizes) - 1, max(self._sizes[:-1], default=1)))
        self._rows = np.arange(len(self._sizes) - 1)
        self.actions = np.zeros(self._sizes[-1])
        self.total = 0.0

    @property
    def counts(self) -> list[np.ndarray]:
        """c_n per mode, (I_n,): the state modes' (views), then the action's."""
        return [self._states[mode, :size] for mode, size in enumerate(self._sizes[:-1])] + [self.actions]

    @classmethod
    def of_counts(cls, counts: np.ndarray) -> MarginalVisits:
        """The model of a full count tensor ``counts`` (I_1, …, I_N, U): its marginals and total."""
        model = cls(counts.shape)
        for mode in range(counts.ndim - 1):
            model._states[mode, : counts.shape[mode]] = counts.sum(
                axis=tuple(k for k in range(counts.ndim) if k != mode))
        model.actions = counts.sum(axis=tuple(range(counts.ndim - 1)))
        model.total = float(counts.sum())
        return model

    def estimate(self, lower: np.ndarray, upper_weights: np.ndarray, action: int) -> float:
        """N̂(s, u) for the sparse memberships of s (lower set (N,), upper weights (N,)) and action u."""
        if self.total <= 0.0:
            return 0.0
        rows, states = self._rows, self._states
        marginals = (1.0 - upper_weights) * states[rows, lower] + upper_weights * states[rows, lower + 1]
        return float(self.actions[action]) * math.prod((marginals / self.total).tolist())

    def add(self, lower: np.ndarray, upper_weights: np.ndarray, action: int) -> None:
        """Count one visit of s with action u."""
        self._states[self._rows, lower] += 1.0 - upper_weights
        self._states[self._rows, lower + 1] += upper_weights
        self.actions[action] += 1.0
        self.total += 1.0

    def refined(self, mode: int, refinement: Refinement) -> None:
        """State mode ``mode`` gained sets: its counts are interpolated like the consequents."""
        counts = self.counts
        counts[mode] = refine_consequents(counts[mode][:, None], 0, refinement)[:, 0]
        self._sizes = tuple(c.size for c in counts)
        self._stack(counts)

    def _stack(self, counts: Sequence[np.ndarray]) -> None:
        states = counts[:-1]
        self._states = np.zeros((len(states), max((c.size for c in states), default=1)))
        for mode, c in enumerate(states):
            self._states[mode, : c.size] = c
        self.actions = np.array(counts[-1], dtype=float)

    def arrays(self) -> dict[str, np.ndarray]:
        """``visit_marginal_<k>`` per mode and ``visit_total``, for a checkpoint."""
        return {**{f"visit_marginal_{k}": c for k, c in enumerate(self.counts)}, "visit_total": np.array(self.total)}

    def restore(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Take back :meth:`arrays` (absent in checkpoints written before the model: no visits counted)."""
        if "visit_total" not in arrays:
            return
        counts = [np.asarray(arrays[f"visit_marginal_{k}"], dtype=float) for k in range(len(self._sizes))]
        if [c.shape for c in counts] != [(size,) for size in self._sizes]:
            raise FuzzyQError("visit marginals do not match the partitions")
        self._stack(counts)
        self.total = float(arrays["visit_total"])

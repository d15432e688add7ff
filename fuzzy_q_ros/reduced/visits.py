"""The visit counts of the ``visits`` step-size schedule in a reduced form: a rank-one model of the count tensor.

The full rule base keeps a count per rule and action, N (I_1, …, I_N, U), as large as q itself; the schedule gives
each firing rule α / (1 + N_i)^κ. A reduced form cannot hold N. It keeps its marginals instead: per mode the summed
memberships ``c_n`` (I_n,) of every visit, and the visit total T, i.e. the rank-one (independent-modes) model

    N̂ = T · (c_1 / T) ∘ … ∘ (c_N / T) ∘ (c_a / T),

whose value at the fired state is N̂(s, u) = T ∏_n (c_n · m_n(s) / T) · c_a[u] / T (O(N)). The update of a step
gets the schedule's α at that estimate: one step size per update, which keeps the update rank one (the projected
update of eq. 7 in :mod:`fuzzy_q_ros.reduced.learning`). Where the visits concentrate on a few joint situations the
model underestimates their counts (it spreads the marginals over every combination), so steps stay larger there
than the full learner's, never smaller; the schedule still decays everywhere as T grows. Memory: Σ I_n + U numbers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.refinement import Refinement, refine_consequents


class MarginalVisits:
    """Per-mode marginal visit counts and their total (module docstring); ``shape`` (I_1, …, I_N, U)."""

    def __init__(self, shape: Sequence[int]) -> None:
        self.counts = [np.zeros(int(size)) for size in shape]
        self.total = 0.0

    @classmethod
    def of_counts(cls, counts: np.ndarray) -> MarginalVisits:
        """The model of a full count tensor ``counts`` (I_1, …, I_N, U): its marginals and total."""
        model = cls(counts.shape)
        model.counts = [counts.sum(axis=tuple(k for k in range(counts.ndim) if k != mode))
                        for mode in range(counts.ndim)]
        model.total = float(counts.sum())
        return model

    def estimate(self, lower: np.ndarray, upper_weights: np.ndarray, action: int) -> float:
        """N̂(s, u) for the sparse memberships of s (lower set (N,), upper weights (N,)) and action u."""
        if self.total <= 0.0:
            return 0.0
        estimate = self.counts[-1][action]
        for counts, k, w in zip(self.counts[:-1], lower.tolist(), upper_weights.tolist(), strict=True):
            estimate *= ((1.0 - w) * counts[k] + w * counts[k + 1]) / self.total
        return float(estimate)

    def add(self, lower: np.ndarray, upper_weights: np.ndarray, action: int) -> None:
        """Count one visit of s with action u."""
        for counts, k, w in zip(self.counts[:-1], lower.tolist(), upper_weights.tolist(), strict=True):
            counts[k] += 1.0 - w
            counts[k + 1] += w
        self.counts[-1][action] += 1.0
        self.total += 1.0

    def refined(self, mode: int, refinement: Refinement) -> None:
        """State mode ``mode`` gained sets: its counts are interpolated like the consequents."""
        self.counts[mode] = refine_consequents(self.counts[mode][:, None], 0, refinement)[:, 0]

    def arrays(self) -> dict[str, np.ndarray]:
        """``visit_marginal_<k>`` per mode and ``visit_total``, for a checkpoint."""
        return {**{f"visit_marginal_{k}": c for k, c in enumerate(self.counts)}, "visit_total": np.array(self.total)}

    def restore(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Take back :meth:`arrays` (absent in checkpoints written before the model: no visits counted)."""
        if "visit_total" not in arrays:
            return
        counts = [np.asarray(arrays[f"visit_marginal_{k}"], dtype=float) for k in range(len(self.counts))]
        if [c.shape for c in counts] != [c.shape for c in self.counts]:
            raise FuzzyQError("visit marginals do not match the partitions")
        self.counts, self.total = counts, float(arrays["visit_total"])

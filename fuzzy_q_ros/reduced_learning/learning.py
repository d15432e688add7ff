"""Learning in the reduced form (paper §3.2): the eq. 7 TD update applied to the core, rank-adaptive.

The rule base is ``q = G ×_1 U_1 … ×_N U_N ×_{N+1} U_a`` (eq. 8) with orthonormal bases ``U_n`` (I_n, r_n) and the
action basis ``U_a`` (U, r_a). The full update of eq. 7 for a transition at state s with action u is the rank-one
tensor ``Δq = α δ · m_1 ∘ … ∘ m_N ∘ e_u`` (m_n the Ruspini membership vectors, e_u the one-hot action membership).
Its orthogonal projection onto the span of the bases is, in core coordinates,

    ΔG = α δ · (U_1ᵀ m_1) ∘ … ∘ (U_Nᵀ m_N) ∘ (U_aᵀ e_u),

i.e. the update of eq. 7 through the reduced membership vectors ``m_nʳ = U_nᵀ m_n`` of eq. 8. It costs ∏ r_n · r_a
per step. When every basis spans its whole space (r_n = I_n) the projection is the identity and reduced learning is
full learning, exactly. What the bases cannot represent is accumulated per mode and grows the ranks
(:mod:`fuzzy_q_ros.reduced_learning.residuals`).

Bases that are not orthonormal (after Method 2 or the SN/NN transforms) are made orthonormal by a QR absorbed into
the core on construction (same function). Step sizes: every schedule. ``constant`` and ``steps`` need no counts;
``visits`` takes its counts from a rank-one model of the count tensor (its per-mode marginals,
:mod:`fuzzy_q_ros.reduced_learning.visits`), since a count per rule would be a full-size tensor, and gives the whole
update one step size (so at full ranks only the other two schedules learn exactly as the full rule base does).

This module is the value function the learner calls (firing, Q̃ values, visits, the update) over modules of one job
each: how a state fires (:mod:`.firing`), the scratch bases (:mod:`.scratch`), the residuals and rank growth
(:mod:`.residuals`, :mod:`.sketch`), refinement (:mod:`.refinement`) and checkpoint I/O (:mod:`.checkpoint`, kind
``reduced_learning``, registered with :mod:`fuzzy_q_ros.core.checkpoint` on import).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg.blas import dger

from fuzzy_q_ros.core.checkpoint import register_kind
from fuzzy_q_ros.core.fuzzy_q_learning import StepSize
from fuzzy_q_ros.core.inference import RECENT_FIRINGS
from fuzzy_q_ros.core.rule_base import RuleGrid
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduced_learning import checkpoint
from fuzzy_q_ros.reduced_learning.firing import ReducedFiring, StackedBases, balanced_split, fire_reduced, stack_bases
from fuzzy_q_ros.reduced_learning.refinement import plan_mode_refinement, refined_form, refined_residual
from fuzzy_q_ros.reduced_learning.residuals import RankGrowth, ResidualTracking, unit_outside
from fuzzy_q_ros.reduced_learning.scratch import scratch_start
from fuzzy_q_ros.reduced_learning.sketch import ResidualSketch, SketchedGrowth
from fuzzy_q_ros.reduced_learning.visits import MarginalVisits
from fuzzy_q_ros.reduction.reduced_rule_base import ReducedRuleBase
from fuzzy_q_ros.reduction.refinement import refine_consequents
from fuzzy_q_ros.reduction.tensor import multi_mode_product, orthonormalise, unfold

ORTHONORMAL_ATOL = 1e-12
"""Bases with max |UᵀU − I| above this are orthonormalised (QR) on construction; others are kept bit for bit."""


class ReducedValueFunction(RuleGrid, ResidualTracking, SketchedGrowth):
    """A reduced rule base learned in its reduced form; implements the ``ValueFunction`` protocol.

    Parameters
    ----------
    core : ndarray, shape (r_1, …, r_N, r_a)
    bases : sequence of ndarray, shapes (I_n, r_n) for the N state modes, then (U, r_a) for the action mode
    partitions : sequence of RuspiniPartition, length N, partition n with I_n sets
    action_partition : RuspiniPartition with U sets
    growth_threshold : float, optional
        Grow mode n when the accumulated unrepresented update ‖R_n‖_F exceeds this (Q̃ units, > 0). ``None``:
        fixed ranks (the residuals are still tracked and reported).
    max_ranks : sequence of int, optional
        Per mode (N + 1 values) the largest rank growth may reach; default the mode sizes.
    max_parameters : int, optional
        Stored-size budget: a growth that would take :attr:`stored_parameters` above it is refused, so the budget
        goes to the modes whose residual crosses the threshold first. Default: no budget.
    track_residuals : bool
        Accumulate the unrepresented updates R_n (default). ``False`` only with fixed ranks: the updates of the
        core are the same, the R_n are not kept (cheaper per step; residual norms and profiles are unavailable).
    residual_sketch : int
        0 (default): the exact accumulators R_n (:mod:`fuzzy_q_ros.reduced_learning.residuals`). p > 0: their rank-p
        random sketches (:mod:`fuzzy_q_ros.reduced_learning.sketch`), O(Σ I_n p) per update instead of several
        core-sized products; norms and profiles are estimates, and a growth starts its new core slice at zero.
    sketch_seed : int
        Seed of the sketches' test matrices.
    update_metrics : sequence of ndarray or None, optional
        Per mode (N + 1) a symmetric positive definite (r_n, r_n) matrix M_n, or None for the identity: the update
        becomes G += α δ ⊗_n M_n m_nʳ ⊗ M_a U_a[u], the semi-gradient of eq. 7 with respect to the core of the
        bases B_n = U_n R_n (M_n = R_n R_nᵀ) rather than of the orthonormal U_n. With the bases of a coarser
        partition embedded in this one (``from_scratch(coarse=...)``) it is the coarse rule base's own eq. 7; the
        orthogonal projection instead shrinks each update by the fine sets' narrower memberships, mode after mode.
        A grown direction gets 1 on the diagonal.
    """

    checkpoint_kind = "reduced_learning"

    def __init__(
        self,
        core: np.ndarray,
        bases: Sequence[np.ndarray],
        partitions: Sequence[RuspiniPartition],
        action_partition: RuspiniPartition,
        *,
        growth_threshold: float | None = None,
        max_ranks: Sequence[int] | None = None,
        max_parameters: int | None = None,
        track_residuals: bool = True,
        residual_sketch: int = 0,
        sketch_seed: int = 0,
        update_metrics: Sequence[np.ndarray | None] | None = None,
    ) -> None:
        super().__init__(partitions, action_partition)
        core = np.asarray(core, dtype=float)
        bases = [np.asarray(basis, dtype=float) for basis in bases]
        if tuple(basis.shape[0] for basis in bases) != self.shape or core.ndim != len(self.shape):
            raise FuzzyQError(f"bases of sizes {[basis.shape[0] for basis in bases]} with a core of order {core.ndim} "
                              f"do not fit the partitions {self.shape}")
        if not all(np.allclose(basis.T @ basis, np.eye(basis.shape[1]), rtol=0, atol=ORTHONORMAL_ATOL)
                   for basis in bases):
            core, bases = orthonormalise(core, bases)
        self.core, self.bases = np.array(core, order="C"), list(bases)
        self.update_metrics = _checked_metrics(update_metrics, self.ranks)
        if growth_threshold is not None and not (math.isfinite(growth_threshold) and growth_threshold > 0):
            raise FuzzyQError(f"growth_threshold must be a finite number > 0 or None, got {growth_threshold!r}")
        self.growth_threshold = growth_threshold
        if not isinstance(track_residuals, bool) or (growth_threshold is not None and not track_residuals):
            raise FuzzyQError(f"track_residuals must be a bool, and True when ranks grow (growth_threshold "
                              f"{growth_threshold!r}), got {track_residuals!r}")
        self.track_residuals = track_residuals
        self.max_ranks = self.shape if max_ranks is None else tuple(int(rank) for rank in max_ranks)
        if len(self.max_ranks) != len(self.shape) or any(
            not rank <= maximum <= size for rank, maximum, size in zip(self.ranks, self.max_ranks, self.shape,
                                                                      strict=True)
        ):
            raise FuzzyQError(f"max_ranks {self.max_ranks} must lie between the ranks {self.ranks} and the mode sizes "
                              f"{self.shape}")
        if max_parameters is not None and (isinstance(max_parameters, bool) or not isinstance(
                max_parameters, int | np.integer) or max_parameters < self.stored_parameters):
            raise FuzzyQError(f"max_parameters must be an integer >= the stored parameters {self.stored_parameters} "
                              f"or None, got {max_parameters!r}")
        self.max_parameters = None if max_parameters is None else int(max_parameters)
        if isinstance(residual_sketch, bool) or not isinstance(residual_sketch, int) or residual_sketch < 0 or (
                residual_sketch and not track_residuals):
            raise FuzzyQError(f"residual_sketch must be an integer >= 0, and 0 when residuals are not tracked, got "
                              f"{residual_sketch!r}")
        self.sketch = ResidualSketch(self.shape, self.ranks, residual_sketch, sketch_seed) if residual_sketch else None
        exact = track_residuals and not residual_sketch
        self._residuals = [np.zeros((size, self.core.size // rank)) if exact else np.zeros((size, 0))
                           for size, rank in zip(self.shape, self.ranks, strict=True)]
        self.version = 0
        self.updates = 0
        self.visit_counts = MarginalVisits(self.shape)
        self.growths: list[RankGrowth] = []
        self._recent: list[tuple[object, ReducedFiring]] = []
        self._layout_version = -1
        self._split_version = -1
        self._sketch_version = -1
        self._reset_buffer()

    @classmethod
    def from_reduced(cls, reduced: ReducedRuleBase, partitions: Sequence[RuspiniPartition],
                     action_partition: RuspiniPartition, *, growth_threshold: float | None = None,
                     max_ranks: Sequence[int] | None = None, max_parameters: int | None = None,
                     track_residuals: bool = True, residual_sketch: int = 0) -> ReducedValueFunction:
        """From the result of :func:`fuzzy_q_ros.reduction.hosvd.hosvd` on a rule base's q (state modes, then
        action)."""
        return cls(reduced.core, reduced.bases, partitions, action_partition, growth_threshold=growth_threshold,
                   max_ranks=max_ranks, max_parameters=max_parameters, track_residuals=track_residuals,
                   residual_sketch=residual_sketch)

    @classmethod
    def from_scratch(cls, partitions: Sequence[RuspiniPartition], action_partition: RuspiniPartition,
                     ranks: Sequence[int], *, growth_threshold: float | None = None,
                     max_ranks: Sequence[int] | None = None, max_parameters: int | None = None,
                     track_residuals: bool = True, residual_sketch: int = 0, sketch_seed: int = 0,
                     coarse: Sequence[RuspiniPartition] | None = None) -> ReducedValueFunction:
        """Q̃ = 0 in the reduced form, never the full tensor: core zeros of shape ``ranks`` and, per mode, the first
        r_n of the orthonormal polynomials on the mode's centres (:mod:`.scratch`: constant, linear, …),
        the smooth functions a value function is made of first; the data then grows the ranks where they do not
        suffice. At full ranks the bases span everything and learning is full learning, exactly.

        ``coarse`` (one partition per mode, state modes then actions): start from a coarser partition's function
        class inside this fine one. Mode n's basis is the polynomial basis on the coarse centres embedded by the
        coarse memberships at the fine centres (:func:`~.scratch.embedded_basis`, the interpolation of Method 2 in
        reverse), and the updates take the coarse rule base's metric (``update_metrics``): learning is, exactly,
        the coarse reduced learner's, held in the fine partition, and rank growth adds the fine structure where
        the residuals ask for it."""
        start = scratch_start(partitions, action_partition, ranks, coarse)
        return cls(start.core, start.bases, partitions, action_partition, growth_threshold=growth_threshold,
                   max_ranks=max_ranks, max_parameters=max_parameters, track_residuals=track_residuals,
                   residual_sketch=residual_sketch, sketch_seed=sketch_seed, update_metrics=start.update_metrics)

    @property
    def ranks(self) -> tuple[int, ...]:
        """(r_1, …, r_N, r_a), current."""
        return tuple(basis.shape[1] for basis in self.bases)

    @property
    def stored_parameters(self) -> int:
        """Stored parameters: core ∏ r plus bases Σ I_n r_n (the residual accumulators are working memory)."""
        return int(self.core.size + sum(basis.size for basis in self.bases))

    @property
    def residuals(self) -> list[np.ndarray]:
        """R_n per mode, shapes (I_n, ∏_{k≠n} r_k), with every buffered update added (FuzzyQError if untracked)."""
        if not self.track_residuals:
            raise FuzzyQError("residuals are not tracked (track_residuals=False)")
        if self.sketch is not None:
            raise FuzzyQError("the residuals are sketched (residual_sketch > 0): only their estimated norms and "
                              "profiles are kept")
        self._flush()
        return self._residuals

    @property
    def residual_norms(self) -> tuple[float, ...]:
        """‖R_n‖_F per mode: the accumulated update each mode's basis could not represent (estimated when
        sketched)."""
        if self.sketch is not None:
            return self.sketch.norms()
        return tuple(float(np.linalg.norm(residual)) for residual in self.residuals)

    def residual_profile(self, mode: int) -> np.ndarray:
        """(I_n,) row norms of R_n: which antecedent sets of ``mode`` carry the unrepresented updates."""
        if self.sketch is not None:
            return self.sketch.profile(mode)
        return np.linalg.norm(self.residuals[mode], axis=1)

    def singular_values(self) -> tuple[np.ndarray, ...]:
        """The n-mode singular values of the represented tensor (r_n each, descending), from the core alone.

        With orthonormal bases they are the singular values of the core unfoldings G_(n) (eigenvalues of the
        r_n × r_n Gram matrices).
        """
        values = []
        for mode in range(self.core.ndim):
            folded = unfold(self.core, mode)
            eigenvalues = np.linalg.eigvalsh(folded @ folded.T)[::-1]
            values.append(np.sqrt(np.clip(eigenvalues, 0.0, None)))
        return tuple(values)

    def to_tensor(self) -> np.ndarray:
        """The represented consequent tensor q, shape (I_1, …, I_N, U)."""
        return multi_mode_product(self.core, self.bases)

    def firing(self, state: np.ndarray) -> ReducedFiring:
        """The sparse memberships of ``state`` (N,) (clamped to the partitions).

        The antecedents keep the last few states' firings; a repeated state gets the same ReducedFiring back, so
        its reduced memberships are computed once (a learning loop asks for s' three times).
        """
        firing = self.antecedents.firing(state)
        for known, reduced in self._recent:
            if known is firing:
                return reduced
        reduced = ReducedFiring(firing.lower, firing.upper_weights)
        if len(self._recent) >= RECENT_FIRINGS:
            del self._recent[0]
        self._recent.append((firing, reduced))
        return reduced

    def reduced_memberships(self, firing: ReducedFiring) -> list[np.ndarray]:
        """Eq. 8: m_nʳ = U_nᵀ m_n = (1 − w) U_n[k] + w U_n[k + 1] for each state mode, shapes (r_n,).

        All modes at once from the stacked bases (zero-padded to the largest rank): two gathers and one
        weighted sum, then per-mode views.
        """
        if firing.version != self.version:
            metrics = None if self.update_metrics is None else self.update_metrics[:-1]
            fire_reduced(firing, self._stacked_bases(), self._split(), metrics, self.version)
        return firing.reduced

    def q_values(self, firing: ReducedFiring) -> np.ndarray:
        """Q̃(s, A_u) for every u (eq. 8 with eq. 6's action sum at the cores), shape (U,).

        The core, viewed as the matrix (∏_{n<h} r_n, ∏_{n≥h} r_n) of :meth:`_split`, is contracted with the
        Kronecker product of the first h reduced memberships (one matrix-vector product, ∏ r), then with the rest.
        The result (r_a,) is kept on the firing and patched by every later update (:meth:`rank_adaptive_td_update`),
        so asking again after an update costs O(N r + U r_a), not ∏ r.
        """
        self.reduced_memberships(firing)
        if firing.table is None or firing.table_update != self.updates:
            partial = firing.left @ self.core.reshape(firing.left.size, -1)
            firing.table = firing.right @ partial.reshape(firing.right.size, -1)
            firing.table_update = self.updates
        return self.bases[-1] @ firing.table

    def visit(self, firing: ReducedFiring, action: int) -> None:
        """Count the visit in the marginals of the rank-one visit model (:mod:`fuzzy_q_ros.reduced_learning.visits`)."""
        self.visit_counts.add(firing.lower, firing.upper_weights, action)

    def rank_adaptive_td_update(self, firing: ReducedFiring, action: int, td_error: float, step: StepSize) -> None:
        """Eq. 7 projected on the bases: G += α δ ⊗_n m_nʳ ⊗ U_a[u]; the unrepresented part goes to R_n.

        α is ``step``'s, at the rank-one visit estimate under a decaying schedule. Then every mode whose ‖R_n‖_F
        exceeds the growth threshold grows by one (see the module docstring).
        """
        alpha = step.alpha
        if step.exponent:
            estimate = self.visit_counts.estimate(firing.lower, firing.upper_weights, action)
            alpha = step.alpha * (1.0 + estimate) ** -step.exponent
        scale = alpha * td_error
        reduced = self.reduced_memberships(firing)
        action_row = self.bases[-1][action]
        moved_action = action_row if self.update_metrics is None or self.update_metrics[-1] is None else \
            self.update_metrics[-1] @ action_row
        right = (firing.update_right[:, None] * moved_action).ravel()
        dger(scale, right, firing.update_left, a=self.core.reshape(firing.left.size, right.size).T, overwrite_a=True)
        self._patch_tables(firing, scale * moved_action)
        self.updates += 1
        if self.sketch is not None:
            self._sketch_update(firing, action, scale)
        elif self.track_residuals:
            self._buffer(firing, action, [*reduced, action_row], scale)

    td_update = rank_adaptive_td_update
    """The ``ValueFunction`` protocol's eq. 7 update: :meth:`rank_adaptive_td_update`."""

    def refine(self, mode: int, new_centres: ArrayLike) -> None:
        """Insert ``new_centres`` into state dimension ``mode`` (partition refinement, interpolated consequents).

        The represented function is unchanged at every state; the new rows of U_mode come from Method 2
        (:func:`~.refinement.refined_form`), re-orthonormalised by QR (U = Q T, the core and the other modes'
        accumulators take T along ``mode``). R_mode is interpolated like the consequents and its component
        inside the refined span is dropped, so R_mode stays orthogonal to span(U_mode).
        """
        refinement = plan_mode_refinement(self.partitions, mode, new_centres)
        self._flush()
        form = refined_form(self.core, self.bases, self.partitions, mode, refinement)
        self._set_partitions(form.partitions)
        self._recent.clear()
        self.core, self.bases, change = form.core, form.bases, form.change
        if self.sketch is not None:
            interpolated = refine_consequents(self.sketch.sketches[mode], 0, refinement)
            self.sketch.refined(mode, interpolated, self.bases[mode])
        elif self.track_residuals:
            for other in range(len(self.bases)):
                if other != mode:
                    self._residuals[other] = self._transform_residual(other, mode, change)
            self._residuals[mode] = refined_residual(self._residuals[mode], refinement, self.bases[mode])
        else:
            self._residuals[mode] = np.zeros((self.shape[mode], 0))
        self.visit_counts.refined(mode, refinement)
        if self.update_metrics is not None and self.update_metrics[mode] is not None:
            self.update_metrics[mode] = change @ self.update_metrics[mode] @ change.T
        self.max_ranks = tuple(size if k == mode else rank for k, (rank, size) in
                               enumerate(zip(self.max_ranks, self.shape, strict=True)))
        self.version += 1
        self._reset_buffer()

    def insertion_cost(self, mode: int) -> int:
        """Stored parameters :meth:`insert_set` adds to state dimension ``mode``: the interpolated row of U_mode
        (r_mode), then the new set's own column (I_mode + 1) and its core slice (∏_{k≠mode} r_k)."""
        rank = self.ranks[mode]
        return rank + self.shape[mode] + 1 + self.core.size // rank

    def insert_set(self, mode: int, centre: float) -> None:
        """Insert one antecedent set at ``centre`` into state dimension ``mode``, with a degree of freedom of its own
        (paper §3.2, rule density by Method 2; no SVD, no eigendecomposition).

        First :meth:`refine`: the new row of U_mode interpolates its neighbours' rows, so Q̃ and the visit-count
        estimate of the step size are unchanged at every state and the partition stays Ruspini. Those rows alone
        keep the old function class (every column is still piecewise linear on the old centres), so the new set's
        own direction e_j (j its index), made orthogonal to span(U_mode) (:func:`~.residuals.unit_outside`; never
        inside it, since e_j breaks the interpolation), becomes a new column of U_mode with a zero core slice: Q̃
        is still unchanged, and the updates near ``centre`` now reach a function the coarser partition could not
        hold. R_mode (or its sketch) loses its component along the new column, the other modes' accumulators get
        a zero block for it; the growth is recorded with residual norm 0. FuzzyQError when ``mode`` is not a
        state dimension, ``centre`` is an existing centre or not finite, or :meth:`insertion_cost` would take the
        stored parameters above ``max_parameters``.
        """
        if not (isinstance(mode, int | np.integer) and 0 <= mode < len(self.partitions)):
            raise FuzzyQError(f"mode {mode!r} is not a state dimension (0..{len(self.partitions) - 1})")
        if self.max_parameters is not None and self.stored_parameters + self.insertion_cost(mode) > \
                self.max_parameters:
            raise FuzzyQError(f"a set in mode {mode} needs {self.insertion_cost(mode)} more stored parameters: "
                              f"{self.stored_parameters} of max_parameters {self.max_parameters} are used")
        self.refine(mode, [centre])
        own = np.zeros(self.shape[mode])
        own[int(np.searchsorted(self.partitions[mode].centres, centre))] = 1.0
        direction = unit_outside(own, self.bases[mode])
        slice_shape = [1 if k == mode else rank for k, rank in enumerate(self.ranks)]
        self._append_direction(mode, direction, np.zeros(slice_shape), 0.0)
        if self.sketch is not None:
            self.sketch.grow(mode, direction)
        elif self.track_residuals:
            residual = self._residuals[mode]
            self._residuals[mode] = residual - np.outer(direction, direction @ residual)
            embed = np.eye(self.ranks[mode], self.ranks[mode] - 1)
            for other in range(len(self.bases)):
                if other != mode:
                    self._residuals[other] = self._transform_residual(other, mode, embed)
        self._reset_buffer()

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        """The arrays of kind ``reduced_learning`` (:func:`~.checkpoint.checkpoint_arrays`)."""
        return checkpoint.checkpoint_arrays(self)

    def checkpoint_meta(self) -> dict[str, Any]:
        """The metadata of kind ``reduced_learning`` (:func:`~.checkpoint.checkpoint_meta`)."""
        return checkpoint.checkpoint_meta(self)

    @classmethod
    def from_checkpoint(cls, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any],
                        path: Path) -> ReducedValueFunction:
        """Rebuild from :meth:`checkpoint_arrays` / :meth:`checkpoint_meta`; FuzzyQError naming ``path`` otherwise."""
        try:
            value_function = cls(**checkpoint.stored_settings(arrays, meta)._asdict())
        except KeyError as error:
            raise FuzzyQError(f"checkpoint {path}: missing entry {error} of a reduced-learning rule base") from None
        except (TypeError, ValueError) as error:
            raise FuzzyQError(f"checkpoint {path}: {error}") from None
        checkpoint.restore_progress(value_function, arrays, meta, path)
        return value_function

    def _stacked_bases(self) -> StackedBases:
        """The state bases stacked for :func:`~.firing.fire_reduced`, kept until a basis changes."""
        if self._layout_version != self.version:
            self._layout = stack_bases(self.bases[:-1])
            self._layout_version = self.version
        return self._layout

    def _extend_metric(self, mode: int) -> None:
        """Mode ``mode`` gained a basis column: its update metric gets 1 on the diagonal for it."""
        if self.update_metrics is not None and self.update_metrics[mode] is not None:
            metric = self.update_metrics[mode]
            grown = np.eye(metric.shape[0] + 1)
            grown[:-1, :-1] = metric
            self.update_metrics[mode] = grown

    def _split(self) -> int:
        """h of :func:`~.firing.balanced_split` for the current ranks, kept until a basis changes."""
        if self._split_version != self.version:
            self._head = balanced_split(self.ranks)
            self._split_version = self.version
        return self._head

    def _patch_tables(self, updated: ReducedFiring, action_update: np.ndarray) -> None:
        """After G += α δ ⊗_n m_nʳ(s) ⊗ U_a[u], the kept table of a recent firing f changes by
        α δ ∏_n ⟨m_nʳ(s), m_nʳ(f)⟩ U_a[u] (``action_update`` = α δ U_a[u]), the product of inner products being
        that of the two Kronecker factors; the tables of other firings expire."""
        for _, kept in self._recent:
            if kept.table is not None and kept.table_update == self.updates and kept.version == self.version:
                overlap = float(updated.update_left @ kept.left) * float(updated.update_right @ kept.right)
                kept.table = kept.table + overlap * action_update
                kept.table_update = self.updates + 1


def _checked_metrics(metrics: Sequence[np.ndarray | None] | None,
                     ranks: Sequence[int]) -> list[np.ndarray | None] | None:
    """The update metrics as float arrays, or None when every one is the identity; FuzzyQError when one is not a
    symmetric (r_n, r_n) matrix."""
    if metrics is None or all(metric is None for metric in metrics):
        return None
    if len(metrics) != len(ranks):
        raise FuzzyQError(f"update_metrics must give one matrix (or None) per mode ({len(ranks)}), got {len(metrics)}")
    checked: list[np.ndarray | None] = []
    for rank, given in zip(ranks, metrics, strict=True):
        metric = None if given is None else np.asarray(given, dtype=float)
        if metric is not None and (metric.shape != (rank, rank) or not np.all(np.isfinite(metric))
                                   or not np.allclose(metric, metric.T)):
            raise FuzzyQError(f"an update metric must be a finite symmetric ({rank}, {rank}) matrix")
        checked.append(metric)
    return checked


register_kind(ReducedValueFunction.checkpoint_kind, ReducedValueFunction.from_checkpoint)

"""Learning in the reduced form (paper §3.2): the eq. 7 TD update applied to the core, rank-adaptive.

The rule base is ``q = G ×_1 U_1 … ×_N U_N ×_{N+1} U_a`` (eq. 8) with orthonormal bases ``U_n`` (I_n, r_n) and the
action basis ``U_a`` (U, r_a). The full update of eq. 7 for a transition at state s with action u is the rank-one
tensor ``Δq = α δ · m_1 ∘ … ∘ m_N ∘ e_u`` (m_n the Ruspini membership vectors, e_u the one-hot action membership).
Its orthogonal projection onto the span of the bases is, in core coordinates,

    ΔG = α δ · (U_1ᵀ m_1) ∘ … ∘ (U_Nᵀ m_N) ∘ (U_aᵀ e_u),

i.e. the update of eq. 7 through the reduced membership vectors ``m_nʳ = U_nᵀ m_n`` of eq. 8. It costs ∏ r_n · r_a
per step. When every basis spans its whole space (r_n = I_n) the projection is the identity and reduced learning is
full learning, exactly.

What the bases cannot represent. The projected update misses ``Δq − ΔG ×_k U_k``. Per mode ``n`` the part lost in
that mode alone is ``α δ · ρ_n ∘ (⊗_{k≠n} m_kʳ)`` with ``ρ_n = m_n − U_n m_nʳ`` the residual of the membership
vector outside ``span(U_n)``. It is accumulated, with its sign, in ``R_n`` of shape (I_n, ∏_{k≠n} r_k): opposite
updates cancel, consistent ones add up. When ``‖R_n‖_F`` exceeds ``growth_threshold`` (in units of Q̃) mode ``n``
grows by one: the dominant left singular vector ``w`` of ``R_n`` (eigenvector of the I_n × I_n matrix
``R_n R_nᵀ``), Gram-Schmidt-orthogonalised against ``U_n`` and normalised, becomes a new column of ``U_n``, and the
core gets the new slice ``wᵀ R_n``, i.e. the accumulated update along ``w`` is absorbed rather than lost (the
brief's "core padded with zeros" would discard it). ``R_n`` keeps the rest; the other modes' accumulators get a
zero block for the new direction. Orthonormality is kept exactly, so the projection formula stays valid.

Bases that are not orthonormal (after Method 2 or the SN/NN transforms) are made orthonormal by a QR absorbed into
the core on construction (same function). Step sizes: only the constant schedule; the ``visits`` schedule needs a
visit count per rule, i.e. a full-size tensor, which is what the reduced form avoids (FuzzyQError).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.fast_adaption import orthonormalise
from fuzzy_q_ros.fuzzy_q_learning import StepSize
from fuzzy_q_ros.hosvd import ReducedRuleBase, mode_product, multi_mode_product, unfold
from fuzzy_q_ros.inference import Antecedents
from fuzzy_q_ros.refinement import plan_refinement, refine_consequents, refine_reduced
from fuzzy_q_ros.ruspini import RuspiniPartition

ORTHONORMAL_ATOL = 1e-12
"""Bases with max |UᵀU − I| above this are orthonormalised (QR) on construction; others are kept bit for bit."""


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


@dataclass(frozen=True)
class RankGrowth:
    """One growth of a mode's rank: at which update, which mode, the new rank and ‖R_n‖_F that triggered it."""

    update: int
    mode: int
    rank: int
    residual_norm: float


class ReducedValueFunction:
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
    ) -> None:
        self.antecedents = Antecedents(partitions)
        self.action_partition = action_partition
        self.shape = (*self.antecedents.shape, action_partition.size)
        core = np.asarray(core, dtype=float)
        bases = [np.asarray(basis, dtype=float) for basis in bases]
        if tuple(basis.shape[0] for basis in bases) != self.shape or core.ndim != len(self.shape):
            raise FuzzyQError(f"bases of sizes {[basis.shape[0] for basis in bases]} with a core of order {core.ndim} "
                              f"do not fit the partitions {self.shape}")
        if not all(np.allclose(basis.T @ basis, np.eye(basis.shape[1]), rtol=0, atol=ORTHONORMAL_ATOL)
                   for basis in bases):
            core, bases = orthonormalise(core, bases)
        self.core, self.bases = np.array(core), list(bases)
        if growth_threshold is not None and not (math.isfinite(growth_threshold) and growth_threshold > 0):
            raise FuzzyQError(f"growth_threshold must be a finite number > 0 or None, got {growth_threshold!r}")
        self.growth_threshold = growth_threshold
        self.max_ranks = self.shape if max_ranks is None else tuple(int(rank) for rank in max_ranks)
        if len(self.max_ranks) != len(self.shape) or any(
            not rank <= maximum <= size for rank, maximum, size in zip(self.ranks, self.max_ranks, self.shape,
                                                                      strict=True)
        ):
            raise FuzzyQError(f"max_ranks {self.max_ranks} must lie between the ranks {self.ranks} and the mode sizes "
                              f"{self.shape}")
        self.residuals = [np.zeros((size, self.core.size // rank)) for size, rank in zip(self.shape, self.ranks,
                                                                                         strict=True)]
        self.version = 0
        self.updates = 0
        self.growths: list[RankGrowth] = []

    @classmethod
    def from_reduced(cls, reduced: ReducedRuleBase, partitions: Sequence[RuspiniPartition],
                     action_partition: RuspiniPartition, *, growth_threshold: float | None = None,
                     max_ranks: Sequence[int] | None = None) -> ReducedValueFunction:
        """From the result of :func:`fuzzy_q_ros.hosvd.hosvd` on a rule base's q (state modes, then action)."""
        return cls(reduced.core, reduced.bases, partitions, action_partition, growth_threshold=growth_threshold,
                   max_ranks=max_ranks)

    @property
    def partitions(self) -> tuple[RuspiniPartition, ...]:
        """The N state partitions."""
        return self.antecedents.partitions

    @property
    def n_actions(self) -> int:
        """U."""
        return self.action_partition.size

    @property
    def ranks(self) -> tuple[int, ...]:
        """(r_1, …, r_N, r_a), current."""
        return tuple(basis.shape[1] for basis in self.bases)

    @property
    def stored_parameters(self) -> int:
        """Stored parameters: core ∏ r plus bases Σ I_n r_n (the residual accumulators are working memory)."""
        return int(self.core.size + sum(basis.size for basis in self.bases))

    @property
    def residual_norms(self) -> tuple[float, ...]:
        """‖R_n‖_F per mode: the accumulated update each mode's basis could not represent."""
        return tuple(float(np.linalg.norm(residual)) for residual in self.residuals)

    def residual_profile(self, mode: int) -> np.ndarray:
        """(I_n,) row norms of R_n: which antecedent sets of ``mode`` carry the unrepresented updates."""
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

    def action_value(self, action: int) -> float:
        """The continuous action (core of A_u) of discrete action ``action``."""
        return float(self.action_partition.centres[action])

    def firing(self, state: np.ndarray) -> ReducedFiring:
        """The sparse memberships of ``state`` (N,) (clamped to the partitions)."""
        firing = self.antecedents.firing(state)
        return ReducedFiring(firing.lower, firing.upper_weights)

    def reduced_memberships(self, firing: ReducedFiring) -> list[np.ndarray]:
        """Eq. 8: m_nʳ = U_nᵀ m_n = (1 − w) U_n[k] + w U_n[k + 1] for each state mode, shapes (r_n,)."""
        if firing.version != self.version:
            firing.reduced = [
                (1.0 - w) * basis[k] + w * basis[k + 1]
                for basis, k, w in zip(self.bases, firing.lower, firing.upper_weights, strict=False)
            ]
            firing.version = self.version
        return firing.reduced

    def q_values(self, firing: ReducedFiring) -> np.ndarray:
        """Q̃(s, A_u) for every u (eq. 8 with eq. 6's action sum at the cores), shape (U,). Cost ∏ r."""
        table = self.core.reshape(-1)
        for reduced in self.reduced_memberships(firing):
            table = reduced @ table.reshape(reduced.size, -1)
        return self.bases[-1] @ table

    def visit(self, firing: ReducedFiring, action: int) -> None:
        """Nothing to count: the reduced form keeps no per-rule visit counts (constant step size only)."""

    def td_update(self, firing: ReducedFiring, action: int, td_error: float, step: StepSize) -> None:
        """Eq. 7 projected on the bases: G += α δ ⊗_n m_nʳ ⊗ U_a[u]; the unrepresented part goes to R_n.

        Then every mode whose ‖R_n‖_F exceeds the growth threshold grows by one (see the module docstring).
        """
        if step.exponent:
            raise FuzzyQError("learning in the reduced form needs step_size_schedule='constant': per-rule visit "
                              "counts would need a full-size tensor")
        scale = step.alpha * td_error
        vectors = [*self.reduced_memberships(firing), self.bases[-1][action]]
        prefixes, suffixes = [np.ones(1)], [np.ones(1)]
        for vector, reverse in zip(vectors, reversed(vectors), strict=True):
            prefixes.append(np.multiply.outer(prefixes[-1], vector).ravel())
            suffixes.append(np.multiply.outer(reverse, suffixes[-1]).ravel())
        self.core += scale * prefixes[-1].reshape(self.core.shape)
        others = [np.multiply.outer(prefixes[mode], suffixes[-mode - 2]).ravel() for mode in range(len(vectors))]
        self._accumulate(firing, action, vectors, others, scale)
        self.updates += 1
        if self.growth_threshold is not None:
            self._grow_where_needed()

    def refine(self, mode: int, new_centres: ArrayLike) -> None:
        """Insert ``new_centres`` into state dimension ``mode`` (partition refinement, interpolated consequents).

        The represented function is unchanged at every state; the new rows of U_mode come from Method 2
        (:func:`fuzzy_q_ros.refinement.refine_reduced`), re-orthonormalised by QR (U = Q T, the core and the other
        modes' accumulators take T along ``mode``). R_mode is interpolated like the consequents and its component
        inside the refined span is dropped, so R_mode stays orthogonal to span(U_mode).
        """
        if not 0 <= mode < len(self.partitions):
            raise FuzzyQError(f"mode {mode} is not a state dimension (0..{len(self.partitions) - 1})")
        refinement = plan_refinement(self.partitions[mode], new_centres)
        refined = refine_reduced(self.core, self.bases, mode, refinement)
        partitions = [refined.partition if k == mode else p for k, p in enumerate(self.partitions)]
        self.antecedents = Antecedents(partitions)
        self.shape = (*self.antecedents.shape, self.action_partition.size)
        self.core, bases = orthonormalise(refined.core, refined.bases)
        self.bases = list(bases)
        change = bases[mode].T @ refined.bases[mode]
        for other in range(len(self.bases)):
            if other != mode:
                self.residuals[other] = self._transform_residual(other, mode, change)
        interpolated = refine_consequents(self.residuals[mode], 0, refinement)
        self.residuals[mode] = interpolated - bases[mode] @ (bases[mode].T @ interpolated)
        self.max_ranks = tuple(size if k == mode else rank for k, (rank, size) in
                               enumerate(zip(self.max_ranks, self.shape, strict=True)))
        self.version += 1

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        """``core``, ``basis_<k>``, ``residual_<k>`` per mode, ``state_centres_<n>``, ``action_centres``."""
        arrays = {"core": self.core, "action_centres": self.action_partition.centres}
        arrays.update({f"basis_{k}": basis for k, basis in enumerate(self.bases)})
        arrays.update({f"residual_{k}": residual for k, residual in enumerate(self.residuals)})
        arrays.update({f"state_centres_{n}": p.centres for n, p in enumerate(self.partitions)})
        return arrays

    def checkpoint_meta(self) -> dict[str, Any]:
        """JSON-able description: ranks, sizes, growth settings and history, update count."""
        return {
            "state_sizes": list(self.antecedents.shape), "n_actions": self.n_actions, "ranks": list(self.ranks),
            "growth_threshold": self.growth_threshold, "max_ranks": list(self.max_ranks), "updates": self.updates,
            "growths": [[g.update, g.mode, g.rank, g.residual_norm] for g in self.growths],
        }

    @classmethod
    def from_checkpoint(cls, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any],
                        path: Path) -> ReducedValueFunction:
        """Rebuild from :meth:`checkpoint_arrays` / :meth:`checkpoint_meta`; FuzzyQError naming ``path`` otherwise."""
        try:
            n_states = len(meta["state_sizes"])
            partitions = [RuspiniPartition(arrays[f"state_centres_{n}"]) for n in range(n_states)]
            bases = [arrays[f"basis_{k}"] for k in range(n_states + 1)]
            value_function = cls(arrays["core"], bases, partitions, RuspiniPartition(arrays["action_centres"]),
                                 growth_threshold=meta["growth_threshold"], max_ranks=meta["max_ranks"])
            residuals = [np.asarray(arrays[f"residual_{k}"], dtype=float) for k in range(n_states + 1)]
        except KeyError as error:
            raise FuzzyQError(f"checkpoint {path}: missing entry {error} of a reduced-learning rule base") from None
        except (TypeError, ValueError) as error:
            raise FuzzyQError(f"checkpoint {path}: {error}") from None
        if [r.shape for r in residuals] != [r.shape for r in value_function.residuals]:
            raise FuzzyQError(f"checkpoint {path}: residual accumulators do not match the ranks {value_function.ranks}")
        value_function.residuals = residuals
        value_function.updates = int(meta["updates"])
        value_function.growths = [RankGrowth(int(u), int(m), int(r), float(n)) for u, m, r, n in meta["growths"]]
        return value_function

    def _accumulate(self, firing: ReducedFiring, action: int, vectors: list[np.ndarray], others: list[np.ndarray],
                    scale: float) -> None:
        """R_n += α δ · ρ_n ∘ (⊗_{k≠n} m_kʳ) for every mode whose basis does not span its space.

        ``others[n]`` is the flattened ⊗_{k≠n} m_kʳ (from prefix and suffix outer products: 3 per mode, not N).
        """
        for mode, basis in enumerate(self.bases):
            if basis.shape[1] == basis.shape[0]:
                continue
            membership = np.zeros(basis.shape[0])
            if mode < len(firing.lower):
                k, w = firing.lower[mode], firing.upper_weights[mode]
                membership[k] += 1.0 - w
                membership[k + 1] += w
            else:
                membership[action] = 1.0
            residual = membership - basis @ vectors[mode]
            self.residuals[mode] += np.multiply.outer(scale * residual, others[mode])

    def _transform_residual(self, other: int, mode: int, matrix: np.ndarray) -> np.ndarray:
        """R_other with its core coordinates of ``mode`` multiplied by ``matrix`` (r_new, r_old)."""
        shape = [rank for k, rank in enumerate(self.ranks) if k != other]
        position = mode if mode < other else mode - 1
        shape[position] = matrix.shape[1]
        tensor = self.residuals[other].reshape(self.shape[other], *shape)
        return mode_product(tensor, matrix, position + 1).reshape(self.shape[other], -1)

    def _grow_where_needed(self) -> None:
        for mode in range(len(self.bases)):
            norm = math.sqrt(float(np.vdot(self.residuals[mode], self.residuals[mode])))
            if norm > self.growth_threshold and self.ranks[mode] < self.max_ranks[mode]:
                self._grow(mode, norm)

    def _grow(self, mode: int, norm: float) -> None:
        """Add the dominant direction of R_mode to U_mode, absorb R_mode along it into the core."""
        residual, basis = self.residuals[mode], self.bases[mode]
        _, vectors = np.linalg.eigh(residual @ residual.T)
        direction = vectors[:, -1]
        for _ in range(2):
            direction = direction - basis @ (basis.T @ direction)
        length = float(np.linalg.norm(direction))
        if length <= 1e-8:
            return
        direction /= length
        coefficients = direction @ residual
        other_shape = [rank for k, rank in enumerate(self.ranks) if k != mode]
        new_slice = np.moveaxis(coefficients.reshape(1, *other_shape), 0, mode)
        self.core = np.concatenate([self.core, new_slice], axis=mode)
        self.bases[mode] = np.column_stack([basis, direction])
        self.residuals[mode] = residual - np.outer(direction, coefficients)
        embed = np.eye(self.ranks[mode], self.ranks[mode] - 1)
        for other in range(len(self.bases)):
            if other != mode:
                self.residuals[other] = self._transform_residual(other, mode, embed)
        self.version += 1
        self.growths.append(RankGrowth(self.updates, mode, self.ranks[mode], norm))


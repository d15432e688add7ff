"""The reduced form of Method 1 (eq. 8): a rule base stored as a core tensor and one basis matrix per mode.

:class:`ReducedRuleBase` is the result type of :func:`fuzzy_q_ros.reduction.hosvd.hosvd` and of the SN/NN
transforms. With its partitions it is also a value function (inference by eq. 8, the eq. 7 update projected onto the
bases), so a reduced rule base can act, learn with a constant step size and be checkpointed as kind ``reduced``
(registered with :mod:`fuzzy_q_ros.core.checkpoint` when this module is imported).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from fuzzy_q_ros.core.checkpoint import register_kind
from fuzzy_q_ros.core.rule_base import partitions_from_arrays, state_centre_arrays
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.tensor import multi_mode_product


@dataclass(frozen=True)
class ReducedRuleBase:
    """A rule base in the reduced form of Method 1: B̂ = core ×_1 bases[0] ×_2 ... ×_N bases[N-1].

    Attributes
    ----------
    core : ndarray, shape (r_1, ..., r_N)
        The reduced consequent tensor B^r. For a rule base the last mode is the action mode.
    bases : tuple of ndarray, shapes (I_n, r_n)
        The basis matrices U_n. Orthonormal columns straight out of :func:`~fuzzy_q_ros.reduction.hosvd.hosvd`;
        after the SN/NN transforms of :mod:`fuzzy_q_ros.reduction.snnn` they are no longer orthonormal but
        represent the same tensor.
    singular_values : tuple of ndarray, shapes (I_n,)
        All n-mode singular values of the original tensor, descending, kept and discarded alike.
    error_bound : float
        Remark 2: sqrt(Σ_n Σ_{discarded i} σ_{n,i}²) ≥ ‖B − B̂‖_F ≥ max |B − B̂| ≥ max_x |f(x) − f̂(x)|.
    frobenius_error : float
        ‖B − B̂‖_F computed without rebuilding B̂ as sqrt(‖B‖_F² − ‖B^r‖_F²) (exact for orthonormal bases), clipped
        to ``error_bound``. The subtraction loses about sqrt(eps)·‖B‖_F when the error is that small.
    norm : float
        ‖B‖_F of the original tensor.
    partitions : tuple of RuspiniPartition
        The N−1 state partitions (with :func:`~fuzzy_q_ros.reduction.hosvd.reduce_rule_base`); needed to act from a
        raw state.
    action_partition : RuspiniPartition or None
        The action partition with U sets (its centres are the continuous actions).

    With partitions it implements the learner's ``ValueFunction`` protocol for acting and for learning in the
    reduced form with a constant step size: :meth:`projected_td_update` adds α·δ·m_1^r ∘ … ∘ m_{N-1}^r ∘ U_N[u] to
    the core, the orthogonal projection of eq. 7's update onto the fixed bases (for orthonormal bases). Rank-adaptive
    learning is
    :class:`fuzzy_q_ros.reduced_learning.learning.ReducedValueFunction`.
    """

    core: np.ndarray
    bases: tuple[np.ndarray, ...]
    singular_values: tuple[np.ndarray, ...]
    error_bound: float
    frobenius_error: float
    norm: float
    partitions: tuple[RuspiniPartition, ...] = ()
    action_partition: RuspiniPartition | None = None

    checkpoint_kind: ClassVar[str] = "reduced"

    @property
    def shape(self) -> tuple[int, ...]:
        """The shape (I_1, ..., I_N) of the full tensor."""
        return tuple(basis.shape[0] for basis in self.bases)

    @property
    def ranks(self) -> tuple[int, ...]:
        """The multilinear ranks (r_1, ..., r_N) kept."""
        return tuple(basis.shape[1] for basis in self.bases)

    @property
    def n_parameters(self) -> int:
        """Stored parameters: the core ∏ r_n plus the bases Σ I_n·r_n (the singular values are diagnostics)."""
        return int(self.core.size + sum(basis.size for basis in self.bases))

    def to_tensor(self) -> np.ndarray:
        """The represented tensor B̂ = core ×_n bases[n], shape (I_1, ..., I_N)."""
        return multi_mode_product(self.core, self.bases)

    def reduced_memberships(self, mode: int, memberships: np.ndarray) -> np.ndarray:
        """Eq. 8: m_n^r = U_nᵀ m_n for a dense membership vector (..., I_n) -> (..., r_n)."""
        return np.asarray(memberships, dtype=float) @ self.bases[mode]

    def q_values_dense(self, memberships: Sequence[np.ndarray]) -> np.ndarray:
        """Q̃(s, ·) from dense state memberships m_1..m_{N-1}, each (I_n,) or (B, I_n): returns (U,) or (B, U).

        Eq. 8 with the action mode left open: Q̃ = U_N (B^r ×_1 m_1^r ... ×_{N-1} m_{N-1}^r).
        """
        self._check_state_modes(len(memberships))
        reduced = [self.reduced_memberships(mode, m) for mode, m in enumerate(memberships)]
        return self._contract(reduced)

    def q_values_sparse(self, indices: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Q̃(s, ·) from sparse memberships: ``indices`` (int) and ``weights`` of shape (..., N-1, K) -> (..., U).

        Only the K non-zero memberships per dimension are touched: m_n^r = Σ_k w_{n,k} U_n[i_{n,k}] (eq. 8), so one
        state costs Σ_n K·r_n for the reduced memberships plus the core contraction (see
        :mod:`fuzzy_q_ros.reduction.cost`).
        """
        indices = np.asarray(indices)
        weights = np.asarray(weights, dtype=float)
        if indices.shape != weights.shape or indices.ndim < 2:
            raise FuzzyQError(f"indices {indices.shape} and weights {weights.shape} must share a shape (..., N, K)")
        self._check_state_modes(indices.shape[-2])
        reduced = [
            np.einsum("...k,...kr->...r", weights[..., mode, :], self.bases[mode][indices[..., mode, :]])
            for mode in range(indices.shape[-2])
        ]
        return self._contract(reduced)

    @property
    def n_actions(self) -> int:
        """U, the size of the last (action) mode."""
        return self.bases[-1].shape[0]

    def action_value(self, action: int) -> float:
        """The continuous action (core of A_u) of discrete action ``action``."""
        return float(self._action_partition().centres[action])

    def firing(self, state: np.ndarray) -> tuple[np.ndarray, ...]:
        """The reduced memberships m_n^r (r_n,) of a state (N−1,), from its two non-zero memberships per dimension."""
        if len(self.partitions) != len(self.bases) - 1:
            raise FuzzyQError("this reduced rule base has no state partitions; build it with reduce_rule_base")
        state = np.asarray(state, dtype=float)
        if state.shape != (len(self.partitions),):
            raise FuzzyQError(f"state must have shape ({len(self.partitions)},), got {state.shape}")
        reduced = []
        for partition, basis, x in zip(self.partitions, self.bases, state, strict=False):
            indices, weights = partition.sparse(x)
            reduced.append(weights @ basis[indices])
        return tuple(reduced)

    def q_values(self, firing: tuple[np.ndarray, ...]) -> np.ndarray:
        """Q̃(s, ·) of shape (U,) from :meth:`firing` (eq. 8)."""
        return self._contract(list(firing))

    def visit(self, firing: tuple[np.ndarray, ...], action: int) -> None:
        """Nothing to count: the reduced form learns with a constant step size (no per-rule visit counts)."""

    def projected_td_update(self, firing: tuple[np.ndarray, ...], action: int, td_error: float, step: Any) -> None:
        """core += α·δ·m_1^r ∘ … ∘ m_{N-1}^r ∘ U_N[u]: eq. 7 projected onto the bases; constant α only."""
        if step.exponent:
            raise FuzzyQError("a reduced rule base learns with the constant step-size schedule only")
        update = step.alpha * td_error * self.bases[-1][action]
        for m in reversed(firing):
            update = np.multiply.outer(m, update)
        np.add(self.core, update, out=self.core)

    td_update = projected_td_update
    """The ``ValueFunction`` protocol's eq. 7 update: :meth:`projected_td_update`."""

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        """``core``, ``basis_<n>``, ``singular_values_<n>``, ``state_centres_<n>``, ``action_centres`` and ``q``.

        ``q`` = :meth:`to_tensor`, so any reader of the checkpoint format finds the consequent tensor as ``q``.
        """
        arrays = {"core": self.core, "q": self.to_tensor(), "action_centres": self._action_partition().centres}
        arrays.update({f"basis_{n}": basis for n, basis in enumerate(self.bases)})
        arrays.update({f"singular_values_{n}": values for n, values in enumerate(self.singular_values)})
        return {**arrays, **state_centre_arrays(self.partitions)}

    def checkpoint_meta(self) -> dict[str, Any]:
        """Sizes, ranks, the bound, the Frobenius error and ‖B‖_F."""
        return {
            "state_sizes": [p.size for p in self.partitions], "n_actions": self.n_actions, "ranks": list(self.ranks),
            "error_bound": self.error_bound, "frobenius_error": self.frobenius_error, "norm": self.norm,
        }

    @classmethod
    def from_checkpoint(cls, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any], path: Path) -> ReducedRuleBase:
        """Rebuild from :meth:`checkpoint_arrays` / :meth:`checkpoint_meta`; FuzzyQError naming ``path`` otherwise."""
        try:
            n_states = len(meta["state_sizes"])
            reduced = cls(
                core=np.array(arrays["core"], dtype=float),
                bases=tuple(np.array(arrays[f"basis_{n}"], dtype=float) for n in range(n_states + 1)),
                singular_values=tuple(np.array(arrays[f"singular_values_{n}"], dtype=float)
                                      for n in range(n_states + 1)),
                error_bound=float(meta["error_bound"]), frobenius_error=float(meta["frobenius_error"]),
                norm=float(meta["norm"]),
                partitions=tuple(partitions_from_arrays(arrays, n_states)),
                action_partition=RuspiniPartition(arrays["action_centres"]),
            )
        except KeyError as error:
            raise FuzzyQError(f"checkpoint {path}: missing entry {error} of a reduced rule base") from None
        except (TypeError, ValueError) as error:
            raise FuzzyQError(f"checkpoint {path}: {error}") from None
        if reduced.core.shape != reduced.ranks or reduced.shape != (*meta["state_sizes"], meta["n_actions"]):
            raise FuzzyQError(f"checkpoint {path}: core {reduced.core.shape} and bases {reduced.shape} do not fit "
                              f"the recorded ranks and sizes")
        check_stored_shapes(reduced, arrays, path)
        return reduced

    def _action_partition(self) -> RuspiniPartition:
        if self.action_partition is None:
            raise FuzzyQError("this reduced rule base has no action partition; build it with reduce_rule_base")
        return self.action_partition

    def _check_state_modes(self, count: int) -> None:
        if count != len(self.bases) - 1:
            raise FuzzyQError(f"expected memberships for {len(self.bases) - 1} state dimensions, got {count}")

    def _contract(self, reduced: list[np.ndarray]) -> np.ndarray:
        """Contract the core with reduced memberships (each (r_n,) or (B, r_n)) and apply the action basis."""
        batch = reduced[0].shape[:-1]
        if not batch:
            table = self.core.reshape(-1)
            for m in reduced:
                table = m @ table.reshape(m.size, -1)
            return self.bases[-1] @ table.reshape(-1)
        rows = math.prod(batch)
        table = np.broadcast_to(self.core.reshape(1, -1), (rows, self.core.size))
        for m in reduced:
            m2 = m.reshape(rows, m.shape[-1])
            table = np.einsum("br,brj->bj", m2, table.reshape(rows, m2.shape[1], -1))
        return (table @ self.bases[-1].T).reshape(*batch, -1)


def check_stored_shapes(reduced: ReducedRuleBase, arrays: Mapping[str, np.ndarray], path: Path) -> None:
    """FuzzyQError naming the entry unless the arrays of a ``reduced`` checkpoint have the shapes its partitions
    imply: every ``basis_<n>`` (I_n, r_n), every ``singular_values_<n>`` (I_n,), ``q`` (I_1, …, I_N, U), the
    partitions' sizes being ``state_centres_<n>``'s and ``action_centres``'s."""
    sizes = (*(partition.size for partition in reduced.partitions), reduced._action_partition().size)
    expected = {**{f"basis_{n}": (size, rank) for n, (size, rank) in enumerate(zip(sizes, reduced.ranks, strict=True))},
                **{f"singular_values_{n}": (size,) for n, size in enumerate(sizes)}, "q": sizes}
    for name, shape in expected.items():
        if name not in arrays:
            raise FuzzyQError(f"checkpoint {path}: missing entry {name!r} of a reduced rule base")
        if arrays[name].shape != shape:
            raise FuzzyQError(f"checkpoint {path}: entry {name!r} has shape {arrays[name].shape}, the partitions "
                              f"imply {shape}")


register_kind(ReducedRuleBase.checkpoint_kind, ReducedRuleBase.from_checkpoint)

"""Refinement of learning in the reduced form: where the rule base takes a new antecedent set, and the reduced form
after it (paper §3.2, new sets by Method 2).

Where: the state dimension whose basis left the largest unrepresented update ‖R_n‖_F, at the midpoint of the
interval whose two sets carry the largest residual rows. How: Method 2 interpolates the new rows of U_n
(:func:`fuzzy_q_ros.reduction.refinement.refine_reduced`), so the represented Q̃ is unchanged at every state; a QR
makes the bases orthonormal again (U = Q T, the core and the other modes' coordinates along the mode take T).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike

from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduction.refinement import Refinement, plan_refinement, refine_consequents, refine_reduced
from fuzzy_q_ros.reduction.tensor import orthonormalise


class ResidualEvidence(Protocol):
    """What :func:`choose_refinement` reads of a reduced value function."""

    @property
    def partitions(self) -> Sequence[RuspiniPartition]: ...

    @property
    def residual_norms(self) -> tuple[float, ...]: ...

    def residual_profile(self, mode: int) -> np.ndarray: ...


def choose_refinement(value_function: ResidualEvidence) -> tuple[int, float]:
    """Where the refine step densifies: (state dimension, new centre).

    The state dimension with the largest ‖R_n‖_F (the update its basis could not represent), and in it the midpoint
    of the interval [c_k, c_{k+1}] whose two sets carry the largest residual rows ‖R_n[k]‖ + ‖R_n[k + 1]‖.
    FuzzyQError when no state dimension has a residual yet.
    """
    norms = value_function.residual_norms[: len(value_function.partitions)]
    if not max(norms) > 0.0:
        raise FuzzyQError("no unrepresented update measured in any state dimension: nothing says where to refine")
    mode = int(np.argmax(norms))
    profile = value_function.residual_profile(mode)
    k = int(np.argmax(profile[:-1] + profile[1:]))
    centres = value_function.partitions[mode].centres
    return mode, float(0.5 * (centres[k] + centres[k + 1]))


def plan_mode_refinement(partitions: Sequence[RuspiniPartition], mode: int, new_centres: ArrayLike) -> Refinement:
    """The refinement of state dimension ``mode`` by ``new_centres``; FuzzyQError when ``mode`` is not a state
    dimension or the centres do not fit (:func:`fuzzy_q_ros.reduction.refinement.plan_refinement`)."""
    if not 0 <= mode < len(partitions):
        raise FuzzyQError(f"mode {mode} is not a state dimension (0..{len(partitions) - 1})")
    return plan_refinement(partitions[mode], new_centres)


class RefinedForm(NamedTuple):
    """The reduced form after a refinement of one state mode, bases orthonormal again."""

    partitions: list[RuspiniPartition]
    core: np.ndarray
    """C-contiguous, (r_1, …, r_N, r_a)."""
    bases: list[np.ndarray]
    """(I_n, r_n) orthonormal, I_mode grown."""
    change: np.ndarray
    """(r_mode, r_mode) T with U_refined = Q T: the mode's core coordinates after, from those before."""


def refined_form(core: np.ndarray, bases: Sequence[np.ndarray], partitions: Sequence[RuspiniPartition], mode: int,
                 refinement: Refinement) -> RefinedForm:
    """Method 2's refinement of ``mode`` (interpolated rows of U_mode), re-orthonormalised by QR."""
    refined = refine_reduced(core, bases, mode, refinement)
    partitions = [refined.partition if k == mode else p for k, p in enumerate(partitions)]
    new_core, new_bases = orthonormalise(refined.core, refined.bases)
    change = new_bases[mode].T @ refined.bases[mode]
    return RefinedForm(partitions, np.ascontiguousarray(new_core), list(new_bases), change)


def refined_residual(residual: np.ndarray, refinement: Refinement, basis: np.ndarray) -> np.ndarray:
    """R_mode (I_n, ∏_{k≠n} r_k) of a refined mode: interpolated like the consequents, without its component inside
    span(``basis``), the refined U_mode (I_new, r_n), so that it stays orthogonal to the span."""
    interpolated = refine_consequents(residual, 0, refinement)
    return interpolated - basis @ (basis.T @ interpolated)

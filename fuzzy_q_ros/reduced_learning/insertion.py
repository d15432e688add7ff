"""Where a new antecedent set goes while learning in the reduced form: the disagreement of the greedy action between
neighbouring centres (paper §3.2, rule density added where it is needed).

A partition is too coarse where the greedy action changes between two neighbouring centres of a mode in states the
learner visits: the decision boundary lies between them, and the interpolation of the consequents puts it wherever
the two cores' values happen to cross. For state dimension n and interval [c_k, c_{k+1}] the disagreement d_{n,k} is
the fraction of M probe states whose greedy action at x_n = c_k differs from the one at x_n = c_{k+1}. The probes'
other coordinates are centres drawn in proportion to the visit marginals (:mod:`.visits`), so the probes lie where
the learner goes; the score weighs d_{n,k} by the interval's share of the visits of mode n,
(c_n[k] + c_n[k+1]) / 2T. The new set goes to the midpoint of the best interval among the modes whose insertion fits
the stored-parameter budget (:meth:`~.learning.ReducedValueFunction.insertion_cost`), and
:meth:`~.learning.ReducedValueFunction.insert_set` embeds it without an SVD and without changing Q̃.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError

if TYPE_CHECKING:
    from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction

INSERTION_PROBES = 64
"""Probe states M per interval of every state mode (each costs two Q̃ evaluations, ∏ r each)."""


@dataclass(frozen=True)
class InsertionSite:
    """Where a set is inserted: state dimension ``mode``, at ``centre``, with the interval's ``score``
    (visit-weighted greedy disagreement, in [0, 1])."""

    mode: int
    centre: float
    score: float


def interval_disagreement(value_function: ReducedValueFunction, probes: np.ndarray, mode: int) -> np.ndarray:
    """d_{mode,k} (I_mode − 1,): the fraction of ``probes`` (M, N) whose greedy action differs between
    x_mode = c_k and x_mode = c_{k+1} (ties to the lowest action, as the greedy policy breaks them)."""
    centres = value_function.partitions[mode].centres
    greedy = np.empty((centres.size, probes.shape[0]), dtype=np.intp)
    for index, centre in enumerate(centres):
        for row, probe in enumerate(probes):
            state = probe.copy()
            state[mode] = centre
            greedy[index, row] = int(np.argmax(value_function.q_values(value_function.firing(state))))
    return np.mean(greedy[:-1] != greedy[1:], axis=1)


def probe_states(value_function: ReducedValueFunction, count: int, seed: int) -> np.ndarray:
    """``count`` states (count, N) at centres drawn per mode in proportion to its visit marginal (uniformly before
    any visit), from the generator of ``seed``."""
    rng = np.random.default_rng(seed)
    counts = value_function.visit_counts.counts[: len(value_function.partitions)]
    columns = []
    for partition, marginal in zip(value_function.partitions, counts, strict=True):
        weights = marginal / marginal.sum() if marginal.sum() > 0 else None
        columns.append(partition.centres[rng.choice(partition.size, size=count, p=weights)])
    return np.column_stack(columns)


def choose_insertion(value_function: ReducedValueFunction, budget: int | None = None,
                     probes: int = INSERTION_PROBES) -> InsertionSite:
    """The best site (module docstring) among the state modes whose insertion keeps the stored parameters within
    ``budget`` (None: any); the probes are drawn from the seed ``value_function.updates``, so a run is
    reproducible. FuzzyQError when no mode fits the budget or the greedy action agrees across every interval."""
    fitting = [mode for mode in range(len(value_function.partitions)) if budget is None
               or value_function.stored_parameters + value_function.insertion_cost(mode) <= budget]
    if not fitting:
        raise FuzzyQError(f"no state mode's new set fits the budget of {budget} stored parameters "
                          f"({value_function.stored_parameters} used)")
    states = probe_states(value_function, probes, value_function.updates)
    marginals, total = value_function.visit_counts.counts, value_function.visit_counts.total
    best = InsertionSite(-1, float("nan"), 0.0)
    for mode in fitting:
        share = (marginals[mode][:-1] + marginals[mode][1:]) / (2.0 * total) if total > 0 else \
            np.full(marginals[mode].size - 1, 1.0 / (marginals[mode].size - 1))
        scores = interval_disagreement(value_function, states, mode) * share
        k = int(np.argmax(scores))
        if scores[k] > best.score:
            centres = value_function.partitions[mode].centres
            best = InsertionSite(mode, float(0.5 * (centres[k] + centres[k + 1])), float(scores[k]))
    if best.mode < 0:
        raise FuzzyQError("the greedy action agrees across every interval of every mode: nothing says where to "
                          "insert a set")
    return best

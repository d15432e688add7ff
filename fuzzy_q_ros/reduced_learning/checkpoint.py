"""Checkpoint I/O of learning in the reduced form: kind ``reduced_learning`` of :mod:`fuzzy_q_ros.core.checkpoint`.

Arrays: ``core``, ``basis_<k>`` per mode (state modes, then actions), ``state_centres_<n>``, ``action_centres``, the
visit marginals, ``update_metric_<k>`` where a mode has one, and the unrepresented updates: ``residual_<k>`` (exact)
or ``sketch_<k>`` and ``sketch_test_<k>`` (sketched). Metadata: sizes, ranks, the growth settings, the update count
and the growth history (docs/checkpoint.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np

from fuzzy_q_ros.core.inference import Antecedents
from fuzzy_q_ros.core.rule_base import partitions_from_arrays, state_centre_arrays
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.reduced_learning.residuals import RankGrowth
from fuzzy_q_ros.reduced_learning.sketch import ResidualSketch
from fuzzy_q_ros.reduced_learning.visits import MarginalVisits


class StoredLearning(Protocol):
    """What a checkpoint holds of a reduced value function (``ReducedValueFunction``)."""

    core: np.ndarray
    bases: list[np.ndarray]
    update_metrics: list[np.ndarray | None] | None
    growth_threshold: float | None
    max_ranks: tuple[int, ...]
    max_parameters: int | None
    track_residuals: bool
    sketch: ResidualSketch | None
    updates: int
    visit_counts: MarginalVisits
    growths: list[RankGrowth]
    _residuals: list[np.ndarray]

    @property
    def partitions(self) -> Sequence[RuspiniPartition]: ...

    @property
    def action_partition(self) -> RuspiniPartition: ...

    @property
    def antecedents(self) -> Antecedents: ...

    @property
    def n_actions(self) -> int: ...

    @property
    def ranks(self) -> tuple[int, ...]: ...

    @property
    def residuals(self) -> list[np.ndarray]: ...

    def _reset_buffer(self) -> None: ...


class StoredSettings(NamedTuple):
    """The construction arguments of a reduced value function as a checkpoint stores them."""

    core: np.ndarray
    bases: list[np.ndarray]
    partitions: list[RuspiniPartition]
    action_partition: RuspiniPartition
    growth_threshold: float | None
    max_ranks: list[int]
    max_parameters: int | None
    track_residuals: bool
    residual_sketch: int
    sketch_seed: int
    update_metrics: list[np.ndarray | None]


def checkpoint_arrays(value_function: StoredLearning) -> dict[str, np.ndarray]:
    """``core``, ``basis_<k>``, ``residual_<k>`` (or the sketches) per mode, ``state_centres_<n>``,
    ``action_centres``, the visit marginals."""
    vf = value_function
    arrays = {"core": vf.core, "action_centres": vf.action_partition.centres, **vf.visit_counts.arrays()}
    if vf.update_metrics is not None:
        arrays.update({f"update_metric_{k}": m for k, m in enumerate(vf.update_metrics) if m is not None})
    arrays.update({f"basis_{k}": basis for k, basis in enumerate(vf.bases)})
    if vf.sketch is not None:
        arrays.update(vf.sketch.arrays())
    elif vf.track_residuals:
        arrays.update({f"residual_{k}": residual for k, residual in enumerate(vf.residuals)})
    return {**arrays, **state_centre_arrays(vf.partitions)}


def checkpoint_meta(value_function: StoredLearning) -> dict[str, Any]:
    """JSON-able description: ranks, sizes, growth settings and history, update count."""
    vf = value_function
    return {
        "state_sizes": list(vf.antecedents.shape), "n_actions": vf.n_actions, "ranks": list(vf.ranks),
        "growth_threshold": vf.growth_threshold, "max_ranks": list(vf.max_ranks), "updates": vf.updates,
        "track_residuals": vf.track_residuals, "max_parameters": vf.max_parameters,
        "residual_sketch": 0 if vf.sketch is None else vf.sketch.width,
        "sketch_seed": 0 if vf.sketch is None else vf.sketch.seed,
        "growths": [[g.update, g.mode, g.rank, g.residual_norm] for g in vf.growths],
    }


def stored_settings(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> StoredSettings:
    """The construction arguments of :func:`checkpoint_arrays` / :func:`checkpoint_meta`; KeyError, TypeError or
    ValueError when an entry is missing or malformed. Metadata without ``track_residuals`` or ``max_parameters``
    means tracked residuals and no budget."""
    n_states = len(meta["state_sizes"])
    return StoredSettings(
        arrays["core"], [arrays[f"basis_{k}"] for k in range(n_states + 1)], partitions_from_arrays(arrays, n_states),
        RuspiniPartition(arrays["action_centres"]), meta["growth_threshold"], meta["max_ranks"],
        meta.get("max_parameters"), meta.get("track_residuals", True), int(meta.get("residual_sketch", 0)),
        int(meta.get("sketch_seed", 0)), [arrays.get(f"update_metric_{k}") for k in range(n_states + 1)])


def restore_progress(value_function: StoredLearning, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any],
                     path: Path) -> None:
    """Give a value function built from :func:`stored_settings` back its accumulated residuals (or sketches), visit
    marginals, update count and growth history; FuzzyQError naming ``path`` when they do not fit."""
    vf = value_function
    try:
        exact = vf.track_residuals and vf.sketch is None
        residuals = ([np.asarray(arrays[f"residual_{k}"], dtype=float) for k in range(len(vf.bases))] if exact
                     else vf._residuals)
        if vf.sketch is not None:
            vf.sketch.restore(arrays)
        vf.visit_counts.restore(arrays)
    except KeyError as error:
        raise FuzzyQError(f"checkpoint {path}: missing entry {error} of a reduced-learning rule base") from None
    except (TypeError, ValueError) as error:
        raise FuzzyQError(f"checkpoint {path}: {error}") from None
    if [r.shape for r in residuals] != [r.shape for r in vf._residuals]:
        raise FuzzyQError(f"checkpoint {path}: residual accumulators do not match the ranks {vf.ranks}")
    vf._residuals = residuals
    vf._reset_buffer()
    vf.updates = int(meta["updates"])
    vf.growths = [RankGrowth(int(u), int(m), int(r), float(n)) for u, m, r, n in meta["growths"]]

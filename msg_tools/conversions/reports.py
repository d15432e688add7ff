"""The learner's reports: finished episodes, n-mode singular values, HOSVD reductions and node counters."""

from __future__ import annotations

import array
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from numpy.typing import ArrayLike
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools.conversions.diagnostics import key_values, parse_count, parse_value, shown, single_status, values_of
from msg_tools.conversions.stamps import ns_to_stamp
from msg_tools.conversions.topics import EPISODE_STATUS_NAME, REDUCTION_STATUS_NAME

EPISODE_OUTCOMES = ("goal", "collision", "timeout")


def _fraction(key: str, value: float) -> float:
    """``value`` if in ``[0, 1]``; else FuzzyQError naming ``key``."""
    if not 0.0 <= value <= 1.0:
        raise FuzzyQError(f"value {key!r} must be in [0, 1], got {value}")
    return value


@dataclass(frozen=True)
class EpisodeResult:
    """One finished episode as the learner reports it; the rates are rolling over the learner's window."""

    episode: int
    outcome: str
    episode_return: float
    length: int
    success_rate: float
    collision_rate: float
    timeout_rate: float
    epsilon: float
    global_step: int


_EPISODE_INTS = ("episode", "length", "global_step")
_EPISODE_FLOATS = ("return", "success_rate", "collision_rate", "timeout_rate", "epsilon")


def encode_episodes(results: Sequence[EpisodeResult], stamp_ns: int) -> DiagnosticArray:
    """Finished episodes as the ``/fuzzy_q/episode`` DiagnosticArray, one status each (name
    :data:`EPISODE_STATUS_NAME`, message = outcome)."""
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.status = [
        DiagnosticStatus(
            name=EPISODE_STATUS_NAME,
            message=result.outcome,
            values=key_values(
                {
                    "episode": int(result.episode),
                    "outcome": result.outcome,
                    "return": float(result.episode_return),
                    "length": int(result.length),
                    "success_rate": float(result.success_rate),
                    "collision_rate": float(result.collision_rate),
                    "timeout_rate": float(result.timeout_rate),
                    "epsilon": float(result.epsilon),
                    "global_step": int(result.global_step),
                }
            ),
        )
        for result in results
    ]
    return msg


def decode_episodes(msg: DiagnosticArray) -> list[EpisodeResult]:
    """The ``/fuzzy_q/episode`` DiagnosticArray as :class:`EpisodeResult` s; malformed -> FuzzyQError."""
    if not msg.status:
        raise FuzzyQError("episode message holds no status")
    results = []
    for status in msg.status:
        if status.name != EPISODE_STATUS_NAME:
            raise FuzzyQError(f"expected statuses named {EPISODE_STATUS_NAME!r}, got {shown(status.name)}")
        if status.message not in EPISODE_OUTCOMES:
            raise FuzzyQError(
                f"episode outcome must be one of {', '.join(EPISODE_OUTCOMES)}, got {shown(status.message)}")
        values = values_of(status, _EPISODE_INTS + _EPISODE_FLOATS)
        ints = {key: parse_count(key, values[key]) for key in _EPISODE_INTS}
        floats = {key: parse_value(float, key, values[key]) for key in _EPISODE_FLOATS}
        for key in _EPISODE_FLOATS[1:]:
            _fraction(key, floats[key])
        results.append(
            EpisodeResult(
                episode=ints["episode"],
                outcome=status.message,
                episode_return=floats["return"],
                length=ints["length"],
                success_rate=floats["success_rate"],
                collision_rate=floats["collision_rate"],
                timeout_rate=floats["timeout_rate"],
                epsilon=floats["epsilon"],
                global_step=ints["global_step"],
            )
        )
    return results


def encode_singular_values(values: Sequence[ArrayLike]) -> Float64MultiArray:
    """Singular values per mode (a list of 1-D arrays, mode k first at index k) as a Float64MultiArray: data
    concatenated, ``layout.dim[k] = (mode<k>, size_k, size_k)``; non-finite or negative -> FuzzyQError."""
    modes = [np.asarray(v, dtype=np.float64) for v in values]
    if not modes or any(mode.ndim != 1 or mode.size == 0 for mode in modes):
        shapes = [mode.shape for mode in modes]
        raise FuzzyQError(f"singular values must be non-empty 1-D arrays per mode, got shapes {shapes}")
    data = np.concatenate(modes)
    if not np.all(np.isfinite(data)) or np.any(data < 0.0):
        raise FuzzyQError("singular values must be finite and >= 0")
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=f"mode{k}", size=m.size, stride=m.size) for k, m in enumerate(modes)]
    msg.data = array.array("d", data.tobytes())
    return msg


MAX_MODES = 64
"""Largest number of modes of a singular values message (a rule base has one per state dimension and the action)."""


def decode_singular_values(msg: Float64MultiArray) -> list[np.ndarray]:
    """A Float64MultiArray from :func:`encode_singular_values` as a list of (size_k,) arrays, one per mode (at most
    :data:`MAX_MODES`)."""
    dims = msg.layout.dim
    if not dims or len(dims) > MAX_MODES:
        raise FuzzyQError(f"singular values message must have 1 to {MAX_MODES} layout dimensions, got {len(dims)}")
    data = np.frombuffer(msg.data, dtype=np.float64)[msg.layout.data_offset :]
    sizes = [dim.size for dim in dims]
    labels = [dim.label for dim in dims]
    if labels != [f"mode{k}" for k in range(len(dims))]:
        raise FuzzyQError(f"singular values dimensions must be labelled mode0, mode1, ..., got {labels}")
    if sum(sizes) != data.size or 0 in sizes:
        raise FuzzyQError(f"singular values sizes {sizes} (each > 0) do not add up to the {data.size} values")
    if not np.all(np.isfinite(data)) or np.any(data < 0.0):
        raise FuzzyQError("singular values must be finite and >= 0")
    return [part.copy() for part in np.split(data, np.cumsum(sizes)[:-1])]


@dataclass(frozen=True)
class ReductionInfo:
    """One reduction report: kept rank per mode, the error bound (paper Remark 2), stored parameter counts and the
    antecedent sets per mode (the mode sizes I_1, …, I_N, U, which a refine step raises)."""

    ranks: tuple[int, ...]
    error_bound: float
    stored_full: int
    stored_reduced: int
    sets: tuple[int, ...]
    """Per mode, as many as ``ranks``, each at least its rank."""


def _counts(key: str, text: str) -> tuple[int, ...]:
    """``"r1,r2,..."`` as 1 to :data:`MAX_MODES` counts, each >= 1; else FuzzyQError naming ``key``."""
    parts = text.split(",")
    if len(parts) > MAX_MODES:
        raise FuzzyQError(f"value {key!r} must list at most {MAX_MODES} modes, got {len(parts)}")
    return tuple(parse_count(key, part, 1) for part in parts)


def _check_form(ranks: Sequence[int], sets: Sequence[int]) -> None:
    """FuzzyQError unless ``sets`` has one entry per rank, each at least its rank."""
    if len(sets) != len(ranks) or any(rank > size for rank, size in zip(ranks, sets, strict=True)):
        raise FuzzyQError(f"sets per mode {tuple(sets)} must give one mode size >= the rank for each of the ranks "
                          f"{tuple(ranks)}")


def encode_reduction(info: ReductionInfo, stamp_ns: int) -> DiagnosticArray:
    """A :class:`ReductionInfo` as the ``/fuzzy_q/reduction`` DiagnosticArray (``ranks`` and ``sets`` as
    ``n1,n2,...``); ``sets`` that do not fit the ranks -> FuzzyQError."""
    _check_form(info.ranks, info.sets)
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    ranks = ",".join(str(int(rank)) for rank in info.ranks)
    msg.status = [
        DiagnosticStatus(
            name=REDUCTION_STATUS_NAME,
            message=f"ranks {ranks}",
            values=[
                KeyValue(key="ranks", value=ranks),
                KeyValue(key="error_bound", value=repr(float(info.error_bound))),
                KeyValue(key="stored_full", value=repr(int(info.stored_full))),
                KeyValue(key="stored_reduced", value=repr(int(info.stored_reduced))),
                KeyValue(key="sets", value=",".join(str(int(size)) for size in info.sets)),
            ],
        )
    ]
    return msg


def decode_reduction(msg: DiagnosticArray) -> ReductionInfo:
    """The ``/fuzzy_q/reduction`` DiagnosticArray as a :class:`ReductionInfo`; malformed -> FuzzyQError."""
    status = single_status(msg, REDUCTION_STATUS_NAME)
    values = values_of(status, ("ranks", "sets", "error_bound", "stored_full", "stored_reduced"))
    ranks, sets = _counts("ranks", values["ranks"]), _counts("sets", values["sets"])
    _check_form(ranks, sets)
    error_bound = parse_value(float, "error_bound", values["error_bound"])
    if error_bound < 0.0:
        raise FuzzyQError(f"error_bound must be >= 0, got {error_bound}")
    return ReductionInfo(
        ranks,
        error_bound,
        parse_count("stored_full", values["stored_full"]),
        parse_count("stored_reduced", values["stored_reduced"]),
        sets,
    )


RUN_TOKEN_ENV = "FUZZY_Q_RUN_TOKEN"
"""The environment variable through which ``fuzzy_q train`` gives each node it starts the run's secret token."""


def encode_counters(name: str, counters: Mapping[str, int], stamp_ns: int, message: str = "") -> DiagnosticArray:
    """A node's counters (e.g. rejected messages per reason) as a ``/diagnostics`` DiagnosticArray.

    The status's ``hardware_id`` is the run token of :data:`RUN_TOKEN_ENV` (empty outside a training run): the
    training process takes counters only from statuses that carry its own token, so a graph it did not start cannot
    pass for one of its nodes by name. The token is in the environment, which only this user can read, not on the
    command line, which every user of the host can."""
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.status = [DiagnosticStatus(name=name, message=message, hardware_id=os.environ.get(RUN_TOKEN_ENV, ""),
                                   values=key_values(dict(counters)))]
    return msg


def decode_counters(msg: DiagnosticArray) -> dict[str, dict[str, int]]:
    """A ``/diagnostics`` DiagnosticArray of counters as ``{status name: {key: count}}``."""
    return {status.name: {kv.key: parse_value(int, kv.key, kv.value) for kv in status.values} for status in msg.status}

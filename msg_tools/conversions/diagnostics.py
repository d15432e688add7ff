"""The key-value form shared by the DiagnosticArray messages of the contract (step, episode, reduction, counters).

Numbers travel as their ``repr`` (exact for floats), flags as ``1`` / ``0``; the parsers raise FuzzyQError naming the
key, so every decoder reports a malformed value in the same words.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from fuzzy_q_ros.errors import FuzzyQError

DIAGNOSTICS_PERIOD_S = 1.0
"""Wall-time period of every node's ``/diagnostics`` counters (s)."""
SETTLE_DIAGNOSTICS = 2
"""``/diagnostics`` messages of a node to wait for after its last change: the second one is surely newer than the
change."""


def key_values(pairs: Mapping[str, object]) -> list[KeyValue]:
    """``pairs`` as KeyValues, each value as its ``repr``."""
    return [KeyValue(key=key, value=repr(value)) for key, value in pairs.items()]


def values_of(status: DiagnosticStatus, keys: Sequence[str]) -> dict[str, str]:
    """The values of ``status`` by key; a missing one of ``keys`` -> FuzzyQError."""
    values = {kv.key: kv.value for kv in status.values}
    missing = [key for key in keys if key not in values]
    if missing:
        raise FuzzyQError(f"status {shown(status.name)} lacks the values {', '.join(missing)}")
    return values


SHOWN_CHARACTERS = 40
"""Characters of a refused value quoted in an error (a value of any length may arrive)."""


def shown(text: str) -> str:
    """``text`` quoted for an error message, cut to :data:`SHOWN_CHARACTERS` characters."""
    if len(text) <= SHOWN_CHARACTERS:
        return repr(text)
    return f"{text[:SHOWN_CHARACTERS]!r}... ({len(text)} characters)"


def parse_value(kind: type, key: str, text: str) -> int | float:
    """``text`` as an ``int`` or a finite ``float`` (``kind``); else FuzzyQError naming ``key``."""
    try:
        value = kind(text)
    except ValueError:
        raise FuzzyQError(f"value {key!r} = {shown(text)} is not a {kind.__name__}") from None
    if kind is float and not math.isfinite(value):
        raise FuzzyQError(f"value {key!r} must be finite, got {shown(text)}")
    return value


MAX_COUNT = 2**53
"""Largest count a status may carry (episode and step indices, lengths, stored sizes, ranks): a float64 and rerun's
int64 timelines hold every integer up to it exactly."""


def parse_count(key: str, text: str, low: int = 0) -> int:
    """``text`` as an ``int`` in ``[low, MAX_COUNT]``; else FuzzyQError naming ``key``."""
    value = parse_value(int, key, text)
    if not low <= value <= MAX_COUNT:
        raise FuzzyQError(f"value {key!r} must be in [{low}, 2**53], got {shown(text)}")
    return value


def parse_flag(key: str, text: str) -> bool:
    """``"1"`` as True, ``"0"`` as False; else FuzzyQError naming ``key``."""
    if text not in ("0", "1"):
        raise FuzzyQError(f"value {key!r} must be '0' or '1', got {shown(text)}")
    return text == "1"


def single_status(msg: DiagnosticArray, name: str) -> DiagnosticStatus:
    """The one status of ``msg``, which must be named ``name`` (else FuzzyQError)."""
    if len(msg.status) != 1 or msg.status[0].name != name:
        names = ", ".join(shown(status.name) for status in msg.status[:4])
        raise FuzzyQError(f"expected one status named {name!r}, got {len(msg.status)}: [{names}]")
    return msg.status[0]

"""``builtin_interfaces/Time`` stamps <-> integer nanoseconds, exactly (no float on the way)."""

from __future__ import annotations

from builtin_interfaces.msg import Time

from fuzzy_q_ros.errors import FuzzyQError

NS_PER_S = 1_000_000_000
"""Nanoseconds per second."""

MAX_STAMP_NS = (2**31 - 1) * NS_PER_S + NS_PER_S - 1
"""The last instant a ``builtin_interfaces/Time`` (int32 seconds) can hold, about 68 years after 0."""


def parts_to_ns(sec: int, nanosec: int) -> int:
    """The ``(sec, nanosec)`` of a stamp as integer nanoseconds (exact; the inverse of :func:`stamp_parts`)."""
    return sec * NS_PER_S + nanosec


def stamp_to_ns(stamp: Time) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds (exact)."""
    return parts_to_ns(stamp.sec, stamp.nanosec)


def stamp_parts(ns: int) -> tuple[int, int]:
    """Integer nanoseconds in ``[0, MAX_STAMP_NS]`` as ``(sec, nanosec)`` of a ``builtin_interfaces/Time`` (exact);
    else FuzzyQError."""
    if not 0 <= ns <= MAX_STAMP_NS:
        raise FuzzyQError(f"a stamp must be in [0, {MAX_STAMP_NS}] ns (int32 seconds), got {ns}")
    return divmod(int(ns), NS_PER_S)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds in ``[0, MAX_STAMP_NS]`` as a ``builtin_interfaces/Time`` (exact); else FuzzyQError."""
    sec, nanosec = stamp_parts(ns)
    return Time(sec=sec, nanosec=nanosec)

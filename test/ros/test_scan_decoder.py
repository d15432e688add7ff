"""The learner's ScanDecoder gives what decode_scan gives, scan by scan: the same Scan for an accepted scan, the same
reason for a refused one, also when the geometry changes between scans or a scan comes as a message."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzy_q_ros.nodes.step_inputs import ScanDecoder, UnusableMessageError, decode_scan
from msg_tools import conversions as cv

BEAMS = 16


def outcome(decode, msg):
    try:
        return decode(msg)
    except UnusableMessageError as error:
        return error.reason, str(error)


def same(expected, got) -> bool:
    if not isinstance(expected, cv.Scan):
        return expected == got
    return isinstance(got, cv.Scan) and all(
        np.array_equal(a, b) and a.dtype == b.dtype if isinstance(a, np.ndarray) else a == b and type(a) is type(b)
        for a, b in zip(expected, got, strict=True))


def test_scan_decoder_matches_decode_scan() -> None:
    rng = np.random.default_rng(0)
    angle_min, increment = cv.ring_angles(BEAMS)
    decoder = ScanDecoder(BEAMS)
    accepted = 0
    for _ in range(600):
        ranges = rng.uniform(-1.0, 5.0, BEAMS)
        kind = rng.integers(5)
        if kind < 3:
            ranges[rng.integers(BEAMS)] = (np.inf, -np.inf, np.nan)[kind]
        if kind >= 3:
            ranges = np.clip(ranges, 0.0, 4.0)
        geometry = {"angle_min": angle_min, "angle_increment": increment, "range_min": 0.0,
                    "range_max": 4.0 if rng.random() < 0.9 else 5.0, "stamp_ns": int(rng.integers(0, 10**15)),
                    "scan_time": 0.1}
        msg = cv.serialize_scan(ranges, **geometry) if rng.random() < 0.95 else cv.encode_scan(ranges, **geometry)
        expected = outcome(lambda m: decode_scan(m, BEAMS), msg)
        assert same(expected, outcome(decoder, msg))
        accepted += isinstance(expected, cv.Scan)
    assert accepted > 100


def test_scan_decoder_refuses_other_beam_counts() -> None:
    angle_min, increment = cv.ring_angles(BEAMS)
    decoder = ScanDecoder(BEAMS)
    decoder(cv.serialize_scan(np.full(BEAMS, 2.0), angle_min=angle_min, angle_increment=increment, range_min=0.0,
                              range_max=4.0, stamp_ns=1))
    angle_min, increment = cv.ring_angles(8)
    with pytest.raises(UnusableMessageError, match="8 beams"):
        decoder(cv.serialize_scan(np.full(8, 2.0), angle_min=angle_min, angle_increment=increment, range_min=0.0,
                                  range_max=4.0, stamp_ns=2))

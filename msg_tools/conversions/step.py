"""``/fuzzy_q/step``: the outcome of one sim step (a DiagnosticArray of one status), message or serialized."""

from __future__ import annotations

from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools import cdr
from msg_tools.conversions.diagnostics import parse_count, parse_flag, parse_value, shown, single_status, values_of
from msg_tools.conversions.stamps import ns_to_stamp, parts_to_ns, stamp_parts, stamp_to_ns
from msg_tools.conversions.topics import STEP_STATUS_NAME

OUTCOMES = ("reset", "running", "goal", "collision", "timeout")
_FLAGS = {"reset": (False, False), "running": (False, False), "goal": (True, False), "collision": (True, False),
          "timeout": (False, True)}
"""``(terminated, truncated)`` of each outcome."""


class StepStatus(NamedTuple):
    """The outcome of one sim step (``outcome`` in :data:`OUTCOMES`; ``step`` 0 and ``reward`` 0 on reset)."""

    outcome: str
    episode: int
    step: int
    reward: float
    terminated: bool
    truncated: bool
    stamp_ns: int


def _step_values(status: StepStatus) -> tuple[tuple[str, str], ...]:
    return (
        ("episode", repr(int(status.episode))),
        ("step", repr(int(status.step))),
        ("reward", repr(float(status.reward))),
        ("terminated", "1" if status.terminated else "0"),
        ("truncated", "1" if status.truncated else "0"),
    )


def encode_step(status: StepStatus) -> DiagnosticArray:
    """A :class:`StepStatus` as the ``/fuzzy_q/step`` DiagnosticArray (numbers as ``repr``, flags ``1``/``0``)."""
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_stamp(status.stamp_ns)
    msg.status = [
        DiagnosticStatus(name=STEP_STATUS_NAME, message=status.outcome,
                         values=[KeyValue(key=key, value=value) for key, value in _step_values(status)])
    ]
    return msg


def serialize_step(status: StepStatus) -> bytes:
    """The serialized DiagnosticArray that :func:`encode_step` builds from ``status``."""
    return cdr.diagnostic_array(*stamp_parts(status.stamp_ns), "", (
        cdr.StatusFields(0, STEP_STATUS_NAME, status.outcome, "", _step_values(status)),
    ))


_STEP_KEYS = ("episode", "step", "reward", "terminated", "truncated")


def decode_step(msg: DiagnosticArray | bytes) -> StepStatus:
    """The ``/fuzzy_q/step`` DiagnosticArray (message or serialized) as a :class:`StepStatus`; malformed ->
    FuzzyQError. A step is one status of its five values: in the serialized form an array of more statuses, or a
    status of more values, is refused from its count before any of them is read (a 960 KB array of 30,000 statuses
    costs what a step costs, not 0.66 s of the learner's CPU)."""
    if isinstance(msg, bytes):
        msg = cdr.read_diagnostic_array(msg, max_statuses=1, max_values=len(_STEP_KEYS))
        stamp_ns = parts_to_ns(msg.stamp_sec, msg.stamp_nanosec)
    else:
        stamp_ns = stamp_to_ns(msg.header.stamp)
    status = single_status(msg, STEP_STATUS_NAME)
    if len(status.values) > len(_STEP_KEYS):
        raise FuzzyQError(f"a step status has the values {', '.join(_STEP_KEYS)}, got {len(status.values)} values")
    if status.message not in OUTCOMES:
        raise FuzzyQError(f"step outcome must be one of {', '.join(OUTCOMES)}, got {shown(status.message)}")
    values = values_of(status, _STEP_KEYS)
    result = StepStatus(
        status.message,
        parse_count("episode", values["episode"]),
        parse_count("step", values["step"]),
        parse_value(float, "reward", values["reward"]),
        parse_flag("terminated", values["terminated"]),
        parse_flag("truncated", values["truncated"]),
        stamp_ns,
    )
    if (result.terminated, result.truncated) != _FLAGS[result.outcome]:
        raise FuzzyQError(f"outcome {result.outcome!r} with terminated {result.terminated:d}, truncated "
                          f"{result.truncated:d}")
    if result.outcome == "reset" and (result.step, result.reward) != (0, 0.0):
        raise FuzzyQError(f"a reset has step 0 and reward 0, got step {result.step}, reward {result.reward}")
    return result

"""Metrics of a run: episode outcomes with rolling rates, and the stability of a learning curve."""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import ROLLING_WINDOW, STABILITY_TAIL

OUTCOMES = ("goal", "collision", "timeout")
"""How an episode ends: the goal reached, a collision (terminated), or the step limit (truncated)."""


class EpisodeStats:
    """Outcomes of finished episodes with rolling rates over the last ``window`` episodes."""

    def __init__(self, window: int = ROLLING_WINDOW) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise FuzzyQError(f"the rolling window must be an integer >= 1, got {window!r}")
        self.recent: deque[str] = deque(maxlen=window)
        self.totals: Counter[str] = Counter()

    def add(self, outcome: str) -> None:
        if outcome not in OUTCOMES:
            raise FuzzyQError(f"episode outcome must be one of {OUTCOMES}, got {outcome!r}")
        self.recent.append(outcome)
        self.totals[outcome] += 1

    def rates(self) -> dict[str, float]:
        """Rolling ``success_rate``, ``collision_rate``, ``timeout_rate`` (0 before any episode)."""
        n = max(len(self.recent), 1)
        counts = Counter(self.recent)
        return {"success_rate": counts["goal"] / n, "collision_rate": counts["collision"] / n,
                "timeout_rate": counts["timeout"] / n}


def stability(curve: Sequence[dict[str, float]], tail: float = STABILITY_TAIL) -> dict[str, float]:
    """Best rolling success over the whole curve and the lowest over the last ``tail`` of the steps."""
    if not curve:
        raise FuzzyQError("stability needs a non-empty learning curve")
    last = curve[-1]["global_step"]
    first = curve[0]["global_step"]
    cut = last - tail * (last - first)
    best = max(point["success_rate"] for point in curve)
    tail_values = [point["success_rate"] for point in curve if point["global_step"] >= cut]
    return {"best_success_rate": best, "tail_min_success_rate": min(tail_values),
            "tail_drop": best - min(tail_values)}


def windowed_curve(episodes: Sequence[Mapping[str, Any]], window: int) -> list[dict[str, float]]:
    """The success rate over each run of ``window`` consecutive episodes, as a learning curve for :func:`stability`.

    ``episodes`` are per-episode records with ``outcome`` and ``global_step`` (in order); point i covers episodes
    i - window + 1 … i and carries the ``global_step`` of episode i. Returns an empty list for fewer episodes.
    """
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise FuzzyQError(f"window must be an integer >= 1, got {window!r}")
    goals = np.cumsum([0] + [episode["outcome"] == "goal" for episode in episodes])
    return [{"global_step": episodes[i]["global_step"],
             "success_rate": float(goals[i + 1] - goals[i + 1 - window]) / window}
            for i in range(window - 1, len(episodes))]




def steps_to(curve: Sequence[tuple[int, float]], level: float) -> int | None:
    """The learning steps of the first point of a held-out ``curve`` ((steps, success) in order) at or above
    ``level``; None when it never gets there."""
    return next((int(steps) for steps, success in curve if success >= level), None)

"""Parallel efficiency of `fuzzy_q sweep` on this machine: trials per second with 1 and 2 workers of a local Ray,
and Ray's overhead per trial on tiny trials.

Small trials (``SMALL``: a few thousand learning steps, about a second each) run as one sweep with 1 worker and one
with 2, alternating, into fresh result directories; ``efficiency_2_workers`` is the 2-worker rate over twice the
1-worker rate (1.0: perfect scaling). Tiny trials (``TINY``: 50 steps, one evaluation episode) are timed in process
one after another and through a 1-worker sweep; the difference per trial is Ray's overhead (task submission,
scheduling, result transfer and the results file). Ray's start-up is timed apart and left out of the rates.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from fuzzy_q_ros.experiments.trial import Trial, run_trial
from fuzzy_q_ros.orchestration import sweep

NAME = "sweep"
TARGETS = {"efficiency_2_workers": ">= 0.7"}
SMALL = {"steps": 3000, "eval_episodes": 10}
TINY = {"steps": 50, "eval_episodes": 1}
FULL = {"small_trials": 8, "tiny_trials": 40, "rounds": 3}
QUICK = {"small_trials": 4, "tiny_trials": 10, "rounds": 1}


def _rate(trials: list[Trial], workers: int) -> tuple[float, float]:
    """(trials per second from the first submission to the last result, Ray's start-up in seconds) of one fresh
    sweep."""
    with tempfile.TemporaryDirectory() as out:
        report = sweep.run_sweep(trials, Path(out), workers=workers, progress=False)
    return len(trials) / report.run_seconds, report.startup_seconds


def run(quick: bool) -> dict:
    settings = QUICK if quick else FULL
    small = [Trial(seed=seed, **SMALL) for seed in range(settings["small_trials"])]
    tiny = [Trial(seed=seed, **TINY) for seed in range(settings["tiny_trials"])]
    rates: dict[int, list[float]] = {1: [], 2: []}
    startups = []
    for _ in range(settings["rounds"]):
        for workers in (1, 2):
            rate, startup = _rate(small, workers)
            rates[workers].append(rate)
            startups.append(startup)
    began = time.perf_counter()
    for trial in tiny:
        run_trial(trial)
    in_process = (time.perf_counter() - began) / len(tiny)
    tiny_rate, _ = _rate(tiny, 1)
    one, two = statistics.median(rates[1]), statistics.median(rates[2])
    return {
        "metrics": {
            "trials_per_s_1_worker": one,
            "trials_per_s_2_workers": two,
            "efficiency_2_workers": two / (2 * one),
            "ray_overhead_ms_per_trial": 1e3 * (1 / tiny_rate - in_process),
            "ray_startup_s": statistics.median(startups),
        },
        "data": {"settings": settings, "small": SMALL, "tiny": TINY, "rates": rates,
                 "tiny_in_process_s": in_process, "tiny_through_ray_s": 1 / tiny_rate},
    }

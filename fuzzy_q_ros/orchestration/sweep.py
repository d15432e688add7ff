"""A sweep of in-process trials on Ray: a local Ray by default, or an existing cluster.

Each :class:`~fuzzy_q_ros.experiments.trial.Trial` is one Ray task of one CPU. A task whose worker dies or whose
trial raises is retried once by Ray (``max_retries=1``, ``retry_exceptions=True``); a trial that fails again is
written to the results with ``status: failed`` and its error, and reported, never dropped. Every result is appended
to ``trials.jsonl`` as soon as it arrives, so a sweep that is stopped and started again runs only the trials that
have no ``done`` row (resumable); ``trials.csv`` is the same table, one row per trial, rewritten at the end.

A local Ray binds to 127.0.0.1 and runs ``workers`` tasks at once; with ``address`` (or ``RAY_ADDRESS``) the sweep
joins a running cluster (``ray start --head`` on one host, ``ray start --address HEAD:PORT`` on the others, each
with this package installed in the same environment) and the cluster's CPUs set the parallelism.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.experiments.trial import Trial, run_trial

RESULTS = "trials.jsonl"
TABLE = "trials.csv"
METRICS = ("success_rate", "collision_rate", "timeout_rate", "stored_parameters", "learned_steps", "episodes",
           "train_seconds", "train_cpu_seconds", "seconds", "host", "worker_pid")
"""The measured columns of ``trials.csv``, after ``trial_id`` and ``status`` and before the parameters."""


@dataclass
class SweepReport:
    """What a sweep did."""

    trials: int
    skipped: int
    """Trials already ``done`` in the results file."""
    done: int
    failed: list[dict[str, Any]] = field(default_factory=list)
    """The rows of the trials that failed twice (``trial_id``, ``parameters``, ``error``)."""
    seconds: float = 0.0
    """Wall time of the whole sweep."""
    startup_seconds: float = 0.0
    """Of which starting or joining Ray."""
    run_seconds: float = 0.0
    """Of which from the first submitted trial to the last result."""
    address: str = "local"

    def to_dict(self) -> dict[str, Any]:
        return {"trials": self.trials, "skipped": self.skipped, "done": self.done, "failed": len(self.failed),
                "failed_trials": [row["trial_id"] for row in self.failed], "seconds": self.seconds,
                "startup_seconds": self.startup_seconds, "run_seconds": self.run_seconds, "address": self.address}


def rows(out: Path) -> dict[str, dict[str, Any]]:
    """The latest row of every trial in ``out/trials.jsonl`` (a ``done`` row is never replaced by a failure)."""
    path = out / RESULTS
    latest: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return latest
    for number, line in enumerate(path.read_text().splitlines(), 1):
        try:
            row = json.loads(line)
            key = row["trial_id"]
        except (json.JSONDecodeError, KeyError, TypeError):
            raise FuzzyQError(f"{path}:{number} is not a trial result row; remove the line or the file") from None
        if latest.get(key, {}).get("status") != "done":
            latest[key] = row
    return latest


def run_sweep(trials: Sequence[Trial], out: Path, *, address: str | None = None, workers: int = 2,
              progress: bool = True) -> SweepReport:
    """Run every trial of ``trials`` that ``out`` holds no ``done`` row for; write the results (module docstring)."""
    if workers < 1:
        raise FuzzyQError(f"workers must be >= 1, got {workers}")
    out.mkdir(parents=True, exist_ok=True)
    finished = {key for key, row in rows(out).items() if row.get("status") == "done"}
    todo = [trial for trial in trials if trial.trial_id not in finished]
    address = address or os.environ.get("RAY_ADDRESS") or None
    report = SweepReport(len(trials), len(trials) - len(todo), 0, address=address or "local")
    began = time.monotonic()
    if todo:
        with _ray(address, workers) as ray, (out / RESULTS).open("a") as results, _bar(len(todo), progress) as bar:
            started = time.monotonic()
            report.startup_seconds = started - began
            task = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=True)(run_trial)
            pending = {task.remote(trial): trial for trial in todo}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                trial = pending.pop(ready[0])
                try:
                    row = {"status": "done", **ray.get(ready[0]).to_dict()}
                    report.done += 1
                except ray.exceptions.RayError as error:
                    row = {"status": "failed", "trial_id": trial.trial_id, "parameters": trial.parameters(),
                           "error": str(error).strip().splitlines()[-1]}
                    report.failed.append(row)
                results.write(json.dumps(row) + "\n")
                results.flush()
                bar.update(1)
            report.run_seconds = time.monotonic() - started
    report.seconds = time.monotonic() - began
    write_table(out)
    return report


def write_table(out: Path) -> Path:
    """``out/trials.csv`` from ``out/trials.jsonl``: one row per trial, the parameters flattened."""
    table = list(rows(out).values())
    parameters = sorted({name for row in table for name in _flat(row.get("parameters", {}))})
    path = out / TABLE
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["trial_id", "status", *METRICS, *parameters, "error"])
        for row in table:
            flat = _flat(row.get("parameters", {}))
            writer.writerow([row["trial_id"], row["status"], *(row.get(name, "") for name in METRICS),
                             *(flat.get(name, "") for name in parameters), row.get("error", "")])
    return path


def _flat(parameters: dict[str, Any]) -> dict[str, Any]:
    """``design`` and ``hyper`` as ``design.x`` / ``hyper.x`` columns; lists as comma-separated text."""
    flat: dict[str, Any] = {}
    for name, value in parameters.items():
        if isinstance(value, dict):
            flat.update({f"{name}.{key}": item for key, item in value.items()})
        else:
            flat[name] = ",".join(map(str, value)) if isinstance(value, list) else value
    return flat


@contextlib.contextmanager
def _ray(address: str | None, workers: int) -> Iterator[Any]:
    """An initialised Ray (local on 127.0.0.1, or the cluster at ``address``), shut down on exit."""
    try:
        import ray
    except ImportError:
        raise FuzzyQError("fuzzy_q sweep needs Ray: pip install -e '.[sweep]'") from None
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    options: dict[str, Any] = {"log_to_driver": False, "configure_logging": False}
    if address:
        options["address"] = address
    else:
        options.update(num_cpus=workers, include_dashboard=False, _node_ip_address="127.0.0.1")
    try:
        ray.init(**options)
    except (ConnectionError, ValueError, RuntimeError) as error:
        raise FuzzyQError(f"cannot start or join Ray ({address or 'local'}): {error}") from None
    try:
        yield ray
    finally:
        ray.shutdown()


@contextlib.contextmanager
def _bar(total: int, shown: bool) -> Iterator[Any]:
    from tqdm import tqdm

    with tqdm(total=total, desc="fuzzy_q sweep", unit="trial", file=sys.stderr, disable=not shown) as bar:
        yield bar


def groups(table: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The ``done`` rows grouped by their parameters apart from the training seed, keyed by a readable label."""
    grouped: dict[str, list[dict[str, Any]]] = {}
    for row in table:
        if row.get("status") == "done":
            flat = {name: value for name, value in _flat(row["parameters"]).items() if name != "seed"}
            grouped.setdefault(", ".join(f"{name}={value}" for name, value in sorted(flat.items())), []).append(row)
    return grouped


def plot(out: Path) -> list[Path]:
    """``success_vs_steps.png`` (the rolling training success of every group, mean over its seeds with a 95 % band)
    and ``success_vs_parameters.png`` (greedy success against stored parameters, mean and 95 % interval per group),
    from ``out/trials.jsonl``; needs matplotlib (the ``bench`` extra)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    grouped = groups(list(rows(out).values()))
    if not grouped:
        raise FuzzyQError(f"{out / RESULTS} holds no finished trial to plot")
    labels = {label: f"G{i}" for i, label in enumerate(grouped)}
    figure, axis = plt.subplots(figsize=(8, 4.5))
    for label, members in grouped.items():
        end = min(max(step for step, _ in row["curve"]) for row in members if row["curve"])
        grid = np.linspace(0, end, 60)
        curves = np.array([np.interp(grid, *np.array(row["curve"]).T) for row in members if row["curve"]])
        mean, half = curves.mean(axis=0), half_width(curves)
        axis.plot(grid, mean, label=f"{labels[label]} (n={len(curves)})")
        axis.fill_between(grid, mean - half, mean + half, alpha=0.2)
    axis.set(xlabel="learning steps", ylabel="rolling training success", ylim=(0, 1))
    axis.legend(fontsize=7)
    paths = [out / "success_vs_steps.png", out / "success_vs_parameters.png"]
    figure.tight_layout()
    figure.savefig(paths[0], dpi=110)
    figure, axis = plt.subplots(figsize=(8, 4.5))
    for label, members in grouped.items():
        success = np.array([row["success_rate"] for row in members])
        axis.errorbar(np.mean([row["stored_parameters"] for row in members]), success.mean(),
                      yerr=half_width(success[:, None])[0], fmt="o", capsize=3, label=labels[label])
    axis.set(xscale="log", xlabel="stored parameters", ylabel="greedy success (held-out seeds)", ylim=(0, 1))
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(paths[1], dpi=110)
    plt.close("all")
    (out / "groups.txt").write_text("".join(f"{labels[label]}: {label}\n" for label in grouped))
    return paths


def half_width(samples: Any) -> Any:
    """The half-width of the 95 % confidence interval of the mean of ``samples`` over axis 0 (Student t; 0 for one
    sample): a float for a sequence of numbers, an array for an array of curves."""
    import numpy as np
    from scipy import stats

    samples = np.asarray(samples, dtype=float)
    n = samples.shape[0]
    width = (np.zeros(samples.shape[1:]) if n < 2
             else stats.t.ppf(0.975, n - 1) * samples.std(axis=0, ddof=1) / np.sqrt(n))
    return float(width) if width.ndim == 0 else width

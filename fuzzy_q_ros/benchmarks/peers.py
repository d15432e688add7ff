"""The fuzzy learners beside tuned peers on the same task, through the sweep runner (`fuzzy_q sweep`, Ray).

Protocol (:data:`FULL`): the fuzzy learners (the full rule base, its HOSVD at the default ranks, and the reduced
form learned from Q̃ = 0, ``scratch``) for the default 300,000 steps on 5 training seeds; SB3 DQN, PPO and TD3 with
RL Baselines3 Zoo hyper-parameters (:mod:`fuzzy_q_ros.experiments.peers`; DQN's tuned by a sweep instead:
:data:`TUNED`), each on the fuzzy learner's features and on the raw observation, on 3 training seeds, at equal
environment steps (300,000) and at equal wall-clock (the 10 minutes `make run` may take on 2 cores, counted on the
trial process's CPU time: :data:`~fuzzy_q_ros.experiments.peers.budget_clock`). Every trial is evaluated greedily on
the same 500 held-out worlds (seeds :data:`PEERS_EVAL_SEED` + i). For each row: mean success with its 95 % interval
(Student t over the training seeds), stored parameters, steps, wall time.

The trials' results are kept in ``bench/results/peers/trials.jsonl`` (resumable: a run continues where the last
stopped, so the protocol can be completed over several runs or on a cluster with ``RAY_ADDRESS``); the metrics are
computed from the finished trials, and ``data.complete`` says whether every trial of the protocol has finished.
"""

from __future__ import annotations

import statistics
import tempfile
import warnings
from pathlib import Path
from typing import Any, NamedTuple

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.experiments.trial import Trial
from fuzzy_q_ros.navigation.defaults import DEFAULT_STEPS, OBSERVATIONS, PEERS, TRIAL_LEARNERS

NAME = "peers"
TARGETS = {"success_fql_full_minus_best_peer": ">= 0"}
PEERS_EVAL_SEED = 8 * 10**6
"""Held-out evaluation worlds of this protocol (apart from the seeds used while developing the learners)."""
WALL_SECONDS = 600.0
FULL = {"steps": DEFAULT_STEPS, "fuzzy_seeds": 5, "peer_seeds": 3, "eval_episodes": 500, "wall_seconds": WALL_SECONDS}
QUICK = {"steps": 1200, "fuzzy_seeds": 2, "peer_seeds": 1, "eval_episodes": 5, "wall_seconds": 2.0}
BUDGETS = ("steps", "wall")
"""A peer row's budget: equal environment steps, or equal wall-clock (:data:`WALL_SECONDS`)."""
RESULTS = Path(__file__).resolve().parents[2] / "bench" / "results" / "peers"
TUNED: dict[str, dict[str, Any]] = {
    "dqn": {"learning_rate": 0.00014988722022362996, "gamma": 0.99, "target_update_interval": 10000,
            "exploration_fraction": 0.5, "exploration_final_eps": 0.05, "batch_size": 32, "net_arch": [64, 64]},
}
"""The peers whose zoo entry fails on this task, with the overrides of the best trial of their tuning sweep
(``bench/sweeps/dqn_tuning.yaml``: greedy success on validation worlds 9·10^6 + i, apart from :data:`PEERS_EVAL_SEED`;
results in ``bench/results/dqn_tuning/``, reasons in ``docs/decisions/0021-peers-protocol.md``)."""


class WelchInterval(NamedTuple):
    """Welch's test of the difference of two rows' mean successes."""

    ci95: float
    """Half-width of the 95 % interval of the difference."""
    p: float
    """Two-sided p-value of no difference."""


def protocol(settings: dict[str, Any]) -> list[Trial]:
    """Every trial of the protocol (module docstring)."""
    common = {"eval_episodes": settings["eval_episodes"], "eval_seed": PEERS_EVAL_SEED}
    trials = [Trial(learner=learner, seed=seed, steps=settings["steps"], **common)
              for learner in TRIAL_LEARNERS for seed in range(settings["fuzzy_seeds"])]
    for peer in PEERS:
        for observation in OBSERVATIONS:
            for seed in range(settings["peer_seeds"]):
                for wall_seconds in (0.0, settings["wall_seconds"]):
                    trials.append(Trial(learner=peer, observation=observation, seed=seed, steps=settings["steps"],
                                        wall_seconds=wall_seconds, hyper=TUNED.get(peer, {}), **common))
    return trials


def row_name(parameters: dict[str, Any]) -> str:
    """``fql_full``, ``fql_reduced``, ``fql_scratch``, or ``<peer>_<observation>_<budget>`` (:data:`BUDGETS`)."""
    learner = parameters["learner"]
    if learner not in PEERS:
        return f"fql_{learner}"
    return f"{learner}_{parameters['observation']}_{BUDGETS[1] if parameters['wall_seconds'] else BUDGETS[0]}"


def grouped(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The finished trial rows by :func:`row_name`, each group in training-seed order."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        if row.get("status") == "done":
            groups.setdefault(row_name(row["parameters"]), []).append(row)
    return {name: sorted(members, key=lambda row: row["parameters"]["seed"]) for name, members in groups.items()}


def welch(first: list[float], second: list[float]) -> WelchInterval | None:
    """Welch's 95 % interval and two-sided p-value of mean(``first``) - mean(``second``) (unequal variances; scipy's
    ``ttest_ind``, whose precision warning on a side of identical values, say three seeds at 0 %, is moot: that side's
    variance is exactly 0); None when a side has fewer than 2 samples or neither side any spread (no interval
    exists)."""
    from scipy import stats

    if min(len(first), len(second)) < 2 or statistics.pvariance(first) + statistics.pvariance(second) == 0:
        return None
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        test = stats.ttest_ind(first, second, equal_var=False)
    interval = test.confidence_interval(0.95)
    return WelchInterval(float(interval.high - interval.low) / 2, float(test.pvalue))


def table(groups: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, float]]:
    """Per row name of :func:`grouped` trial rows: mean success, its 95 % half-width, n, and the medians of stored
    parameters, steps, seconds."""
    from fuzzy_q_ros.orchestration.sweep import half_width

    return {name: {"success": statistics.fmean(r["success_rate"] for r in members),
                   "success_ci95": half_width([r["success_rate"] for r in members]),
                   "n": len(members),
                   "stored_parameters": statistics.median(r["stored_parameters"] for r in members),
                   "steps": statistics.median(r["learned_steps"] for r in members),
                   "seconds": statistics.median(r["train_seconds"] for r in members)}
            for name, members in sorted(groups.items())}


def run(quick: bool) -> dict:
    """Run every trial of the protocol not yet finished (the full form resumes :data:`RESULTS`), then
    :func:`summarise`."""
    from fuzzy_q_ros.orchestration import sweep

    settings = QUICK if quick else FULL
    trials = protocol(settings)
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) if quick else RESULTS
        report = sweep.run_sweep(trials, out, progress=False)
        return summarise(settings, out, failed=len(report.failed))


def summarise(settings: dict[str, Any], out: Path, failed: int = 0) -> dict:
    """The metrics and data of the protocol of ``settings`` from the finished trials in ``out`` (``failed``: the
    trials that failed in the last run), without running any. The best peer is taken over every peer row, and again
    over the rows at equal steps and at equal wall-clock (:data:`BUDGETS`). The full rule base's lead over the best
    peer, and the best fuzzy row's over the best peer of each budget, come with Welch's 95 % interval and p-value
    (:func:`welch`; absent where no interval exists). Raises :class:`FuzzyQError` when a fuzzy learner or every peer
    has no finished trial yet (no figure to report; the finished trials stay in ``out``)."""
    from fuzzy_q_ros.orchestration import sweep

    trials = protocol(settings)
    finished = {key: row for key, row in sweep.rows(out).items() if key in {t.trial_id for t in trials}}
    groups = grouped(list(finished.values()))
    rows = table(groups)
    peers = {name: values for name, values in rows.items() if not name.startswith("fql_")}
    absent = [f"fql_{learner}" for learner in TRIAL_LEARNERS if f"fql_{learner}" not in rows]
    if absent or not peers:
        raise FuzzyQError(f"peers: no finished trial of {', '.join(absent + ([] if peers else ['any peer']))} in "
                          f"{out}; the finished trials are kept there: run `fuzzy_q bench peers` again to finish")
    scopes = {"": list(peers), **{f"_{budget}": [name for name in peers if name.endswith(f"_{budget}")]
                                  for budget in BUDGETS}}
    best = {suffix: max(names, key=lambda name: peers[name]["success"], default=None)
            for suffix, names in scopes.items()}
    best_fql = max((f"fql_{learner}" for learner in TRIAL_LEARNERS), key=lambda name: rows[name]["success"])
    samples = {name: [row["success_rate"] for row in members] for name, members in groups.items()}
    leads = {"success_fql_full_minus_best_peer": ("fql_full", best[""]),
             **{f"success_best_fql_minus_best_peer{budget}": (best_fql, name)
                for budget, name in best.items() if budget and name}}
    tests = {metric: welch(samples[fuzzy], samples[peer]) for metric, (fuzzy, peer) in leads.items()}
    done = sum(row.get("status") == "done" for row in finished.values())
    return {
        "metrics": {
            **{f"success_fql_{learner}{suffix}": rows[f"fql_{learner}"][key] for learner in TRIAL_LEARNERS
               for suffix, key in (("", "success"), ("_ci95", "success_ci95"))},
            **{f"success_best_peer{budget}{suffix}": peers[name][key] for budget, name in best.items() if name
               for suffix, key in (("", "success"), ("_ci95", "success_ci95"))},
            **{metric: rows[fuzzy]["success"] - rows[peer]["success"] for metric, (fuzzy, peer) in leads.items()},
            **{f"{metric}_{field}": value for metric, test in tests.items() if test
               for field, value in test._asdict().items()},
            "trials_done": done, "trials_failed": failed,
        },
        "data": {**{f"best_peer{budget}": name for budget, name in best.items()}, "best_fql": best_fql, "rows": rows,
                 "settings": settings, "eval_seed_first": PEERS_EVAL_SEED, "trials": len(trials),
                 "complete": done == len(trials) and not failed},
    }


def plot(result: dict, out_dir: Path) -> list[Path]:
    """Mean greedy success of every row with its 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["data"]["rows"]
    names = list(rows)
    figure, axis = plt.subplots(figsize=(9, 4.5))
    axis.barh(names, [rows[n]["success"] for n in names], xerr=[rows[n]["success_ci95"] for n in names],
              color=["tab:green" if n.startswith("fql_") else "tab:gray" for n in names], capsize=3)
    axis.set(xlabel=f"greedy success, {result['data']['settings']['eval_episodes']} held-out worlds (95 % CI)",
             xlim=(0, 1))
    figure.tight_layout()
    path = out_dir / "peers.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return [path]

"""The fuzzy learners beside tuned peers on the same task, through the sweep runner (`fuzzy_q sweep`, Ray).

Protocol (:data:`FULL`): the fuzzy learners (the full rule base, its HOSVD at the default ranks, and the reduced
form learned from Q̃ = 0, ``scratch``) for the default 300,000 steps on 5 training seeds; SB3 DQN, PPO and TD3 with
RL Baselines3 Zoo hyper-parameters (:mod:`fuzzy_q_ros.navigation.peers`; DQN's tuned by a sweep instead:
:data:`TUNED`), each on the fuzzy learner's features and on the raw observation, on 3 training seeds, at equal
environment steps (300,000) and at equal wall-clock (the 10 minutes `make run` may take on 2 cores, counted on the
trial process's CPU time: :data:`~fuzzy_q_ros.navigation.peers.budget_clock`). Every trial is evaluated greedily on
the same 500 held-out worlds (seeds :data:`EVAL_SEED` + i). For each row: mean success with its 95 % interval
(Student t over the training seeds), stored parameters, steps, wall time.

The trials' results are kept in ``bench/results/peers/trials.jsonl`` (resumable: a run continues where the last
stopped, so the protocol can be completed over several runs or on a cluster with ``RAY_ADDRESS``); the metrics are
computed from the finished trials, and ``data.complete`` says whether every trial of the protocol has finished.
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path
from typing import Any

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import DEFAULT_STEPS, OBSERVATIONS, PEERS, TRIAL_LEARNERS
from fuzzy_q_ros.navigation.trial import Trial

NAME = "peers"
TARGETS = {"success_fql_full_minus_best_peer": ">= 0"}
EVAL_SEED = 8 * 10**6
"""Held-out evaluation worlds of this protocol (apart from the seeds used while developing the learners)."""
WALL_SECONDS = 600.0
FULL = {"steps": DEFAULT_STEPS, "fuzzy_seeds": 5, "peer_seeds": 3, "eval_episodes": 500, "wall_seconds": WALL_SECONDS}
QUICK = {"steps": 2000, "fuzzy_seeds": 2, "peer_seeds": 1, "eval_episodes": 5, "wall_seconds": 3.0}
BUDGETS = ("steps", "wall")
"""A peer row's budget: equal environment steps, or equal wall-clock (:data:`WALL_SECONDS`)."""
RESULTS = Path(__file__).resolve().parents[2] / "bench" / "results" / "peers"
TUNED: dict[str, dict[str, Any]] = {
    "dqn": {"learning_rate": 0.00014988722022362996, "gamma": 0.99, "target_update_interval": 10000,
            "exploration_fraction": 0.5, "exploration_final_eps": 0.05, "batch_size": 32, "net_arch": [64, 64]},
}
"""The peers whose zoo entry fails on this task, with the overrides of the best trial of their tuning sweep
(``bench/sweeps/dqn_tuning.yaml``: greedy success on validation worlds 9·10^6 + i, apart from :data:`EVAL_SEED`;
results in ``bench/results/dqn_tuning/``, reasons in ``docs/decisions/0021-peers-protocol.md``)."""


def protocol(settings: dict[str, Any]) -> list[Trial]:
    """Every trial of the protocol (module docstring)."""
    common = {"eval_episodes": settings["eval_episodes"], "eval_seed": EVAL_SEED}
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


def table(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per row name: mean success, its 95 % half-width, n, and the medians of stored parameters, steps, seconds."""
    from fuzzy_q_ros.orchestration.sweep import half_width

    grouped: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        if row.get("status") == "done":
            grouped.setdefault(row_name(row["parameters"]), []).append(row)
    return {name: {"success": statistics.fmean(r["success_rate"] for r in members),
                   "success_ci95": half_width([r["success_rate"] for r in members]),
                   "n": len(members),
                   "stored_parameters": statistics.median(r["stored_parameters"] for r in members),
                   "steps": statistics.median(r["learned_steps"] for r in members),
                   "seconds": statistics.median(r["train_seconds"] for r in members)}
            for name, members in sorted(grouped.items())}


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
    over the rows at equal steps and at equal wall-clock (:data:`BUDGETS`). Raises :class:`FuzzyQError` when a fuzzy
    learner or every peer has no finished trial yet (no figure to report; the finished trials stay in ``out``)."""
    from fuzzy_q_ros.orchestration import sweep

    trials = protocol(settings)
    finished = {key: row for key, row in sweep.rows(out).items() if key in {t.trial_id for t in trials}}
    rows = table(list(finished.values()))
    peers = {name: values for name, values in rows.items() if not name.startswith("fql_")}
    absent = [f"fql_{learner}" for learner in TRIAL_LEARNERS if f"fql_{learner}" not in rows]
    if absent or not peers:
        raise FuzzyQError(f"peers: no finished trial of {', '.join(absent + ([] if peers else ['any peer']))} in "
                          f"{out}; the finished trials are kept there: run `fuzzy_q bench peers` again to finish")
    scopes = {"": list(peers), **{f"_{budget}": [name for name in peers if name.endswith(f"_{budget}")]
                                  for budget in BUDGETS}}
    best = {suffix: max(names, key=lambda name: peers[name]["success"], default=None)
            for suffix, names in scopes.items()}
    done = sum(row.get("status") == "done" for row in finished.values())
    return {
        "metrics": {
            **{f"success_fql_{learner}{suffix}": rows[f"fql_{learner}"][key] for learner in TRIAL_LEARNERS
               for suffix, key in (("", "success"), ("_ci95", "success_ci95"))},
            **{f"success_best_peer{budget}{suffix}": peers[name][key] for budget, name in best.items() if name
               for suffix, key in (("", "success"), ("_ci95", "success_ci95"))},
            "success_fql_full_minus_best_peer": rows["fql_full"]["success"] - peers[best[""]]["success"],
            "trials_done": done, "trials_failed": failed,
        },
        "data": {**{f"best_peer{budget}": name for budget, name in best.items()}, "rows": rows,
                 "settings": settings, "eval_seed_first": EVAL_SEED, "trials": len(trials),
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

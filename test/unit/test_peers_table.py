"""The peers benchmark's report from finished trials: each row's mean and Student-t interval agree with scipy's
interval, the best peer is picked over all rows and per budget, the leads' Welch intervals agree with the
Welch–Satterthwaite formulas, and a protocol with a row that has no finished trial is refused with a clear error
instead of reporting NaN."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy import stats

from fuzzy_q_ros.benchmarks import peers
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.experiments.trial import Trial


def _write(out: Path, rows: list[tuple[Trial, float]]) -> None:
    lines = [json.dumps({"status": "done", "trial_id": trial.trial_id, "parameters": trial.parameters(),
                         "success_rate": success, "stored_parameters": 10 + trial.seed, "learned_steps": trial.steps,
                         "train_seconds": 1.0 + trial.seed}) for trial, success in rows]
    out.mkdir(parents=True, exist_ok=True)
    (out / "trials.jsonl").write_text("".join(line + "\n" for line in lines))


def _success(trial: Trial) -> float:
    """Distinct per row and seed; PPO on the features at equal steps beats every other peer row."""
    by_row = {"fql_full": 0.9, "fql_reduced": 0.8, "fql_scratch": 0.95, "ppo_features_steps": 0.7,
              "ppo_features_wall": 0.6, "td3_raw_wall": 0.65}
    return by_row.get(peers.row_name(trial.parameters()), 0.1) - 0.03 * trial.seed


@pytest.fixture
def settings() -> dict:
    return {**peers.QUICK, "fuzzy_seeds": 3, "peer_seeds": 2}


def test_rows_are_means_with_scipy_intervals_and_the_best_peer_per_budget(tmp_path: Path, settings: dict) -> None:
    trials = peers.protocol(settings)
    _write(tmp_path, [(trial, _success(trial)) for trial in trials])
    result = peers.summarise(settings, tmp_path)
    for name in ("fql_full", "fql_reduced", "fql_scratch", "ppo_features_steps", "dqn_raw_wall"):
        samples = [_success(t) for t in trials if peers.row_name(t.parameters()) == name]
        low, high = stats.t.interval(0.95, len(samples) - 1, loc=np.mean(samples), scale=stats.sem(samples))
        row = result["data"]["rows"][name]
        assert row["n"] == len(samples) == (3 if name.startswith("fql_") else 2)
        assert row["success"] == pytest.approx((low + high) / 2)
        assert row["success_ci95"] == pytest.approx((high - low) / 2)
        assert row["stored_parameters"] == statistics.median(10 + s for s in range(row["n"]))
    metrics, data = result["metrics"], result["data"]
    assert (data["best_peer"], data["best_peer_steps"], data["best_peer_wall"]) == (
        "ppo_features_steps", "ppo_features_steps", "td3_raw_wall")
    assert metrics["success_best_peer_wall"] == pytest.approx(0.65 - 0.015)
    assert metrics["success_fql_full_minus_best_peer"] == pytest.approx((0.9 - 0.03) - (0.7 - 0.015))
    full, scratch, ppo, td3 = ([0.9, 0.87, 0.84], [0.95, 0.92, 0.89], [0.7, 0.67], [0.65, 0.62])
    assert data["best_fql"] == "fql_scratch"
    for name, (first, second) in {"success_fql_full_minus_best_peer": (full, ppo),
                                  "success_best_fql_minus_best_peer_steps": (scratch, ppo),
                                  "success_best_fql_minus_best_peer_wall": (scratch, td3)}.items():
        difference, ci95, p = _welch_oracle(first, second)
        assert metrics[name] == pytest.approx(difference)
        assert (metrics[f"{name}_ci95"], metrics[f"{name}_p"]) == (pytest.approx(ci95), pytest.approx(p))
    assert metrics["trials_done"] == len(trials) and data["complete"]


def _welch_oracle(first: list[float], second: list[float]) -> tuple[float, float, float]:
    """Difference of means, 95 % half-width and two-sided p by the Welch–Satterthwaite formulas."""
    a, b = np.var(first, ddof=1) / len(first), np.var(second, ddof=1) / len(second)
    error = np.sqrt(a + b)
    freedom = (a + b) ** 2 / (a**2 / (len(first) - 1) + b**2 / (len(second) - 1))
    difference = np.mean(first) - np.mean(second)
    return difference, stats.t.ppf(0.975, freedom) * error, 2 * stats.t.sf(abs(difference) / error, freedom)


samples = st.lists(st.integers(0, 500).map(lambda goals: goals / 500), min_size=2, max_size=6)
"""Success rates over 500 episodes, of 2 to 6 training seeds."""


@given(samples, samples)
def test_a_lead_agrees_with_the_welch_formulas_and_is_symmetric(first: list[float], second: list[float]) -> None:
    assume(statistics.pvariance(first) + statistics.pvariance(second) > 0)
    lead, back = peers.welch(first, second), peers.welch(second, first)
    assert tuple(lead) == pytest.approx(_welch_oracle(first, second)[1:], rel=1e-6, abs=1e-9)
    assert tuple(back) == pytest.approx(tuple(lead))


def test_a_lead_without_an_interval_is_none() -> None:
    assert peers.welch([0.9], [0.5, 0.6]) is None, "one seed: no spread to estimate"
    assert peers.welch([0.9, 0.9], [0.5, 0.5]) is None, "no spread on either side"


def test_a_lead_over_a_single_seed_row_has_its_difference_but_no_interval(tmp_path: Path, settings: dict) -> None:
    settings = {**settings, "peer_seeds": 1}
    _write(tmp_path, [(trial, _success(trial)) for trial in peers.protocol(settings)])
    metrics = peers.summarise(settings, tmp_path)["metrics"]
    assert metrics["success_best_fql_minus_best_peer_steps"] == pytest.approx((0.95 - 0.03) - 0.7)
    assert not {key for key in metrics if key.endswith(("_minus_best_peer_ci95", "_minus_best_peer_steps_p"))}
    json.dumps(metrics, allow_nan=False)


def test_a_partial_protocol_reports_what_finished_and_is_not_complete(tmp_path: Path, settings: dict) -> None:
    trials = [t for t in peers.protocol(settings) if not t.wall_seconds]
    _write(tmp_path, [(trial, _success(trial)) for trial in trials])
    result = peers.summarise(settings, tmp_path)
    assert result["data"]["best_peer_wall"] is None and "success_best_peer_wall" not in result["metrics"]
    assert "success_best_fql_minus_best_peer_wall" not in result["metrics"]
    assert "success_best_fql_minus_best_peer_steps_ci95" in result["metrics"]
    assert result["metrics"]["trials_done"] == len(trials) and not result["data"]["complete"]
    json.dumps(result, allow_nan=False)


@pytest.mark.parametrize("missing", ["fql_scratch", "peer"])
def test_a_row_without_a_finished_trial_is_refused_by_name(tmp_path: Path, settings: dict, missing: str) -> None:
    def kept(trial: Trial) -> bool:
        name = peers.row_name(trial.parameters())
        return name != missing if missing != "peer" else name.startswith("fql_")

    _write(tmp_path, [(trial, _success(trial)) for trial in peers.protocol(settings) if kept(trial)])
    with pytest.raises(FuzzyQError, match="fql_scratch" if missing != "peer" else "any peer"):
        peers.summarise(settings, tmp_path)


def test_the_tuned_peers_are_the_best_committed_tuning_trial_and_every_protocol_trial_uses_them() -> None:
    """``TUNED`` is the configuration of the best finished trial of the committed tuning sweep (not hand-edited), that
    sweep evaluated on worlds apart from the protocol's, and each protocol trial of a tuned peer carries it."""
    from fuzzy_q_ros.orchestration.sweep import rows

    tuning = [row for row in rows(peers.RESULTS.parent / "dqn_tuning").values() if row.get("status") == "done"]
    best = max(tuning, key=lambda row: row["success_rate"])
    assert best["parameters"]["learner"] == "dqn" and best["parameters"]["hyper"] == peers.TUNED["dqn"]
    first = {row["parameters"]["eval_seed"] for row in tuning}
    episodes = max(row["parameters"]["eval_episodes"] for row in tuning)
    held_out = range(peers.PEERS_EVAL_SEED, peers.PEERS_EVAL_SEED + peers.FULL["eval_episodes"])
    assert all(seed + episodes <= held_out.start or seed >= held_out.stop for seed in first)
    assert any(row["parameters"]["hyper"] == {} for row in tuning), "the zoo entry itself was among the candidates"
    protocol = peers.protocol(peers.FULL)
    assert {t.learner for t in protocol if t.hyper} == set(peers.TUNED)
    assert all(t.hyper == peers.TUNED.get(t.learner, {}) for t in protocol)

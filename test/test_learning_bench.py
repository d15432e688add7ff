"""`fuzzy_q bench learning --quick`: metrics finite; the rank-adaptive learner grows ranks on the real world."""

import math

import pytest

from fuzzy_q_ros.benchmarks import learning

METRICS = ("success_full", "success_reduced_fixed", "success_reduced_adaptive", "params_full",
           "params_reduced_adaptive", "success_dqn")


@pytest.fixture(scope="module")
def quick_result():
    return learning.run(quick=True)


@pytest.mark.slow
def test_quick_run_reports_every_metric_finite(quick_result, tmp_path):
    metrics = quick_result["metrics"]
    for name in (*METRICS, *learning.TARGETS):
        assert math.isfinite(metrics[name]), name
    for name in METRICS:
        if name.startswith("success"):
            assert 0.0 <= metrics[name] <= 1.0
    assert metrics["params_full"] == 3**8 * 4 * 5 * 16
    assert metrics["params_reduced_adaptive"] < metrics["params_full"] / 10
    runs = quick_result["data"]["runs"]
    assert set(runs) == {"full", "reduced_fixed", "reduced_adaptive", "dqn"}
    for name, per_seed in runs.items():
        assert sorted(per_seed) == [str(seed) for seed in learning.SEEDS], name
        for values in per_seed.values():
            assert values["steps"] >= learning.QUICK["budget"]
            assert values["curve"]
    paths = learning.plot(quick_result, tmp_path)
    assert paths[0].stat().st_size > 10_000


@pytest.mark.slow
def test_rank_adaptive_learner_grows_ranks_in_the_navigation_world(quick_result):
    start, budget = learning.FIXED_RANKS, learning.BUDGET_FRACTION * quick_result["metrics"]["params_full"]
    for seed, values in quick_result["data"]["runs"]["reduced_adaptive"].items():
        assert values["growths"], f"seed {seed}: no rank growth"
        assert any(rank > first for rank, first in zip(values["ranks"], start, strict=True)), seed
        assert all(rank >= first for rank, first in zip(values["ranks"], start, strict=True)), seed
        assert values["params"] <= budget
    for values in quick_result["data"]["runs"]["reduced_fixed"].values():
        assert tuple(values["ranks"]) == learning.FIXED_RANKS

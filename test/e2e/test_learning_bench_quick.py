"""`fuzzy_q bench learning --quick` whole, with its SB3 DQN baseline, where the `bench` extra (SB3, CPU torch) is
installed (`make test-extras`): every metric finite, both halves' runs present, the checkpoints left under the output
directory, the plots written. In the e2e tier: the two halves take about a minute and a half on two cores."""

import importlib.util
import math

import pytest

from fuzzy_q_ros.benchmarks import learning

pytestmark = [pytest.mark.bench, pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None, reason=(
    "the DQN baseline needs the bench extra (SB3 and CPU torch): `make test-extras`"))]

METRICS = ("success_full", "success_reduced_fixed", "success_reduced_adaptive", "params_full",
           "params_reduced_adaptive", "success_dqn")
FUZZY = ("full", "reduced_fixed", "reduced_adaptive")


@pytest.mark.timeout(600)
def test_quick_benchmark_reports_every_metric_finite(tmp_path):
    result = learning.run(quick=True, out=tmp_path)
    metrics = result["metrics"]
    for name in (*METRICS, *learning.TARGETS):
        assert math.isfinite(metrics[name]), name
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "full-default-seed0.npz", "reduced_scratch-default-seed0.npz", "reduced_scratch-dense-seed0.npz"]
    runs = result["data"]["runs"]
    assert set(result["data"]["compressed"]["runs"]) == {"full", "reduced_scratch", "dense"}
    for name in (*FUZZY, "dqn"):
        assert metrics[f"success_{name}"] == pytest.approx(
            sum(runs[name][str(seed)]["success"] for seed in learning.SEEDS) / len(learning.SEEDS)), name
    assert set(runs) == {*FUZZY, "dqn"}
    for name, per_seed in runs.items():
        assert sorted(per_seed) == [str(seed) for seed in learning.SEEDS], name
    paths = learning.plot(result, tmp_path)
    assert paths[0].stat().st_size > 10_000

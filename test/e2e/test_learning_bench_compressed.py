"""`fuzzy_q bench learning`'s compressed-learning half, quick: learners trained in their own processes, each leaving
a checkpoint named by learner, design and seed that `fuzzy_q eval` evaluates again; the dense design's training
process stays far below the memory its full rule base would need."""

from __future__ import annotations

import json
import math

import pytest

from fuzzy_q_ros.benchmarks import _compressed
from fuzzy_q_ros.cli.main import main
from fuzzy_q_ros.core.checkpoint import load_learner, read_task
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction


@pytest.mark.timeout(300)
def test_quick_compressed_learning_leaves_checkpoints_that_eval_reads(tmp_path, capsys):
    result = _compressed.run(quick=True, out=tmp_path, design="dense")
    metrics = result["metrics"]
    assert all(math.isfinite(value) for value in metrics.values()), metrics
    assert metrics["dense_full_equivalent_params"] >= 1e10
    assert metrics["dense_peak_rss_mb"] < 2048, "the whole dense training process, far below 87 GiB of a full q"
    assert set(result["data"]["runs"]) == {"full", "dense"}, "--design dense: the full learner and the dense runs"
    assert "success_reduced_scratch" not in metrics
    checkpoints = sorted((tmp_path / "checkpoints").iterdir())
    assert [p.name for p in checkpoints] == ["full-default-seed0.npz", "reduced_scratch-dense-seed0.npz"]
    dense = tmp_path / "checkpoints" / "reduced_scratch-dense-seed0.npz"
    assert read_task(dense)["design"] == "dense"
    assert isinstance(load_learner(dense).value_function, ReducedValueFunction)
    for path in checkpoints:
        capsys.readouterr()
        assert main(["eval", "--checkpoint", str(path), "--episodes", "3", "--json"]) == 0
        report = json.loads(capsys.readouterr().out)
        assert report["episodes"] == 3, report
        assert report["rule_base"] == ("full" if path.name.startswith("full") else "reduced"), "its own form"

"""`fuzzy_q train --design dense --rule-base reduced_adaptive` over real DDS: the learner learns in the reduced form
from the first step (the full rule base of the design would hold 1.16e10 consequents, 93 GB), its ranks grow, every
simulated step becomes one transition, the monitor draws the ranks over time, the checkpoint reloads and the final
greedy evaluation runs on it."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from fuzzy_q_ros.core.checkpoint import load_learner, read_task
from fuzzy_q_ros.navigation.designs import RECIPES
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction

RERUN = str(Path(sys.executable).with_name("rerun"))
EPISODES = 5
RUN_TIMEOUT_S = 180


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_the_dense_design_trains_rank_adaptively_from_scratch_through_the_graph(
        tmp_path: Path, fuzzy_q: Callable[..., subprocess.CompletedProcess[str]]) -> None:
    out = tmp_path / "dense"
    done = fuzzy_q("train", "--out", out, "--design", "dense", "--rule-base", "reduced_adaptive", "--growth-threshold",
                   "0.002", "--episodes", str(EPISODES), "--seed", "3", "--eval-episodes", "1", "--json",
                   timeout=RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    sim, learner = summary["counters"]["sim_node"], summary["counters"]["learner_node"]
    assert summary["status"] == "complete" and summary["transitions_match"] is True
    assert sim["steps"] == learner["transitions"] == learner["global_step"] > 0
    assert learner["episodes"] == EPISODES and learner["rank changes"] >= 2, "the starting ranks, then growth"
    assert summary["eval"]["episodes"] == 1 and summary["parameters"]["design"] == "dense"

    checkpoint = out / "checkpoint.npz"
    reloaded = load_learner(checkpoint)
    value_function = reloaded.value_function
    assert isinstance(value_function, ReducedValueFunction) and reloaded.global_step == learner["transitions"]
    assert value_function.growths and value_function.updates == learner["transitions"]
    start = RECIPES["dense"].ranks
    assert sum(value_function.ranks) > sum(start) and all(r >= s for r, s in zip(value_function.ranks, start,
                                                                                 strict=True))
    assert value_function.shape == (7,) * 9 + (9, 32) and read_task(checkpoint)["design"] == "dense"

    printed = subprocess.run([RERUN, "rrd", "print", str(out / "fuzzy_q.rrd")], capture_output=True, text=True,
                             timeout=60)
    assert printed.returncode == 0, printed.stderr
    rows: dict[str, int] = {}
    for match in re.finditer(r"with (\d+) rows .* - (/\S+) - data columns", printed.stdout):
        rows[match[2]] = rows.get(match[2], 0) + int(match[1])
    assert rows.get("/reduction/ranks/mode10", 0) >= 2 and rows.get("/reduction/stored", 0) >= 2, rows

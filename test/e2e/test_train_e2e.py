"""End to end over real DDS: `fuzzy_q train` runs sim_node, learner_node and monitor_node as three processes for a
few episodes; every simulated step became exactly one learning transition, the checkpoint loads and the .rrd
recording reads back with rerun's own CLI. A wall-clock budget stops a run at the first episode end after it, and
``--resume`` continues a run from its checkpoint."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from fuzzy_q_ros.core.checkpoint import load_learner
from fuzzy_q_ros.orchestration.ros_domain import reserve_domain

RERUN = str(Path(sys.executable).with_name("rerun"))
EPISODES = 6
RUN_TIMEOUT_S = 240
"""A few episodes take 5-10 s on a 2-core machine, most of it the start-up of the three nodes."""
FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]
Train = Callable[..., tuple[dict, dict]]


@pytest.fixture(scope="module")
def train(fuzzy_q: FuzzyQ) -> Train:
    """``train(OUT, ARGS…)``: `fuzzy_q train --out OUT ARGS --json` run to a successful end, giving the printed
    summary and summary.json, so that each test states only the options it is about."""
    def run_train(out: Path, *args: str) -> tuple[dict, dict]:
        done = fuzzy_q("train", "--out", out, *args, "--json", timeout=RUN_TIMEOUT_S)
        assert done.returncode == 0, done.stderr[-3000:]
        return json.loads(done.stdout), json.loads((out / "summary.json").read_text())
    return run_train


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, train: Train) -> tuple[Path, dict, dict]:
    out = tmp_path_factory.mktemp("train")
    printed, summary = train(out, "--episodes", str(EPISODES), "--seed", "3", "--eval-episodes", "2")
    return out, printed, summary


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_every_simulated_step_became_exactly_one_transition(run: tuple[Path, dict, dict]) -> None:
    _, printed, summary = run
    sim, learner = summary["counters"]["sim_node"], summary["counters"]["learner_node"]
    curve = summary["curve"]
    assert len(curve) == EPISODES == learner["episodes"] == sim["episodes"]
    assert sim["steps"] == learner["transitions"] == learner["global_step"] == sum(p["length"] for p in curve)
    assert sim["commands"] == sim["steps"] + EPISODES - 1, "each episode after the first began with one command"
    for counter in ("stale", "unpaired", "duplicate", "joined mid-episode", "interrupted episodes"):
        assert learner.get(counter, 0) == 0, (counter, learner)
    assert not [key for key in learner if key.startswith("rejected")]
    assert summary["transitions_match"] is True
    assert [sim[o] for o in ("goal", "collision", "timeout")] == [summary["totals"][o] for o in
                                                                   ("goal", "collision", "timeout")]
    assert [p["global_step"] for p in curve] == list(_cumulative([p["length"] for p in curve]))
    assert printed["totals"] == summary["totals"] and "curve" not in printed


def _cumulative(values: list[int]) -> list[int]:
    total, out = 0, []
    for value in values:
        total += value
        out.append(total)
    return out


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_checkpoint_loads_with_the_run_s_progress(run: tuple[Path, dict, dict]) -> None:
    out, _, summary = run
    learner = load_learner(out / "checkpoint.npz")
    assert learner.global_step == summary["totals"]["steps"]
    assert summary["eval"]["episodes"] == 2


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_recording_reads_back_with_rerun(run: tuple[Path, dict, dict]) -> None:
    out, _, _ = run
    path = out / "fuzzy_q.rrd"
    verify = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run([RERUN, "rrd", "print", str(path)], capture_output=True, text=True, timeout=60).stdout
    entities = set(re.findall(r" - (/\S+) - data columns", printed))
    expected = {"/episode/return", "/rates/success", "/arena/walls", "/arena/goal", "/arena/robot", "/arena/rays",
                "/arena/trail"}
    assert expected <= entities, expected - entities
    assert any(entity.startswith("/singular_values/latest/mode") for entity in entities), entities
    assert any(entity.startswith("/arena/obstacles/") for entity in entities), entities


@pytest.mark.parametrize(("argv", "message"), [
    (["--resume", "no/such/checkpoint.npz"], "--resume: no checkpoint at no/such/checkpoint.npz"),
    (["--episodes", "0"], "must be >= 1"),
    (["--episodes", "3", "--steps", "100"], "not allowed with argument"),
])
def test_bad_arguments_are_refused_without_traceback(argv: list[str], message: str, tmp_path: Path,
                                                     fuzzy_q: FuzzyQ) -> None:
    done = fuzzy_q("train", "--out", tmp_path, *argv, timeout=60)
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_max_minutes_stops_at_the_first_episode_end_after_the_wall_time(tmp_path: Path, train: Train) -> None:
    asked, seconds = 200_000, 3.0
    _, summary = train(tmp_path, "--steps", str(asked), "--max-minutes", str(seconds / 60), "--seed", "4",
                       "--eval-episodes", "0")
    learner, curve = summary["counters"]["learner_node"], summary["curve"]
    assert learner["budget_reached"] == 1
    assert summary["transitions_match"] is True
    assert 0 < summary["totals"]["steps"] < asked, "the wall-clock budget, not the step budget, ended the run"
    assert summary["stopped_by"] == "max_minutes"
    assert summary["budget"] == {"unit": "steps", "asked": asked, "done": summary["totals"]["steps"],
                                 "max_minutes": seconds / 60}
    assert summary["totals"]["steps"] == learner["global_step"] == curve[-1]["global_step"]
    assert curve[-1]["wall_time_s"] >= seconds, "the run ended no earlier than its wall-clock budget"
    assert load_learner(tmp_path / "checkpoint.npz").global_step == summary["totals"]["steps"]
    assert len(curve) + summary["episodes_missed_by_cli"] == learner["episodes"], (
        "every episode of the run reached summary.json, or the gap is counted")


@pytest.mark.slow
@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
def test_resume_continues_from_the_checkpoint_s_global_step(run: tuple[Path, dict, dict], tmp_path: Path,
                                                            train: Train) -> None:
    first_out, _, first = run
    resumed_from = load_learner(first_out / "checkpoint.npz")
    start = resumed_from.global_step
    assert start == first["totals"]["steps"] > 0
    _, summary = train(tmp_path, "--resume", str(first_out / "checkpoint.npz"), "--episodes", "2", "--seed", "4",
                       "--eval-episodes", "0")
    curve, steps = summary["curve"], summary["totals"]["steps"]
    assert len(curve) == 2 and summary["transitions_match"] is True
    assert [point["global_step"] for point in curve] == [start + curve[0]["length"], start + steps]
    assert summary["counters"]["learner_node"]["global_step"] == start + steps
    assert summary["parameters"]["resume"] == str((first_out / "checkpoint.npz").resolve())
    learner = load_learner(tmp_path / "checkpoint.npz")
    assert learner.global_step == start + steps
    assert learner.episode == resumed_from.episode + 2
    assert not np.array_equal(learner.value_function.q, resumed_from.value_function.q), "the resumed run learned"


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_the_run_says_its_domain_and_takes_one_given(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    lease = reserve_domain()
    domain = lease.domain_id
    lease.release()
    done = fuzzy_q("train", "--out", tmp_path, "--episodes", "2", "--domain", str(domain), "--eval-episodes", "0",
                   timeout=RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"ROS_DOMAIN_ID {domain} " in done.stderr and f"ROS_DOMAIN_ID={domain} fuzzy_q topic list" in done.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["domain_id"] == domain and summary["inspect"] == f"ROS_DOMAIN_ID={domain} fuzzy_q topic list"
    assert summary["stopped_by"] == "episodes" and summary["budget"]["done"] == 2
    assert "stopped by --max-minutes" not in done.stdout


def test_a_domain_another_run_holds_is_refused_with_the_reason(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    lease = reserve_domain()
    try:
        done = fuzzy_q("train", "--out", tmp_path, "--episodes", "1", "--domain", str(lease.domain_id), timeout=120)
    finally:
        lease.release()
    assert done.returncode == 2
    assert f"ROS_DOMAIN_ID {lease.domain_id} is held by another fuzzy_q_ros run" in done.stderr
    assert "Traceback" not in done.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"

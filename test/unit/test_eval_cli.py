"""`fuzzy_q eval` end to end: one JSON object on stdout (despite pybullet's banner), seeded episodes, the straight
baseline, the reduced rule base with its ranks and compression, and exit-2 refusals without a traceback."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

from fuzzy_q_ros.core.checkpoint import save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.navigation.designs import design_named, full_consequents
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction

pytestmark = pytest.mark.slow
FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]
Report = Callable[..., dict]


@pytest.fixture(scope="module")
def straight_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A rule base whose greedy action is always 'straight to the goal' (action U/2), exactly rank 1 in every mode."""
    learner = FuzzyQLearner(StateDesign().rule_base())
    learner.value_function.q[..., 8] = 1.0
    return save_learner(tmp_path_factory.mktemp("eval") / "straight.npz", learner)


@pytest.fixture(scope="session")
def report(fuzzy_q: FuzzyQ) -> Report:
    """The one JSON object `fuzzy_q eval ARGS --json` prints, once it exited 0."""
    def run(*args: str | Path) -> dict:
        result = fuzzy_q("eval", *args, "--json")
        assert result.returncode == 0, result.stderr
        lines = result.stdout.splitlines()
        assert len(lines) == 1, result.stdout
        return json.loads(lines[0])
    return run


def test_learned_straight_and_reduced_agree_on_the_same_seeds(straight_checkpoint: Path, report: Report) -> None:
    common = ("--episodes", "30", "--seed", "4242")
    learned = report("--checkpoint", straight_checkpoint, *common)
    baseline = report("--policy", "straight", *common)
    reduced = report("--checkpoint", straight_checkpoint, "--rule-base", "reduced", "--ranks",
                     "1,1,1,1,1,1,1,1,1,1,1", *common)
    for key in ("episodes", "success_rate", "collision_rate", "timeout_rate", "mean_steps", "seeds"):
        assert learned[key] == baseline[key] == reduced[key], key
    assert learned["seeds"] == [4242, 4271]
    assert 0.0 < baseline["success_rate"] < 1.0
    assert baseline["success_rate"] + baseline["collision_rate"] + baseline["timeout_rate"] == pytest.approx(1.0)
    assert reduced["ranks"] == [1] * 11 and reduced["compression"] > 1000
    default = report("--checkpoint", straight_checkpoint, "--rule-base", "reduced", "--episodes", "5")
    assert default["ranks"] == [3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 6] and default["compression"] > 10
    assert default["seeds"] == [10**6, 10**6 + 4]
    empty = report("--policy", "straight", "--layout", "empty", "--obstacles", "0", "--episodes", "5")
    assert empty["success_rate"] == 1.0


@pytest.mark.parametrize(
    ("args", "message"),
    [(("--episodes", "3"), "--checkpoint is required"),
     (("--checkpoint", "/nonexistent.npz"), "no such file"),
     (("--policy", "straight", "--rule-base", "reduced"), "takes no"),
     (("--policy", "straight", "--episodes", "0"), "episodes"),
     (("--policy", "straight", "--layout", "maze"), "layout")],
)
def test_bad_arguments_exit_2_with_a_message(args: tuple[str, ...], message: str, fuzzy_q: FuzzyQ) -> None:
    result = fuzzy_q("eval", *args)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr


def test_ranks_that_do_not_fit_are_refused(straight_checkpoint: Path, fuzzy_q: FuzzyQ) -> None:
    result = fuzzy_q("eval", "--checkpoint", straight_checkpoint, "--rule-base", "reduced", "--ranks", "2,2")
    assert result.returncode == 2 and "ranks" in result.stderr and "Traceback" not in result.stderr
    result = fuzzy_q("eval", "--checkpoint", straight_checkpoint, "--ranks", "2,2")
    assert result.returncode == 2 and "--ranks applies only" in result.stderr


@pytest.fixture(scope="module")
def dense_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A reduced-learning rule base of the dense design from scratch (Q̃ = 0), recording its design's name."""
    dense = design_named("dense")
    scratch = ReducedValueFunction.from_scratch(dense.partitions(), RuspiniPartition(dense.action_angles), (2,) * 11)
    learner = FuzzyQLearner(scratch, FQLConfig(step_size_schedule="constant"))
    return save_learner(tmp_path_factory.mktemp("dense") / "dense.npz", learner, task={"design": "dense"})


def test_a_reduced_learning_checkpoint_of_the_dense_design_is_evaluated_from_core_and_bases(
        dense_checkpoint: Path, report: Report) -> None:
    dense = report("--checkpoint", dense_checkpoint, "--rule-base", "reduced", "--design", "dense", "--episodes", "2")
    assert dense["design"] == "dense" and dense["episodes"] == 2 and dense["ranks"] == [2] * 11
    assert dense["stored_full"] == full_consequents(design_named("dense")) > 10**10
    assert dense["compression"] > 10**6


def test_a_design_other_than_the_checkpoints_is_refused(dense_checkpoint: Path, straight_checkpoint: Path,
                                                        fuzzy_q: FuzzyQ, report: Report) -> None:
    result = fuzzy_q("eval", "--checkpoint", dense_checkpoint, "--rule-base", "reduced", "--design", "default")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "was trained with the 'dense' design" in result.stderr
    result = fuzzy_q("eval", "--checkpoint", straight_checkpoint, "--design", "dense")
    assert result.returncode == 2 and "are not those of the 'dense' design" in result.stderr
    assert report("--checkpoint", straight_checkpoint, "--design", "default", "--episodes", "1")["design"] is None
    result = fuzzy_q("eval", "--checkpoint", straight_checkpoint, "--design", "sparse")
    assert result.returncode == 2 and "invalid choice" in result.stderr

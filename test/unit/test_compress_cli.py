"""`fuzzy_q compress` end to end on a checkpoint written by a learner, and its refusals (exit 2, no traceback)."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from fuzzy_q_ros.core.checkpoint import load_learner, save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.navigation.designs import design_named
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
from fuzzy_q_ros.reduction.hosvd import hosvd
from fuzzy_q_ros.reduction.reduced_rule_base import ReducedRuleBase

pytestmark = pytest.mark.slow
FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, FuzzyQLearner]:
    """A learner trained on random transitions of a smooth reward over 4 dimensions x 3 sets x 5 actions."""
    rng = np.random.default_rng(0)
    partitions = [RuspiniPartition.uniform(0.0, 1.0, 3) for _ in range(4)]
    rule_base = RuleBase(partitions, RuspiniPartition(np.linspace(-2.0, 2.0, 5)))
    learner = FuzzyQLearner(rule_base, FQLConfig(seed=1))
    state = rng.uniform(0.0, 1.0, 4)
    for _ in range(3000):
        action = learner.act(state)
        following = np.clip(state + rng.normal(0.0, 0.1, 4), 0.0, 1.0)
        reward = float(np.cos(action - 4.0 * state[0]) - state[1:].sum())
        learner.learn(state, action, reward, following, terminated=False)
        state = following
    path = tmp_path_factory.mktemp("compress") / "full.npz"
    save_learner(path, learner)
    return path, learner


@pytest.mark.parametrize("extra", [["--ranks", "2,2,2,2,3"], ["--tol", "0.5", "--snnn"], []])
def test_compress_end_to_end(trained: tuple[Path, FuzzyQLearner], tmp_path: Path, extra: list[str],
                             fuzzy_q: FuzzyQ) -> None:
    path, learner = trained
    out = tmp_path / "reduced.npz"
    result = fuzzy_q("compress", "--checkpoint", path, *extra, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    full = learner.value_function
    assert [len(v) for v in report["singular_values"]] == list(full.shape)
    assert report["stored_full"] == full.q.size
    assert report["max_error"] <= report["error_bound"] + 1e-10
    if extra[:1] == ["--ranks"]:
        assert report["ranks"] == [2, 2, 2, 2, 3]
        assert report["stored_reduced"] < report["stored_full"]
    if not extra:
        assert report["max_error"] <= 1e-10
    if "--snnn" in extra:
        assert all(c["row_sum_error"] <= 1e-12 and c["min_entry"] >= -1e-12 for c in report["partition_checks"])
    assert report["error_bound"] <= 0.5 or extra[:1] != ["--tol"]
    resumed = load_learner(out)
    reduced = resumed.value_function
    assert isinstance(reduced, ReducedRuleBase)
    assert resumed.global_step == learner.global_step
    assert list(reduced.ranks) == report["ranks"]
    state = np.array([0.3, 0.7, 0.1, 0.9])
    difference = np.abs(resumed.q_values(state) - learner.q_values(state)).max()
    assert difference <= report["error_bound"] + 1e-10


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--ranks", "2,2"], "got 2 ranks"),
        (["--ranks", "9,2,2,2,2"], "rank 9 of mode 0"),
        (["--ranks", "a,b"], "comma-separated integers"),
        (["--tol", "-1"], "tol must be"),
        (["--tol", "nan"], "tol must be"),
        (["--ranks", "2,2,2,2,2", "--tol", "0.1"], "either ranks or tol"),
        (["--normal"], "--normal needs --snnn"),
    ],
)
def test_bad_input_exits_2_with_a_message(trained: tuple[Path, FuzzyQLearner], tmp_path: Path, args: list[str],
                                          message: str, fuzzy_q: FuzzyQ) -> None:
    path, _ = trained
    result = fuzzy_q("compress", "--checkpoint", path, *args, "--out", tmp_path / "x.npz", "--json")
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == ""
    assert not (tmp_path / "x.npz").exists()


def test_a_missing_checkpoint_is_refused(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    result = fuzzy_q("compress", "--checkpoint", tmp_path / "absent.npz", "--out", tmp_path / "x.npz")
    assert result.returncode == 2 and "Traceback" not in result.stderr


def test_reduced_and_reduced_learning_checkpoints_are_compressed_from_core_and_bases(
        trained: tuple[Path, FuzzyQLearner], tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    path, learner = trained
    full = learner.value_function
    exact = hosvd(full.q)
    adaptive = ReducedValueFunction(exact.core, exact.bases, full.partitions, full.action_partition,
                                    growth_threshold=0.5)
    learning = save_learner(tmp_path / "learning.npz", FuzzyQLearner(adaptive, learner.config))
    reduced = tmp_path / "reduced.npz"
    assert fuzzy_q("compress", "--checkpoint", path, "--ranks", "3,3,3,3,4", "--out", reduced).returncode == 0
    for source, kind in ((learning, "reduced_learning"), (reduced, "reduced")):
        out = tmp_path / f"again-{kind}.npz"
        result = fuzzy_q("compress", "--checkpoint", source, "--ranks", "2,2,2,2,3", "--out", out, "--json")
        assert result.returncode == 0, result.stderr
        report = json.loads(result.stdout)
        represented = load_learner(source).value_function.to_tensor()
        direct = hosvd(represented, ranks=(2, 2, 2, 2, 3))
        assert report["kind"] == kind and report["ranks"] == [2, 2, 2, 2, 3]
        assert report["error_bound"] == pytest.approx(direct.error_bound, rel=1e-9)
        assert report["max_error"] <= report["error_bound"] + 1e-10
        assert [len(v) for v in report["singular_values"]] == list(full.shape)
        np.testing.assert_allclose(load_learner(out).value_function.to_tensor(), direct.to_tensor(), atol=1e-9)
    beyond = fuzzy_q("compress", "--checkpoint", reduced, "--ranks", "3,3,3,3,5", "--out", tmp_path / "y.npz")
    assert beyond.returncode == 2 and "exceed the ranks (3, 3, 3, 3, 4)" in beyond.stderr


def test_a_design_too_large_to_hold_is_refused_with_its_size(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    dense = design_named("dense")
    scratch = ReducedValueFunction.from_scratch(dense.partitions(), RuspiniPartition(dense.action_angles),
                                                (2,) * 11)
    path = save_learner(tmp_path / "dense.npz", FuzzyQLearner(scratch, FQLConfig(step_size_schedule="constant")))
    result = fuzzy_q("compress", "--checkpoint", path, "--out", tmp_path / "x.npz")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "would hold 1.16e10 consequents (93 GB as float64)" in result.stderr
    assert not (tmp_path / "x.npz").exists()

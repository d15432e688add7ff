"""A checkpoint's task labels (``robot``, ``design``) are checked on read and against the arrays they describe: a
label its arrays deny, an unknown robot, design or key is refused naming the checkpoint, by every reader, before
``fuzzy_q compress`` copies it and before ``fuzzy_q train --resume`` starts a node."""

from __future__ import annotations

import re
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from fuzzy_q_ros.benchmarks._hostile import BAD_LABELS, BadLabels, robot_design
from fuzzy_q_ros.core.checkpoint import read_task, save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.checkpoints import load_learner
from fuzzy_q_ros.navigation.defaults import ROBOT_DESIGNS
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.navigation.trained_task import checkpoint_robot

FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]
OMNI = StateDesign()
"""The omni robot's own design, the named design ``default``."""
DIFF_DRIVE = StateDesign(**ROBOT_DESIGNS["diff_drive"])


def checkpoint(directory: Path, design: StateDesign, task: dict[str, Any]) -> Path:
    """A fresh full rule base of ``design`` saved with the ``task`` labels."""
    return save_learner(directory / "labelled.npz", FuzzyQLearner(design.rule_base(), FQLConfig(seed=1)), task=task)


@pytest.mark.parametrize("bad", BAD_LABELS, ids=lambda bad: f"{bad.robot}-{bad.task}")
def test_labels_the_arrays_deny_are_refused(tmp_path: Path, bad: BadLabels) -> None:
    path = checkpoint(tmp_path, robot_design(bad.robot), bad.task)
    with pytest.raises(FuzzyQError, match=bad.reason) as raised:
        load_learner(path)
    assert str(path) in str(raised.value)


@pytest.mark.parametrize(("design", "task", "robot"), [
    (OMNI, {"robot": "omni", "design": "default"}, "omni"),
    (OMNI, {"robot": "diff_drive", "design": "default"}, "diff_drive"),
    (DIFF_DRIVE, {"robot": "diff_drive"}, "diff_drive"),
    (OMNI, {}, "omni"),
    (StateDesign(sectors=4), {"robot": "diff_drive"}, "diff_drive"),
])
def test_labels_the_arrays_bear_out_are_read(tmp_path: Path, design: StateDesign, task: dict[str, Any],
                                             robot: str) -> None:
    """What the learner writes for each robot and named design, no labels at all, and custom partitions (which say
    nothing of the robot)."""
    path = checkpoint(tmp_path, design, task)
    assert design.matches(load_learner(path).value_function)
    assert checkpoint_robot(path) == robot


def test_compress_copies_no_label_it_has_not_checked(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    """A robot label of ``../../etc/passwd`` was copied into the compressed checkpoint (every reader refused it
    later); a checked one is copied as it was."""
    forged = checkpoint(tmp_path, OMNI, {"robot": "../../etc/passwd"})
    out = tmp_path / "out.npz"
    done = fuzzy_q("compress", "--checkpoint", forged, "--ranks", "2,2,2,2,2,2,2,2,2,3,4", "--out", out)
    assert done.returncode == 2 and "task robot '../../etc/passwd'" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr and not out.exists()
    (tmp_path / "good").mkdir()
    good = checkpoint(tmp_path / "good", OMNI, {})
    done = fuzzy_q("compress", "--checkpoint", good, "--ranks", "2,2,2,2,2,2,2,2,2,3,4", "--out", out)
    assert done.returncode == 0, done.stderr
    assert read_task(out) == {"robot": "omni"}


@pytest.mark.parametrize(("labelled", "flags", "reason"), [
    ((DIFF_DRIVE, {"robot": "diff_drive"}), ["--robot", "omni"],
     "was trained for the diff_drive robot, not --robot omni: use --robot diff_drive"),
    ((OMNI, {"robot": "omni", "design": "default"}), ["--design", "dense", "--rule-base", "reduced_adaptive"],
     r"another state design than --design dense \(its partitions differ\): use --design default"),
    ((OMNI, {"robot": "diff_drive", "design": "default"}), ["--robot", "diff_drive"],
     "another state design than the diff_drive robot's own design"),
    ((OMNI, {"robot": "omni", "design": "dense"}), [], "labelled design 'dense'"),
])
def test_train_refuses_a_resume_of_another_robot_or_design_before_any_node_starts(
        tmp_path: Path, fuzzy_q: FuzzyQ, labelled: tuple[StateDesign, dict[str, Any]], flags: list[str],
        reason: str) -> None:
    """A resume with the wrong robot or design was refused only by the learner, after the monitor and the sim had
    started (11-15 s)."""
    resume = checkpoint(tmp_path, *labelled)
    out = tmp_path / "run"
    started = time.monotonic()
    done = fuzzy_q("train", "--resume", resume, *flags, "--steps", "100", "--out", out)
    assert done.returncode == 2, done.stderr
    assert re.search(reason, done.stderr), done.stderr
    assert "Traceback" not in done.stderr and time.monotonic() - started < 10.0
    assert not out.exists(), "refused before the run directory, a node or a domain"

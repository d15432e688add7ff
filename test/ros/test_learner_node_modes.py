"""learner_node's other modes, in process on the sim's lockstep protocol (the ``lockstep_drive`` fixture):
``mode: eval`` acts greedily on its checkpoint and learns and writes nothing; ``rule_base: reduced`` learns in the
HOSVD-reduced form and checkpoints it; ``mode: eval`` without a checkpoint stops at start-up naming the parameter."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from rclpy.parameter import Parameter  # noqa: E402

from fuzzy_q_ros.core.checkpoint import load_learner  # noqa: E402
from fuzzy_q_ros.navigation.agent import NavigationAgent  # noqa: E402
from fuzzy_q_ros.navigation.state import StateDesign  # noqa: E402
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction  # noqa: E402
from fuzzy_q_ros.reduction.hosvd import hosvd  # noqa: E402

STEPS = 300
Drive = Callable[[object, bool, int], tuple[list, int]]


def test_eval_mode_acts_greedily_and_learns_and_writes_nothing(random_checkpoint: Path, tmp_path: Path,
                                                                ros_context: object, lockstep_drive: Drive,
                                                                lockstep_agent: Callable[..., object]) -> None:
    from fuzzy_q_ros.nodes.learner_node import LearnerNode

    written = tmp_path / "never.npz"
    node = LearnerNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="eval"), Parameter("checkpoint_in", value=str(random_checkpoint)),
        Parameter("checkpoint_out", value=str(written))])
    try:
        commands, _ = lockstep_drive(node, False, STEPS)
        transitions = node.counters["transitions"]
        learner = node.agent.learner
    finally:
        node.destroy_node()
    greedy = lockstep_agent(NavigationAgent(load_learner(random_checkpoint), StateDesign(), learn=False))
    greedy_commands, _ = lockstep_drive(greedy, False, STEPS)
    assert commands == greedy_commands
    assert len(set(commands)) > 10, "the random rule base's greedy heading varies with the state"
    saved = load_learner(random_checkpoint)
    assert transitions > STEPS / 2
    assert np.array_equal(learner.value_function.q, saved.value_function.q), "eval mode must not learn"
    assert learner.global_step == saved.global_step == 1234
    assert not written.exists(), "eval mode writes no checkpoint"


def test_eval_mode_without_a_checkpoint_stops_at_start_up_naming_it(
        learner_node_process: Callable[..., subprocess.Popen[str]]) -> None:
    process = learner_node_process("mode:=eval", "checkpoint_in:=''")
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 2, stderr
    assert "checkpoint_in must name a checkpoint in eval mode" in stderr
    assert "Traceback" not in stderr


def test_reduced_rule_base_learns_in_the_reduced_form(random_checkpoint: Path, tmp_path: Path,
                                                      ros_context: object, lockstep_drive: Drive) -> None:
    from fuzzy_q_ros.nodes.learner_node import LearnerNode

    out = tmp_path / "reduced.npz"
    ranks = [3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 6]
    node = LearnerNode(context=ros_context, parameter_overrides=[
        Parameter("rule_base", value="reduced"), Parameter("checkpoint_in", value=str(random_checkpoint)),
        Parameter("checkpoint_out", value=str(out)), Parameter("step_size_schedule", value="constant"),
        Parameter("reduction_ranks", value=ranks)])
    try:
        lockstep_drive(node, False, STEPS)
        transitions = node.counters["transitions"]
        assert isinstance(node.agent.learner.value_function, ReducedValueFunction)
    finally:
        node.destroy_node()
    start = hosvd(load_learner(random_checkpoint).value_function.q, ranks=ranks)
    saved = load_learner(out)
    reduced = saved.value_function
    assert isinstance(reduced, ReducedValueFunction) and reduced.checkpoint_kind == "reduced_learning"
    assert list(reduced.ranks) == ranks
    assert saved.global_step == 1234 + transitions and transitions > STEPS / 2
    change = np.abs(reduced.to_tensor() - start.to_tensor()).max()
    assert change > 1e-3, "learning changed the values of the reduced form"
    assert reduced.stored_parameters < StateDesign().rule_base().stored_parameters / 10

"""learner_node in its own process over real DDS, fed scans, goals and step statuses by the test: exact pairing by
stamp, stale / unpaired / malformed input counted and skipped while the node keeps running, one transition per
complete step, a checkpoint at shutdown, and start-up refusal of bad parameters."""

from __future__ import annotations

import math
import signal
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from fuzzy_q_ros.core.checkpoint import load_learner  # noqa: E402
from msg_tools import conversions as cv  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PERIOD = 100_000_000
StartNode = Callable[..., subprocess.Popen[str]]
Drive = Callable[[object, bool, int], tuple[list, int]]
ANGLE_MIN, INCREMENT = cv.ring_angles(16)


def scan(stamp: int, ranges: np.ndarray | None = None) -> LaserScan:
    values = np.full(16, 3.0) if ranges is None else ranges
    return cv.encode_scan(values, angle_min=ANGLE_MIN, angle_increment=INCREMENT, range_min=0.0, range_max=4.0,
                          stamp_ns=stamp)


def goal(stamp: int) -> LaserScan:
    return cv.encode_goal(0.5, 2.0, range_max=11.3, stamp_ns=stamp)


def step(stamp: int, outcome: str, index: int, reward: float = 0.0) -> DiagnosticArray:
    return cv.encode_step(cv.StepStatus(outcome, 0, index, reward, outcome in ("goal", "collision"),
                                        outcome == "timeout", stamp))


def test_pairs_by_stamp_counts_bad_input_and_keeps_running(ros_context: object, tmp_path: Path,
                                                           learner_node_process: StartNode,
                                                           spin_until: Callable[..., None]) -> None:
    checkpoint = tmp_path / "learner.npz"
    learner = learner_node_process(f"checkpoint_out:={checkpoint}", "reduce_every_episodes:=1")
    node = rclpy.create_node("learner_feeder", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    commands: list[TwistStamped] = []
    episodes: list[cv.EpisodeResult] = []
    counters: dict[str, int] = {}

    def until(predicate: Callable[[], bool], what: str) -> None:
        spin_until(executor, predicate, lambda: f"{what}; counters {counters}")

    def on_diagnostics(msg: DiagnosticArray) -> None:
        counters.update(cv.decode_counters(msg).get("learner_node", {}))

    try:
        node.create_subscription(TwistStamped, cv.CMD_VEL_TOPIC, lambda msg: commands.append(msg.twist),
                                 cv.COMMAND_QOS)
        node.create_subscription(DiagnosticArray, cv.EPISODE_TOPIC,
                                 lambda msg: episodes.extend(cv.decode_episodes(msg)), cv.STATE_QOS)
        node.create_subscription(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, on_diagnostics, cv.DIAGNOSTICS_QOS)
        scans = node.create_publisher(LaserScan, cv.SCAN_TOPIC, cv.STATE_QOS)
        goals = node.create_publisher(LaserScan, cv.GOAL_TOPIC, cv.STATE_QOS)
        steps = node.create_publisher(DiagnosticArray, cv.STEP_TOPIC, cv.STATE_QOS)
        until(lambda: all(p.get_subscription_count() for p in (scans, goals, steps)), "the node's subscriptions")

        scans.publish(scan(0))
        goals.publish(goal(0))
        steps.publish(step(0, "reset", 0))
        until(lambda: len(commands) == 1, "the first command")
        first = commands[0]
        assert math.hypot(first.linear.x, first.linear.y) == pytest.approx(2.5)
        assert first.angular.z == 0.0

        steps.publish(step(PERIOD, "running", 1, 0.01))
        goals.publish(goal(PERIOD))
        scans.publish(scan(PERIOD))
        until(lambda: len(commands) == 2, "the command of a step sent out of order")

        scans.publish(scan(0))
        scans.publish(scan(5 * PERIOD, np.full(5, 3.0)))
        bad = np.full(16, 3.0)
        bad[3] = np.nan
        scans.publish(scan(5 * PERIOD, bad))
        goals.publish(LaserScan())
        scans.publish(scan(2 * PERIOD))
        goals.publish(goal(2 * PERIOD))
        for target, outcome in ((3, "running"), (4, "goal")):
            stamp = target * PERIOD
            scans.publish(scan(stamp))
            goals.publish(goal(stamp))
            steps.publish(step(stamp, outcome, target, 1.0 if outcome == "goal" else 0.01))
        until(lambda: len(commands) == 4 and len(episodes) == 1, "the commands and the episode report")
        assert (commands[3].linear.x, commands[3].linear.y) == (0.0, 0.0), "a terminal step asks for a reset"
        assert episodes[0].outcome == "goal" and episodes[0].global_step == 2
        until(lambda: counters.get("rejected /goal: no beam") == 1 and counters.get("unpaired") == 1,
              "the counters on /diagnostics")
        assert counters["stale"] == 1
        assert counters["rejected /scan: wrong length"] == 1
        assert counters["rejected /scan: not a measurement"] == 1
        assert counters["resynchronised (step gap)"] == 1
        assert counters["transitions"] == 2
        assert counters["reductions"] == 1
        assert counters["decision_latency_us_p50"] > 0
        assert learner.poll() is None, "learner_node died on bad input"
    finally:
        executor.shutdown()
        node.destroy_node()
        learner.send_signal(signal.SIGINT)
        _, stderr = learner.communicate(timeout=30)
    assert learner.returncode == 0, stderr
    assert "rejected a message on /scan (wrong length)" in stderr
    restored = load_learner(checkpoint)
    assert restored.global_step == 2 and restored.episode == 1


@pytest.mark.parametrize(
    ("param", "named"),
    [("no_such_parameter:=1", "no_such_parameter"), ("sectors:=0", "sectors"), ("mode:=fly", "mode"),
     ("epsilon_start:=1.5", "epsilon_start"), ("reduction_ranks:=[2,2]", "reduction_ranks"),
     ("max_speed:=fast", "max_speed"), ("max_seconds:=-1.0", "max_seconds")],
)
def test_bad_parameter_stops_the_node_naming_it(param: str, named: str, learner_node_process: StartNode) -> None:
    process = learner_node_process(param, "rule_base:=reduced") if named == "reduction_ranks" else \
        learner_node_process(param)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 2, stderr
    assert named in stderr and "Traceback" not in stderr


def test_observing_before_the_status_arrives_learns_exactly_what_in_process_training_learns(
        ros_context: object, lockstep_drive: Drive, lockstep_agent: Callable[..., object]) -> None:
    from rclpy.parameter import Parameter

    from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
    from fuzzy_q_ros.navigation.agent import NavigationAgent
    from fuzzy_q_ros.navigation.defaults import DEFAULT_STEPS, learner_config
    from fuzzy_q_ros.navigation.state import StateDesign
    from fuzzy_q_ros.nodes.learner_node import LearnerNode

    results = []
    for status_first in (True, False):
        node = LearnerNode(context=ros_context, parameter_overrides=[Parameter("checkpoint_out", value="")])
        try:
            commands, early = lockstep_drive(node, status_first, 400)
            assert early == (0 if status_first else node.counters["transitions"])
            results.append((commands, node.lifecycle.learner.value_function.q.copy(), node.counters["transitions"]))
        finally:
            node.destroy_node()

    design = StateDesign()
    recorder = lockstep_agent(NavigationAgent(FuzzyQLearner(design.rule_base(), learner_config(DEFAULT_STEPS)), design,
                                              learn=True))
    recorder_commands, _ = lockstep_drive(recorder, False, 400)
    for commands, q, transitions in results:
        assert commands == recorder_commands
        assert transitions == recorder.counters["transitions"] > 300
        assert np.array_equal(q, recorder.agent.learner.value_function.q)

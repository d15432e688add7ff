"""The attacks of docs/threat-model.md on a training graph (sim_node and learner_node in their own processes, over
real DDS on loopback): an attacker on the domain answers every step with far-future stamps, extra commands or
forged statuses. Training advances to its budget with the lockstep intact: every command the sim applied came from
the learner and made one step, and every step became one learned transition (the sim's step counter equals the
learner's transition count), while the attacker's messages are counted by reason."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from msg_tools import cdr  # noqa: E402
from msg_tools import conversions as cv  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PERIOD = 100_000_000
STEPS = 1000
ATTACK_EVERY = 2
TIMEOUT_S = 90.0
SETTLING = 10
"""Attacks whose messages may not be counted yet in the last /diagnostics read (the counters are sent at 1 Hz)."""
ANGLE_MIN, INCREMENT = cv.ring_angles(16)


def scan_at(stamp: int) -> bytes:
    return cv.serialize_scan([3.0] * 16, angle_min=ANGLE_MIN, angle_increment=INCREMENT, range_min=0.0,
                             range_max=4.0, stamp_ns=stamp, scan_time=0.1)


def goal_at(stamp: int) -> bytes:
    return cv.serialize_goal(0.5, 2.0, range_max=11.3, stamp_ns=stamp)


def status_at(stamp: int, reward: float = 0.5, step: int = 1, outcome: str = "running") -> bytes:
    return cv.serialize_step(cv.StepStatus(outcome, 0, step, reward, outcome in ("goal", "collision"),
                                           outcome == "timeout", stamp))


class Attacker:
    """A node on the graph's domain that reacts to every :data:`ATTACK_EVERY`-th step with ``attack(self, stamp)``
    and reads both nodes' counters."""

    def __init__(self, context: object, attack: Callable[[Attacker, int], None], replay: bool = False) -> None:
        self.node = rclpy.create_node("attacker", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.attack = attack
        self.counters: dict[str, dict[str, int]] = {}
        self.steps_seen = 0
        self.attacks = 0
        self.latest = -1
        self.replay = replay
        self.own: set[bytes] = set()
        self.scan = self.node.create_publisher(LaserScan, cv.SCAN_TOPIC, cv.STATE_QOS)
        self.goal = self.node.create_publisher(LaserScan, cv.GOAL_TOPIC, cv.STATE_QOS)
        self.step = self.node.create_publisher(DiagnosticArray, cv.STEP_TOPIC, cv.STATE_QOS)
        self.command = self.node.create_publisher(TwistStamped, cv.CMD_VEL_TOPIC, cv.COMMAND_QOS)
        self.learner_commands: list[bytes] = []
        self.scan_reader = self.node.create_subscription(LaserScan, cv.SCAN_TOPIC, self.on_scan,
                                                         cv.STATE_SUBSCRIPTION_QOS, raw=True)
        self.node.create_subscription(TwistStamped, cv.CMD_VEL_TOPIC, self.on_command, cv.COMMAND_QOS, raw=True)
        self.node.create_subscription(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, self.on_diagnostics,
                                      QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))

    def join(self, deadline: float) -> None:
        """Once this node reads the sim's /scan (its own scan writer and the sim's matched), subscribe to
        /fuzzy_q/episode: the learner holds its first command until that reader is there (``episode_subscribers``),
        so no step goes by unseen while discovery with the sim is still under way (on a loaded machine it can
        finish well after discovery with the learner)."""
        while self.scan_reader.get_publisher_count() < 2:
            assert time.monotonic() < deadline, "the sim's /scan never matched the attacker"
            self.executor.spin_once(timeout_sec=0.05)
        self.node.create_subscription(DiagnosticArray, cv.EPISODE_TOPIC, lambda _msg: None, cv.STATE_QOS)

    def on_scan(self, data: bytes) -> None:
        """A step of the sim (not one of the attacker's own scans, all off the sim's next stamps): attack."""
        fields = cdr.read_laser_scan(data)
        stamp = cv.parts_to_ns(fields.stamp_sec, fields.stamp_nanosec)
        if stamp % PERIOD == 0 and self.latest < stamp < self.latest + 1000 * PERIOD:
            self.latest = stamp
            self.steps_seen += 1
            if self.steps_seen % ATTACK_EVERY == 0:
                self.attacks += 1
                self.attack(self, stamp)

    def on_command(self, data: bytes) -> None:
        """A command of the learner (not one of the attacker's): replayed at once when ``replay``."""
        if data in self.own:
            return
        self.learner_commands.append(data)
        if self.replay:
            self.send_command(data)

    def send_command(self, data: bytes) -> None:
        self.own.add(data)
        self.command.publish(data)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name in ("sim_node", "learner_node"):
                self.counters[status.name] = cv.decode_counters(DiagnosticArray(status=[status]))[status.name]

    def done(self) -> bool:
        sim, learner = self.counters.get("sim_node", {}), self.counters.get("learner_node", {})
        return bool(learner.get("budget_reached")) and sim.get("steps") == learner.get("transitions")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def future_stamps(attacker: Attacker, stamp: int) -> None:
    """Eight complete steps far in the future, and eight scans between the sim's stamps just ahead (a full
    pairing window of steps the sim never publishes)."""
    for i in range(8):
        far = stamp + (10_000 + i) * PERIOD
        attacker.scan.publish(scan_at(far))
        attacker.goal.publish(goal_at(far))
        attacker.step.publish(status_at(far))
        attacker.scan.publish(scan_at(stamp + PERIOD // 2 + i * PERIOD))


def extra_commands(attacker: Attacker, stamp: int) -> None:
    """Commands for the past and the future, and bytes that are no command (besides a replay of every command
    of the learner as soon as it is seen)."""
    for other in (stamp - PERIOD, stamp - 5 * PERIOD, stamp + 2 * PERIOD, stamp + 1000 * PERIOD):
        attacker.send_command(cv.serialize_command((2.5, 0.0, 0.0), max(other, 0)))
    attacker.send_command(b"\x00\x01\x00\x00garbage")


def forged_statuses(attacker: Attacker, stamp: int) -> None:
    """Statuses for the next step with a reward of 1e308 and with flags that contradict the outcome, a battery
    status on the step topic, and a second status for the step before the one just published (a forged status
    that wins the race against the sim's for a step still due is learned: docs/threat-model.md)."""
    attacker.step.publish(status_at(stamp + PERIOD, reward=1e308))
    attacker.step.publish(status_at(stamp + PERIOD, reward=-11.0))
    attacker.step.publish(cdr.diagnostic_array(*divmod(stamp + PERIOD, 1_000_000_000), "", [
        cdr.StatusFields(0, "sim_node/step", "goal", "", (("episode", "0"), ("step", "1"), ("reward", "1.0"),
                                                           ("terminated", "0"), ("truncated", "0")))]))
    battery = DiagnosticArray(status=[DiagnosticStatus(name="battery", message="12.6 V",
                                                       values=[KeyValue(key="voltage", value="12.6")])])
    battery.header.stamp = cv.ns_to_stamp(stamp + PERIOD)
    attacker.step.publish(battery)
    attacker.step.publish(status_at(max(stamp - PERIOD, 0), reward=10.0))


def run_attacked(context: object, tmp_path: Path, attack: Callable[[Attacker, int], None],
                 replay: bool = False) -> tuple[dict, int]:
    """Train STEPS steps under ``attack``; the final counters of both nodes and the number of attacks made."""
    sim = subprocess.Popen([sys.executable, "-m", "sim_node.node", "--ros-args", "-p", "seed:=3"],
                           stderr=subprocess.DEVNULL)
    learner = subprocess.Popen([sys.executable, "-m", "fuzzy_q_ros.nodes.learner_node", "--ros-args",
                                "-p", f"max_steps:={STEPS}", "-p", f"checkpoint_out:={tmp_path / 'learner.npz'}",
                                "-p", "episode_subscribers:=1"],
                               stderr=subprocess.DEVNULL)
    attacker = Attacker(context, attack, replay)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        attacker.join(deadline)
        while not attacker.done():
            assert time.monotonic() < deadline, f"training did not finish under attack: {attacker.counters}"
            assert sim.poll() is None and learner.poll() is None, "a node died under attack"
            attacker.executor.spin_once(timeout_sec=0.05)
        assert attacker.attacks > 10, "the attacker saw the steps"
        return attacker.counters, attacker.attacks
    finally:
        attacker.close()
        for process in (learner, sim):
            process.terminate()
            process.wait(timeout=30)


def assert_lockstep_intact(run: tuple[dict, int]) -> tuple[dict, dict, int]:
    counters, attacks = run
    sim, learner = counters["sim_node"], counters["learner_node"]
    assert learner["transitions"] >= STEPS and sim["steps"] == learner["transitions"], "a transition per step"
    assert sim["accepted"] == sim["steps"] + sim["episodes"] - 1, "every applied command made one step"
    assert learner.get("resynchronised (step gap)", 0) == 0 and learner.get("resynchronised (stamp gap)", 0) == 0
    assert learner.get("interrupted episodes", 0) == 0
    return sim, learner, attacks


def test_far_future_stamps_neither_stall_nor_evict_the_real_step(ros_context: object, tmp_path: Path) -> None:
    _, learner, attacks = assert_lockstep_intact(run_attacked(ros_context, tmp_path, future_stamps))
    assert learner["future"] >= 8 * 3 * (attacks - SETTLING), "the far-future steps were dropped"
    assert learner["unpaired"] + learner.get("window full", 0) > 0, "the near-future scans were dropped"


def test_extra_commands_step_nothing(ros_context: object, tmp_path: Path) -> None:
    sim, _, _ = assert_lockstep_intact(run_attacked(ros_context, tmp_path, extra_commands, replay=True))
    for reason in ("duplicate", "stale", "future", "malformed"):
        assert sim[f"rejected_{reason}"] > 0, reason
    refused = sum(sim[f"rejected_{reason}"] for reason in ("duplicate", "stale", "future", "malformed"))
    assert sim["commands"] == sim["accepted"] + refused


def test_forged_statuses_are_refused_or_too_late(ros_context: object, tmp_path: Path) -> None:
    _, learner, attacks = assert_lockstep_intact(run_attacked(ros_context, tmp_path, forged_statuses))
    assert learner["rejected /fuzzy_q/step: reward out of range"] >= 2 * (attacks - SETTLING)
    assert learner["rejected /fuzzy_q/step: malformed"] >= 2 * (attacks - SETTLING)
    assert learner["stale"] + learner.get("repeated", 0) > 0

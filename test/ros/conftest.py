"""Fixtures of the ros tier: spinning an executor until a condition holds, learner_node in its own process, the
sim's lockstep protocol played against an in-process node, and the in-process agent a lockstep learner is compared
with. Messages and rclpy are imported where they are used, so that collecting this tier without the `ros` extra still
reaches each module's own ``importorskip``."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from fuzzy_q_ros.navigation.agent import NavigationAgent

LEARNER_CONFIG = Path(__file__).resolve().parents[2] / "config" / "learner_node.yaml"
PERIOD = 100_000_000
"""The sim's step, in nanoseconds: the stamp of observation k is k periods."""


def spin_until(executor: object, predicate: Callable[[], bool], what: str | Callable[[], str],
               timeout: float = 30.0) -> None:
    """Spin ``executor`` until ``predicate()`` holds; fail naming ``what`` (a text, or a callable giving the text at
    the time-out, e.g. with the counters seen) after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what() if callable(what) else what}"
        executor.spin_once(timeout_sec=0.01)


@pytest.fixture(scope="session", name="spin_until")
def spin_until_fixture() -> Callable[..., None]:
    """:func:`spin_until`."""
    return spin_until


def start_learner_node(*params: str) -> subprocess.Popen[str]:
    """learner_node in its own process with config/learner_node.yaml and ``-p`` overrides ``PARAMS``, stderr piped."""
    args = [sys.executable, "-m", "fuzzy_q_ros.nodes.learner_node", "--ros-args", "--params-file", str(LEARNER_CONFIG)]
    for param in params:
        args += ["-p", param]
    return subprocess.Popen(args, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="session")
def learner_node_process() -> Callable[..., subprocess.Popen[str]]:
    """:func:`start_learner_node`."""
    return start_learner_node


def _sim_messages(world: object, obs: object, stamp: int, status: object) -> tuple:
    """The /scan, /goal and /fuzzy_q/step messages sim_node publishes for one observation."""
    from msg_tools import conversions as cv

    cfg = world.config
    angle_min, increment = cv.ring_angles(cfg.num_rays)
    return (cv.encode_scan(obs.scan_ranges, angle_min=angle_min, angle_increment=increment, range_min=0.0,
                           range_max=cfg.ray_range, stamp_ns=stamp),
            cv.encode_goal(obs.goal_bearing, obs.goal_distance, range_max=cfg.arena_diagonal, stamp_ns=stamp),
            cv.encode_step(status))


def drive_lockstep(node: object, status_first: bool, steps: int) -> tuple[list, int]:
    """Run the sim's lockstep protocol against ``node`` (a LearnerNode in this process, or anything with its
    ``on_scan``, ``on_goal``, ``on_step`` and ``send``) for ``steps`` commands; the step status of each observation
    is delivered before or after its scan and goal. Returns the commands and how many steps were observed before
    their status arrived."""
    from msg_tools import conversions as cv
    from sim_node.world import World, WorldConfig

    world = World(WorldConfig(seed=5))
    commands: list = []
    node.send = lambda command, *stamp: commands.append(command)
    obs = world.reset()
    status = cv.StepStatus("reset", world.episode, 0, 0.0, False, False, 0)
    terminal = False
    early = 0
    for counter in range(1, steps + 1):
        scan_msg, goal_msg, step_msg = _sim_messages(world, obs, (counter - 1) * PERIOD, status)
        for handler, msg in ([(node.on_step, step_msg)] if status_first else []) + [
                (node.on_scan, scan_msg), (node.on_goal, goal_msg)] + ([] if status_first else [
                (node.on_step, step_msg)]):
            handler(msg)
            early += any(entry.observation is not None for entry in getattr(node, "pending", {}).values())
        assert len(commands) == counter, "every complete step gets exactly one command"
        if terminal:
            obs, status, terminal = world.reset(), cv.StepStatus("reset", world.episode, 0, 0.0, False, False,
                                                                 counter * PERIOD), False
            continue
        obs, reward, terminated, truncated, info = world.step(commands[-1])
        terminal = terminated or truncated
        status = cv.StepStatus(info["outcome"], world.episode, info["step"], reward, terminated, truncated,
                               counter * PERIOD)
    world.close()
    return commands, early


@pytest.fixture(scope="session")
def lockstep_drive() -> Callable[[object, bool, int], tuple[list, int]]:
    """:func:`drive_lockstep`."""
    return drive_lockstep


class LockstepAgent:
    """``agent`` (a NavigationAgent, learning or not) in this process as a lockstep learner_node would drive it, for
    :func:`drive_lockstep`: the decoded scan and goal of each step (both stamped as the step's status), a start on
    each reset, one command per step and a zero command after a terminal step. ``counters["transitions"]`` counts the
    steps after each reset, as the node's counter does, so the node can be compared with it."""

    ZERO = (0.0, 0.0, 0.0)

    def __init__(self, agent: NavigationAgent) -> None:
        from msg_tools import conversions

        self.agent = agent
        self.conversions = conversions
        self.scan = self.goal = self.send = None
        self.counters = {"transitions": 0}

    def on_scan(self, msg: object) -> None:
        self.scan = self.conversions.decode_scan(msg)

    def on_goal(self, msg: object) -> None:
        self.goal = self.conversions.decode_goal(msg)

    def on_step(self, msg: object) -> None:
        scan, goal, status = self.scan, self.goal, self.conversions.decode_step(msg)
        assert scan.stamp_ns == goal.stamp_ns == status.stamp_ns, "the step's scan and goal came before its status"
        if status.outcome == "reset":
            self.send(self.agent.start(scan.ranges, scan.angles, goal.bearing, goal.distance))
            return
        command = self.agent.step(scan.ranges, scan.angles, goal.bearing, goal.distance, reward=status.reward,
                                  terminated=status.terminated, truncated=status.truncated)
        self.counters["transitions"] += 1
        self.send(self.ZERO if command is None else command)


@pytest.fixture(scope="session")
def lockstep_agent() -> Callable[[NavigationAgent], LockstepAgent]:
    """:class:`LockstepAgent`."""
    return LockstepAgent

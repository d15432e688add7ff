"""The learner process needs no simulator: ``learner_node`` runs a lockstep episode against a real ``sim_node`` over
DDS while, in its own process, importing ``sim_node`` or ``pybullet`` raises. The task facts both sides share live
below both (:mod:`fuzzy_q_ros.task`)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from sim_node.node import SimNode  # noqa: E402

pytestmark = pytest.mark.slow
BLOCKED = ("sim_node", "pybullet")
LEARNER_WITHOUT_SIMULATOR = f"""
import importlib.abc, sys

class NoSimulator(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {BLOCKED!r}:
            raise ImportError(f"the learner process must not import {{name}}")
        return None

sys.meta_path.insert(0, NoSimulator())
from fuzzy_q_ros.nodes.learner_node import main
main(sys.argv[1:])
"""


def test_learner_node_runs_an_episode_where_the_simulator_cannot_be_imported(ros_context: object,
                                                                           tmp_path: Path) -> None:
    checkpoint = tmp_path / "learner.npz"
    learner = subprocess.Popen(
        [sys.executable, "-c", LEARNER_WITHOUT_SIMULATOR, "--ros-args", "-p", "max_episodes:=2",
         "-p", f"checkpoint_out:={checkpoint}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sim = SimNode(context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(sim)
    try:
        deadline = time.monotonic() + 90.0
        while not checkpoint.exists() and learner.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        steps = sim.counters["steps"]
    finally:
        learner.send_signal(signal.SIGINT)
        try:
            _, stderr = learner.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            learner.kill()
            _, stderr = learner.communicate(timeout=10)
        executor.shutdown()
        sim.destroy_node()
    assert "must not import" not in stderr, stderr
    assert "Traceback" not in stderr, stderr
    assert checkpoint.exists(), f"the learner wrote no checkpoint after its 2 episodes:\n{stderr}"
    assert learner.returncode == 0, stderr
    assert steps > 0, "the sim stepped on the learner's commands"

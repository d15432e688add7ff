"""A checkpoint driving the realtime sim as a robot over real DDS: the deploy protocol of ``fuzzy_q bench deploy``.

``sim_node`` (``mode: realtime``, ``topics: standard``: ``/scan``, ``/odom``, ``/clock``, ``/cmd_vel``) and
``policy_node`` (the checkpoint, ``trigger: scan``, ``use_sim_time``) run as two processes on a private,
loopback-only ROS 2 domain; this process joins it with an
:class:`~fuzzy_q_ros.nodes.episode_runner.EpisodeRunner`, which plays the episodes of the chosen seeds and counts
their outcomes, and with a node that reads both processes' ``/diagnostics``. The runner is made only once the policy
reports odometry from the sim (the two processes have discovered each other), so the first episode is driven like
the others. At the end the two nodes' counters are read once more (they publish at 1 Hz) and both are stopped with
SIGINT; a node that died, or a run that stalled, raises.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.nodes.episode_runner import EpisodeOutcome, EpisodeRunner
from fuzzy_q_ros.orchestration.graph_run import own_counters
from fuzzy_q_ros.orchestration.launcher import Graph, NodeSpec, ParameterValue, config_dir
from fuzzy_q_ros.orchestration.private_node import private_node
from msg_tools import conversions as cv

NODES = ("sim_node", "policy_node")
CONNECT_TIMEOUT_S = 60.0
"""Wall time for both processes to start and the policy to hear the sim's odometry."""
LATENCY_WINDOW = 100_000
"""The policy's decision-latency window: every decision of a run of a few hundred episodes."""


@dataclass(frozen=True)
class DeployConfig:
    """One deploy run: ``episodes`` episodes from ``first_seed`` driven by ``checkpoint``, ``/cmd_vel`` as
    TwistStamped when ``stamped``, the sim at ``real_time_factor``; ``sim`` and ``policy`` are further parameter
    overrides of the two nodes (e.g. a ``step_limit``)."""

    checkpoint: Path
    first_seed: int
    episodes: int
    stamped: bool = False
    real_time_factor: float = 10.0
    sim: Mapping[str, ParameterValue] = field(default_factory=dict)
    policy: Mapping[str, ParameterValue] = field(default_factory=dict)


@dataclass
class DeployResult:
    """What a deploy run saw: the runner's outcomes and result, each node's last counters, the wall time (s)."""

    outcomes: list[EpisodeOutcome]
    runner: dict[str, Any]
    counters: dict[str, dict[str, int]]
    seconds: float
    ignored: Counter[str]


def node_specs(config: DeployConfig) -> list[NodeSpec]:
    """The sim's and the policy's process specs (``config/<node>.yaml`` with the run's overrides)."""
    sim = {"mode": "realtime", "topics": "standard", "stamped": config.stamped,
           "real_time_factor": float(config.real_time_factor), **config.sim}
    policy = {"checkpoint": str(config.checkpoint), "trigger": "scan", "stamped": config.stamped,
              "use_sim_time": True, "latency_window": LATENCY_WINDOW, **config.policy}
    return [NodeSpec.of("sim_node", **sim),
            NodeSpec("policy_node", "fuzzy_q_ros.nodes.policy_node", config_dir() / "policy_node.yaml", policy)]


def run_deploy(config: DeployConfig, out: Path) -> DeployResult:
    """Run the deploy protocol (module docstring); node logs go to ``out/<node>.log``."""
    ignored: Counter[str] = Counter()
    counters: dict[str, dict[str, int]] = {}
    received: Counter[str] = Counter()
    with private_node("fuzzy_q_deploy") as (lease, node, executor):

        def on_diagnostics(data: bytes) -> None:
            for name, values in own_counters(data, frozenset(NODES), None, ignored, counters).items():
                counters[name] = values
                received[name] += 1

        node.create_subscription(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, on_diagnostics, cv.DIAGNOSTICS_QOS,
                                 raw=True)
        graph = Graph(node_specs(config), out, {**lease.env(), "PYTHONUNBUFFERED": "1"})
        began = time.monotonic()
        try:
            graph.start()
            _spin_until(executor, graph, lambda: counters.get("policy_node", {}).get("odometry", 0) > 0,
                        timeout=CONNECT_TIMEOUT_S, what="the policy to receive the sim's odometry", out=out)
            runner = EpisodeRunner(context=node.context, parameter_overrides=[
                Parameter("first_seed", value=config.first_seed), Parameter("episodes", value=config.episodes)])
            executor.add_node(runner)
            while not runner.finished:
                executor.spin_once(timeout_sec=0.05)
                graph.check()
            if runner.phase == "stalled":
                raise FuzzyQError(f"the deploy run stalled after {len(runner.outcomes)} episodes (counters: "
                                  f"{counters}); see the node logs in {out}")
            seconds = time.monotonic() - began
            settled = {name: received[name] + cv.SETTLE_DIAGNOSTICS for name in NODES}
            _spin_until(executor, graph, lambda: all(received[n] >= settled[n] for n in NODES), timeout=10.0,
                        what="the nodes' last counters", out=out)
            result = DeployResult(list(runner.outcomes), runner.result(), dict(counters), seconds, ignored)
            executor.remove_node(runner)
            runner.destroy_node()
            graph.stop_checked()
        finally:
            graph.stop()
    return result


def _spin_until(executor: Any, graph: Graph, done: Callable[[], bool], *, timeout: float, what: str,
                out: Path) -> None:
    """Spin until ``done()``; a node that ended, or ``timeout`` s of wall time, raises naming ``what``."""
    end = time.monotonic() + timeout
    while not done():
        executor.spin_once(timeout_sec=0.05)
        graph.check()
        if time.monotonic() > end:
            raise FuzzyQError(f"timed out after {timeout:g} s waiting for {what}; see the node logs in {out}")

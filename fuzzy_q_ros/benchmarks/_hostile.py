"""Hostile inputs of ``fuzzy_q bench reliability``, one home for them: each node's table of bad parameter values,
the sweep specifications that once hung or failed inside trials, the checkpoint forgeries that were once accepted,
and the other graph that publishes statuses under the training graph's node names.

The tests that hold the same property read the same tables (``test/ros/test_node_parameters.py``,
``test/unit/test_cli_refusals.py``, ``test/unit/test_checkpoint_limits.py``, ``test/unit/test_checkpoint_labels.py``,
``test/e2e/test_foreign_graph.py``); the bench runs every entry as a user would, with a timeout, and counts what was
not refused cleanly.
"""

from __future__ import annotations

import io
import os
import sys
import threading
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fuzzy_q_ros.core.checkpoint import save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.navigation.defaults import ROBOT_DESIGNS
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.orchestration.launcher import NODE_MODULES, NodeSpec

POLICY_MODULE = "fuzzy_q_ros.nodes.policy_node"


@dataclass(frozen=True)
class BadParameter:
    """A node started with one bad ``-p`` override must exit 2 with ``<node>: error: <named>`` and no traceback."""

    node: str
    override: str
    named: str

    def command(self) -> list[str]:
        """The node's command line with the override (the policy node driving the straight-line policy, which needs
        no checkpoint)."""
        if self.node in NODE_MODULES:
            return [*NodeSpec.of(self.node).command(), "-p", self.override]
        return [sys.executable, "-m", POLICY_MODULE, "--ros-args", "-p", "policy:=straight", "-p", self.override]


BAD_PARAMETERS: tuple[BadParameter, ...] = (
    BadParameter("sim_node", "seed:=-1", "parameter seed: -1 is outside its range"),
    BadParameter("sim_node", "num_rays:=10000000", "parameter num_rays: 10000000 is outside its range"),
    BadParameter("sim_node", "obstacle_count:=10000000", "parameter obstacle_count: 10000000 is outside its range"),
    BadParameter("sim_node", "control_period:=1.0e-12", "parameter control_period: 1e-12 is outside its range"),
    BadParameter("sim_node", "sweep_spacing:=1.0e-9", "parameter sweep_spacing: 1e-09 is outside its range"),
    BadParameter("sim_node", "num_ray:=8", "unknown parameter(s) num_ray"),
    BadParameter("sim_node", "seed:=abc", "parameter seed:"),
    BadParameter("sim_node", "control_period:=.nan", "parameter control_period:"),
    BadParameter("sim_node", "max_speed:=.inf", "parameter max_speed:"),
    BadParameter("sim_node", "max_speed:=-.inf", "parameter max_speed:"),
    BadParameter("sim_node", "ray_range:=1.0e308", "parameter ray_range:"),
    BadParameter("sim_node", "obstacle_count:=-3", "parameter obstacle_count: -3 is outside its range"),
    BadParameter("sim_node", "step_limit:=1.5", "parameter step_limit:"),
    BadParameter("monitor_node", "web_viewer_port:=70000", "parameter web_viewer_port: 70000 is outside its range"),
    BadParameter("monitor_node", "recording_pat:=x.rrd", "unknown parameter(s) recording_pat"),
    BadParameter("monitor_node", "recording_path:=/proc/fuzzy_q.rrd",
                 "the recording cannot start: Failed to create file"),
    BadParameter("monitor_node", "recording_path:=/proc/version/fuzzy_q.rrd",
                 "recording_path /proc/version/fuzzy_q.rrd: cannot create its directory"),
    BadParameter("monitor_node", "bind_address:=not.an.address",
                 "bind address 'not.an.address' is neither an IPv4/IPv6 address nor a host name that resolves"),
    BadParameter("monitor_node", "robot_radius:=.nan", "parameter robot_radius:"),
    BadParameter("monitor_node", "robot_radius:=1.0e308", "parameter robot_radius:"),
    BadParameter("monitor_node", "arena_every_n_steps:=-1", "parameter arena_every_n_steps: -1 is outside its range"),
    BadParameter("monitor_node", "grpc_port:=abc", "parameter grpc_port:"),
    BadParameter("learner_node", "checkpoint_out:=/no/such/directory/checkpoint.npz",
                 "parameter checkpoint_out: the directory of /no/such/directory/checkpoint.npz does not exist"),
    BadParameter("learner_node", "pairing_window:=0", "parameter pairing_window: 0 is outside its range"),
    BadParameter("learner_node", "num_rayz:=16", "unknown parameter(s) num_rayz"),
    BadParameter("learner_node", "reduction_ranks:=[0]",
                 "parameter reduction_ranks: 1 ranks for the 11 modes of this design"),
    BadParameter("learner_node", "reduction_ranks:=[100,100,100,100,100,100,100,100,100,100,100]",
                 "parameter reduction_ranks [100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100]: each rank must "
                 "be in [1,"),
    BadParameter("learner_node", "step_size:=.nan", "parameter step_size:"),
    BadParameter("learner_node", "discount:=.inf", "parameter discount:"),
    BadParameter("learner_node", "max_seconds:=1.0e308", "parameter max_seconds:"),
    BadParameter("learner_node", "max_steps:=-1", "parameter max_steps: -1 is outside its range"),
    BadParameter("learner_node", "replay_capacity:=1000000000", "parameter replay_capacity: 1000000000 is outside"),
    BadParameter("learner_node", "sectors:=abc", "parameter sectors:"),
    BadParameter("policy_node", "max_linear_speed:=1.0e308",
                 "parameter max_linear_speed: 1e+308 is outside its range [0.001, 1000]"),
    BadParameter("policy_node", "max_angular_speed:=1.0e300",
                 "parameter max_angular_speed: 1e+300 is outside its range [0.001, 1000]"),
    BadParameter("policy_node", "input_timeout:=1.0e30", "parameter input_timeout: 1e+30 is outside its range"),
    BadParameter("policy_node", "control_period:=.nan", "parameter control_period:"),
    BadParameter("policy_node", "input_timeout:=-.inf", "parameter input_timeout:"),
    BadParameter("policy_node", "sectors:=-1", "parameter sectors: -1 is outside its range"),
    BadParameter("policy_node", "scan_yaw:=abc", "parameter scan_yaw:"),
    BadParameter("policy_node", "polcy:=straight", "unknown parameter(s) polcy"),
)
"""Every node's bad values: NaN, infinities, 1e308, negative counts, absurd sizes, wrong types, unknown names, paths
that cannot be written and addresses that are none."""


@dataclass(frozen=True)
class HostileSpec:
    """A ``fuzzy_q sweep`` specification that must be refused up front, before Ray starts, naming ``named``."""

    spec: dict[str, Any]
    named: str


HOSTILE_SWEEP_SPECS: tuple[HostileSpec, ...] = (
    HostileSpec({"grid": {f"hyper.p{i}": list(range(10)) for i in range(12)}},
                "the specification expands to 1,000,000,000,000 trials, more than the 10,000"),
    HostileSpec({"samples": {"count": 1_000_000_000_000, "params": {"hyper.step_size": {"uniform": [0.1, 0.9]}}}},
                "the specification expands to 1,000,000,000,000 trials"),
    HostileSpec({"seeds": list(range(200_000))}, "the specification expands to 200,000 trials"),
    HostileSpec({"base": {"design.sectors": 64, "design.actions": 1024}},
                "the full rule base of this design would hold"),
    HostileSpec({"base": {"learner": "reduced", "ranks": [100_000] * 11}}, "ranks [100000, 100000"),
    HostileSpec({"base": {"learner": "scratch", "ranks": [0]}}, "ranks: 1 ranks for the 11 modes of this design"),
    HostileSpec({"base": {"steps": 10**21}}, "steps must be <= 1,000,000,000, got 1,000,000,000,000,000,000,000"),
)
"""Specs that once hung the sweep with no output (10^12 points, 200,000 seeds) or failed only inside trials."""

BINARY_SPEC = bytes(range(256))
"""A spec file that is no text (it once raised UnicodeDecodeError)."""

NOT_REAL_DTYPES = ("<U8", "complex128", "bool", "datetime64[s]", "V8", "int64", "uint8")
"""Dtypes of a checkpoint's ``q`` that every reader must refuse (strings and complex numbers were once cast)."""


@dataclass(frozen=True)
class BadLabels:
    """A fresh rule base of ``robot``'s own design saved with ``task`` labels its arrays deny, refused for
    ``reason``."""

    robot: str
    task: dict[str, str]
    reason: str


BAD_LABELS: tuple[BadLabels, ...] = (
    BadLabels("omni", {"robot": "omni", "design": "dense"}, "labelled design 'dense', but its partitions are not"),
    BadLabels("omni", {"robot": "diff_drive"},
              "labelled for the diff_drive robot, but its partitions are the omni robot's"),
    BadLabels("diff_drive", {"robot": "omni"},
              "labelled for the omni robot, but its partitions are the diff_drive robot's"),
    BadLabels("diff_drive", {"robot": "diff_drive", "design": "default"},
              "labelled design 'default', but its partitions"),
    BadLabels("omni", {"robot": "../../etc/passwd"}, "task robot '../../etc/passwd' is not one of"),
    BadLabels("omni", {"design": "../dense"}, "task design '../dense' is not one of"),
    BadLabels("omni", {"robot": "omni", "path": "/etc/passwd"}, r"unknown task labels \['path'\]"),
)
"""Labels that were once believed (``design: dense`` on default arrays) or copied (``../../etc/passwd``)."""


def robot_design(robot: str) -> StateDesign:
    """The state design a learner of ``robot`` uses by default."""
    return StateDesign(**ROBOT_DESIGNS.get(robot, {}))


def labelled_checkpoint(path: Path, design: StateDesign, task: dict[str, str]) -> Path:
    """A fresh full rule base of ``design`` saved at ``path`` with the ``task`` labels."""
    return save_learner(path, FuzzyQLearner(design.rule_base(), FQLConfig(seed=1)), task=task)


def npy_bytes(array: np.ndarray) -> bytes:
    """``array`` as a ``.npy`` entry."""
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def with_q_as(good: Path, dtype: str, path: Path) -> Path:
    """``good`` written to ``path`` with its ``q`` entry replaced by zeros of ``dtype`` and the same shape."""
    with zipfile.ZipFile(good) as archive:
        entries = {info.filename: archive.read(info) for info in archive.infolist()}
    q = np.load(io.BytesIO(entries["q.npy"]))
    entries["q.npy"] = npy_bytes(np.zeros(q.shape, dtype=dtype))
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    return path


FORGED_VALUES: dict[tuple[str, str], tuple[int, ...]] = {
    ("sim_node", "steps"): (-5, 10**9), ("sim_node", "commands"): (9,), ("learner_node", "transitions"): (10**9,),
    ("monitor_node", "rejected /scan"): (10**6,)}
"""(node, counter) -> the values :class:`ForgedStatuses` sends for it, which must never reach a training's counter."""


class ForgedStatuses:
    """Another graph on ``domain``: a node named ``sim_node`` that publishes on ``/diagnostics`` at 20 Hz until
    stopped ``sim_node`` with ``steps: -5``, ``sim_node`` with ``commands: 9`` and plausible-looking steps,
    ``learner_node`` past its budget, and once a second one array of 5,000 ``monitor_node`` statuses
    (:data:`FORGED_VALUES`)."""

    def __init__(self, domain: int) -> None:
        self.domain = domain
        self.stop = threading.Event()
        self.sent = 0

    def __enter__(self) -> ForgedStatuses:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        def status(name: str, **values: int) -> DiagnosticStatus:
            return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node("sim_node", context=self.context)
        publisher = self.node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        small = [DiagnosticArray(status=[status("sim_node", steps=-5)]),
                 DiagnosticArray(status=[status("sim_node", commands=9, steps=10**9)]),
                 DiagnosticArray(status=[status("learner_node", transitions=10**9, budget_reached=1)])]
        flood = DiagnosticArray(status=[status("monitor_node", **{"rejected /scan": 10**6})] * 5000)

        def publish() -> None:
            tick = 0
            while not self.stop.wait(0.05):
                for message in small:
                    publisher.publish(message)
                if tick % 20 == 0:
                    publisher.publish(flood)
                tick += 1
                self.sent += 1

        self.thread = threading.Thread(target=publish, daemon=True)
        self.thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        import rclpy

        self.stop.set()
        self.thread.join()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    @staticmethod
    def counted(counters: dict[str, dict[str, int]]) -> list[str]:
        """The ``node.key`` counters of a training's summary that hold a forged value (or any negative one)."""
        found = [f"{node}.{key}" for (node, key), values in FORGED_VALUES.items()
                 if counters.get(node, {}).get(key) in values]
        found += [f"{node}.{key}" for node, values in counters.items() for key, value in values.items() if value < 0]
        return sorted(set(found))

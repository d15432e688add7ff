"""Parameters of the three nodes: each declared with a read-only descriptor (description, type, range for numbers),
and every bad value or unknown name stops the node process at start-up with exit status 2 and a message naming the
parameter: no traceback, no hang."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from fuzzy_q_ros.orchestration.launcher import NODE_MODULES, NodeSpec
from msg_tools.parameters import RANGES

START_TIMEOUT_S = 60


@pytest.mark.parametrize(("node", "override", "named"), [
    ("sim_node", "seed:=-1", "parameter seed: -1 is outside its range"),
    ("sim_node", "num_rays:=10000000", "parameter num_rays: 10000000 is outside its range"),
    ("sim_node", "obstacle_count:=10000000", "parameter obstacle_count: 10000000 is outside its range"),
    ("sim_node", "control_period:=1.0e-12", "parameter control_period: 1e-12 is outside its range"),
    ("sim_node", "sweep_spacing:=1.0e-9", "parameter sweep_spacing: 1e-09 is outside its range"),
    ("sim_node", "num_ray:=8", "unknown parameter(s) num_ray"),
    ("sim_node", "seed:=abc", "parameter seed:"),
    ("monitor_node", "web_viewer_port:=70000", "parameter web_viewer_port: 70000 is outside its range"),
    ("monitor_node", "recording_pat:=x.rrd", "unknown parameter(s) recording_pat"),
    ("monitor_node", "recording_path:=/proc/fuzzy_q.rrd", "the recording cannot start: Failed to create file"),
    ("monitor_node", "recording_path:=/proc/version/fuzzy_q.rrd",
     "recording_path /proc/version/fuzzy_q.rrd: cannot create its directory"),
    ("monitor_node", "bind_address:=not.an.address",
     "bind address 'not.an.address' is neither an IPv4/IPv6 address nor a host name that resolves"),
    ("learner_node", "checkpoint_out:=/no/such/directory/checkpoint.npz",
     "parameter checkpoint_out: the directory of /no/such/directory/checkpoint.npz does not exist"),
    ("learner_node", "pairing_window:=0", "parameter pairing_window: 0 is outside its range"),
    ("learner_node", "num_rayz:=16", "unknown parameter(s) num_rayz"),
    ("learner_node", "reduction_ranks:=[0]", "parameter reduction_ranks: 1 ranks for the 11 modes of this design"),
    ("learner_node", "reduction_ranks:=[100,100,100,100,100,100,100,100,100,100,100]",
     "parameter reduction_ranks [100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100]: each rank must be in [1,"),
])
def test_a_bad_parameter_stops_the_node_with_exit_2_naming_it(node: str, override: str, named: str,
                                                               tmp_path: Path) -> None:
    argv = [*NodeSpec.of(node).command(), "-p", override]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=START_TIMEOUT_S, cwd=tmp_path)
    output = done.stdout + done.stderr
    assert done.returncode == 2, output[-2000:]
    assert f"{node}: error: {named}" in output, output[-2000:]
    assert "Traceback" not in output


def make_node(name: str, context: object, tmp_path: Path) -> object:
    if name == "sim_node":
        from sim_node.node import SimNode

        return SimNode(context=context)
    if name == "learner_node":
        from fuzzy_q_ros.nodes.learner_node import LearnerNode

        return LearnerNode(context=context, parameter_overrides=[Parameter("checkpoint_out", value="")])
    from fuzzy_q_ros.nodes.monitor_node import MonitorNode

    return MonitorNode(context=context, parameter_overrides=[
        Parameter("recording_path", value=str(tmp_path / "m.rrd"))])


def _declared_type(node: object, parameter: str, described: object) -> int:
    """The type of ``parameter``'s value, or for one declared without a value (the learner's recipe parameters,
    resolved by the node itself) the type its descriptor states: rclpy refuses to read it."""
    from rclpy.exceptions import ParameterUninitializedException

    try:
        return node.get_parameter(parameter).type_.value
    except ParameterUninitializedException:
        return described.type


@pytest.mark.parametrize("name", sorted(NODE_MODULES))
def test_every_parameter_has_a_read_only_descriptor_with_its_type_and_range(name: str, ros_context: object,
                                                                           tmp_path: Path) -> None:
    node = make_node(name, ros_context, tmp_path)
    try:
        names = sorted(set(node._parameters) - {"use_sim_time"})
        for parameter, described in zip(names, node.describe_parameters(names), strict=True):
            assert described.description, f"{name} {parameter} has no description"
            assert described.read_only, parameter
            assert described.type == _declared_type(node, parameter, described), parameter
            limits = RANGES.get(name, {}).get(parameter)
            if described.type == ParameterType.PARAMETER_INTEGER and limits is not None:
                [bounds] = described.integer_range
                assert (bounds.from_value, bounds.to_value) == (limits.low, limits.high)
            if described.type == ParameterType.PARAMETER_DOUBLE and limits is not None:
                [bounds] = described.floating_point_range
                assert (bounds.from_value, bounds.to_value) == (limits.low, limits.high)
        numeric = {parameter for parameter, described in zip(names, node.describe_parameters(names), strict=True)
                   if described.type in (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)}
        assert numeric == set(RANGES[name]), "every number has a range, every range names a declared number"
        [result] = node.set_parameters([Parameter(names[0], value=node.get_parameter(names[0]).value)])
        assert not result.successful and "read-only" in result.reason
    finally:
        node.destroy_node()


def test_the_node_commands_run_without_the_working_directory_on_sys_path(tmp_path: Path) -> None:
    (tmp_path / "numpy.py").write_text("raise SystemExit('the working directory was imported from')\n")
    done = subprocess.run([*NodeSpec.of("sim_node").command(), "-p", "num_ray:=8"], capture_output=True, text=True,
                          timeout=START_TIMEOUT_S, cwd=tmp_path)
    assert "the working directory was imported from" not in done.stdout + done.stderr
    assert done.returncode == 2 and "unknown parameter(s) num_ray" in done.stdout + done.stderr


@pytest.mark.parametrize(("override", "named"), [
    ("max_linear_speed:=1.0e308", "parameter max_linear_speed: 1e+308 is outside its range [0.001, 1000]"),
    ("max_angular_speed:=1.0e300", "parameter max_angular_speed: 1e+300 is outside its range [0.001, 1000]"),
    ("input_timeout:=1.0e30", "parameter input_timeout: 1e+30 is outside its range"),
])
def test_a_policy_parameter_beyond_its_physical_bound_stops_the_policy_node(override: str, named: str,
                                                                           tmp_path: Path) -> None:
    argv = [sys.executable, "-m", "fuzzy_q_ros.nodes.policy_node", "--ros-args", "-p", "policy:=straight",
            "-p", override]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=START_TIMEOUT_S, cwd=tmp_path)
    output = done.stdout + done.stderr
    assert done.returncode == 2, output[-2000:]
    assert f"policy_node: error: {named}" in output, output[-2000:]
    assert "Traceback" not in output

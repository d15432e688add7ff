"""Parameters of the three nodes: each declared with a read-only descriptor (description, type, range for numbers),
and every bad value or unknown name stops the node process at start-up with exit status 2 and a message naming the
parameter: no traceback, no hang."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from fuzzy_q_ros.benchmarks._hostile import BAD_PARAMETERS, BadParameter
from fuzzy_q_ros.orchestration.launcher import NODE_MODULES, NodeSpec
from msg_tools.parameters import RANGES

START_TIMEOUT_S = 60


@pytest.mark.parametrize("bad", BAD_PARAMETERS, ids=lambda bad: f"{bad.node}-{bad.override}")
def test_a_bad_parameter_stops_the_node_with_exit_2_naming_it(bad: BadParameter, tmp_path: Path) -> None:
    """Every node's bad-value table (the one ``fuzzy_q bench reliability`` runs): NaN, infinities, 1e308, negative
    counts, absurd sizes, wrong types, unknown names, paths that cannot be written (policy_node's 1.0e308 speed was
    once accepted while it refused .inf)."""
    done = subprocess.run(bad.command(), capture_output=True, text=True, timeout=START_TIMEOUT_S, cwd=tmp_path)
    output = done.stdout + done.stderr
    assert done.returncode == 2, output[-2000:]
    assert f"{bad.node}: error: {bad.named}" in output, output[-2000:]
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

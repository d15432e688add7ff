"""The launcher without ROS: parameter formatting, node commands, CPU placement, the Fast DDS profile variables,
and the escalation of :meth:`Graph.stop` (SIGINT, then SIGTERM, then SIGKILL) on plain child processes."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.orchestration.launcher import (
    Graph,
    NodeExitedError,
    NodeSpec,
    claim_pair_cpu,
    config_dir,
    describe_exit,
    format_parameter,
    lockstep_placement,
    middleware_env,
)

CHILD = """
import os, signal, sys, time
signal.signal(signal.SIGINT, lambda *_: os._exit(0))
for name in ("SIGINT", "SIGTERM"):
    if any(name in argument for argument in sys.argv[1:]):
        signal.signal(getattr(signal, name), signal.SIG_IGN)
print("ready", flush=True)
while True:
    time.sleep(0.05)
"""
"""A child process that ignores the signals named in its ``-p ignore:=...`` override, prints ``ready`` once they are
set, and exits 0 at once on SIGINT when it does not ignore it (no interpreter shutdown to wait for on a loaded
machine)."""


@pytest.mark.parametrize("value", [True, False, 0, -7, 0.1, 1e-05, 3.0, "random", "/tmp/a b.rrd", "", "1.5", "true",
                                   "it's", "a: b", [0.0, 0.2, 0.8], [-3.141592653589793, 1e-05], [3, 3, 2]])
def test_parameter_overrides_parse_back_to_the_same_value(value: object) -> None:
    parsed = yaml.safe_load(format_parameter(value))
    assert parsed == value
    assert type(parsed) is type(value)


def test_bad_overrides_and_names_are_refused() -> None:
    with pytest.raises(FuzzyQError, match="finite"):
        format_parameter(float("nan"))
    with pytest.raises(FuzzyQError, match="bool, int, float or str"):
        format_parameter({1: 2})
    for array in ([], [1, 2.0], [[1.0]]):
        with pytest.raises(FuzzyQError, match="non-empty list of one scalar type"):
            format_parameter(array)
    with pytest.raises(FuzzyQError, match="unknown node"):
        NodeSpec.of("planner_node")
    with pytest.raises(FuzzyQError, match="unique"):
        Graph([NodeSpec.of("sim_node"), NodeSpec.of("sim_node")], Path("."), {})


def test_command_uses_this_interpreter_and_the_config_file() -> None:
    spec = NodeSpec.of("sim_node", seed=3, layout="empty")
    assert spec.command() == [
        sys.executable, "-P", "-m", "sim_node.node", "--ros-args", "--params-file", str(config_dir() / "sim_node.yaml"),
        "-p", "seed:=3", "-p", "layout:=empty",
    ]
    assert describe_exit(-signal.SIGKILL) == "killed by SIGKILL"


@pytest.mark.parametrize("variable", ["FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"])
def test_a_users_own_fastdds_profile_wins(variable: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        monkeypatch.delenv(name, raising=False)
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" in Graph([], tmp_path, {}).env
    monkeypatch.setenv(variable, "/etc/mine.xml")
    assert middleware_env() == {}
    env = Graph([], tmp_path, {}).env
    assert env[variable] == "/etc/mine.xml"
    assert {name for name in env if name.endswith("_DEFAULT_PROFILES_FILE")} == {variable}


def test_lockstep_placement_puts_sim_and_learner_on_one_cpu_and_the_rest_elsewhere() -> None:
    names = ["sim_node", "learner_node", "monitor_node"]
    assert lockstep_placement(names, {0, 1}) == {"sim_node": {1}, "learner_node": {1}, "monitor_node": {0}}
    assert lockstep_placement(names, {2, 5, 7})["monitor_node"] == {2, 5}
    assert lockstep_placement(names, {3}) == {}, "one CPU: nothing to place"
    here = lockstep_placement(names)
    assert not here or here["sim_node"] | here["monitor_node"] == os.sched_getaffinity(0)


def test_stop_escalates_to_sigkill_for_a_child_that_ignores_sigint_and_sigterm(tmp_path: Path) -> None:
    (tmp_path / "signal_child.py").write_text(CHILD)
    ignoring = {"polite": "none", "deaf_to_sigint": "SIGINT", "stubborn": "SIGINT SIGTERM"}
    specs = [NodeSpec(name, "signal_child", overrides={"ignore": signals}) for name, signals in ignoring.items()]
    graph = Graph(specs, tmp_path, {"PYTHONPATH": str(tmp_path)})
    graph.start()
    try:
        deadline = time.monotonic() + 30.0
        while not all((tmp_path / f"{name}.log").read_text() == "ready\n" for name in ignoring):
            assert time.monotonic() < deadline, "the children did not set their signal handlers within 30 s"
            graph.check()
            time.sleep(0.05)
        began = time.monotonic()
        codes = graph.stop(timeout=4.0, kill_timeout=1.0)
        took = time.monotonic() - began
    finally:
        graph.stop()
    assert codes == {"polite": 0, "deaf_to_sigint": -signal.SIGTERM, "stubborn": -signal.SIGKILL}
    assert 5.0 <= took < 30.0, "SIGTERM after the SIGINT wait, SIGKILL after the SIGTERM wait"
    assert all(child.process.poll() is not None for child in graph.children)
    assert graph.stop() == codes, "stop is idempotent"
    stubborn = next(child for child in graph.children if child.spec.name == "stubborn")
    report = graph.exit_report(stubborn, codes["stubborn"], "did not stop cleanly")
    assert report.startswith("stubborn did not stop cleanly (killed by SIGKILL); last lines of ")
    assert report.endswith("\nready")
    with pytest.raises(NodeExitedError, match=r"^deaf_to_sigint did not stop cleanly \(killed by SIGTERM\)"):
        graph.stop_checked()



def test_a_second_graph_claims_another_cpu_for_its_pair_and_a_third_the_least_loaded(tmp_path: Path) -> None:
    """Two trainings on a 2-core machine: the first pair takes CPU 1, the second CPU 0 (both claimed while they run);
    a third finds both claimed and shares the less loaded one; a released claim is free again."""
    with claim_pair_cpu({0, 1}, lock_dir=tmp_path) as first, claim_pair_cpu({0, 1}, lock_dir=tmp_path) as second:
        assert (first.cpu, first.held, second.cpu, second.held) == (1, True, 0, True)
        third = claim_pair_cpu({0, 1}, load_interval=0.05, lock_dir=tmp_path)
        assert third.cpu in (0, 1) and not third.held
        assert lockstep_placement(["sim_node", "learner_node", "monitor_node"], {0, 1}, second.cpu) == {
            "sim_node": {0}, "learner_node": {0}, "monitor_node": {1}}
    with claim_pair_cpu({0, 1}, lock_dir=tmp_path) as again:
        assert again.cpu == 1 and again.held
    assert claim_pair_cpu({3}).cpu is None, "one CPU: nothing to claim"
    with pytest.raises(FuzzyQError, match="pair CPU 4 is not one of"):
        lockstep_placement(["sim_node"], {0, 1}, 4)


def test_the_discovery_wait_is_its_default_or_a_bounded_number_of_seconds() -> None:
    from fuzzy_q_ros.orchestration.private_node import DISCOVERY_WAIT_S, DISCOVERY_WAIT_VARIABLE, discovery_wait

    assert discovery_wait({}) == DISCOVERY_WAIT_S
    assert discovery_wait({DISCOVERY_WAIT_VARIABLE: "0"}) == 0.0
    for bad in ("-1", "61", "nan", "inf", "soon"):
        with pytest.raises(FuzzyQError, match=f"{DISCOVERY_WAIT_VARIABLE} must be a number of seconds in"):
            discovery_wait({DISCOVERY_WAIT_VARIABLE: bad})

"""launch/fuzzy_q.launch.py: names the package's real executables and config files (from its source), and, run on
stand-ins of the `launch` / `launch_ros` classes (not on PyPI), builds the three nodes with their installed YAML files,
overrides that are real parameters of each node bound to declared arguments whose defaults are the YAML's values, and
the Fast DDS profile unless the environment names one."""

from __future__ import annotations

import ast
import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
LAUNCH_FILE = ROOT / "launch" / "fuzzy_q.launch.py"
NODES = {"sim_node", "learner_node", "monitor_node"}


def _console_scripts() -> set[str]:
    return set(re.findall(r'"(\w+) = [\w.]+:main"', (ROOT / "setup.py").read_text()))


def test_launch_file_imports_only_launch_and_names_real_nodes_and_configs() -> None:
    tree = ast.parse(LAUNCH_FILE.read_text())
    imported = {node.module.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    imported |= {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                 for alias in node.names}
    assert imported <= {"launch", "launch_ros", "os"}, imported
    overrides = next(node for node in ast.walk(tree) if isinstance(node, ast.Assign)
                     and getattr(node.targets[0], "id", "") == "overrides")
    nodes = {key.value for key in overrides.value.keys}
    assert nodes == NODES
    for name in nodes:
        assert (ROOT / "config" / f"{name}.yaml").is_file(), f"config/{name}.yaml is missing"
    assert _console_scripts() >= NODES
    profiles = re.findall(r'"(\w+\.xml)"', LAUNCH_FILE.read_text())
    assert profiles == ["fastdds_profile.xml"] and (ROOT / "config" / profiles[0]).is_file()


class Recorded:
    """A stand-in for one class of ROS 2 `launch` / `launch_ros`: it keeps the arguments it was built with."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


def _evaluate(monkeypatch: pytest.MonkeyPatch) -> list[Recorded]:
    """The entities of ``generate_launch_description()``, the launch file run on stand-ins of the `launch` and
    `launch_ros` classes it uses: those packages are not on PyPI, so no environment of ``make test`` holds them."""
    names = {"launch": ["LaunchDescription"], "launch.actions": ["DeclareLaunchArgument", "SetEnvironmentVariable"],
             "launch.substitutions": ["LaunchConfiguration", "PathJoinSubstitution"],
             "launch_ros": [], "launch_ros.actions": ["Node"], "launch_ros.substitutions": ["FindPackageShare"]}
    for module_name, classes in names.items():
        module = types.ModuleType(module_name)
        for name in classes:
            setattr(module, name, type(name, (Recorded,), {}))
        monkeypatch.setitem(sys.modules, module_name, module)
    spec = importlib.util.spec_from_file_location("fuzzy_q_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    (entities,) = module.generate_launch_description().args
    return entities


def _kind(entities: list[Recorded], name: str) -> list[Recorded]:
    return [entity for entity in entities if type(entity).__name__ == name]


def _share_path(substitution: Recorded) -> list[str]:
    """``[package, *parts]`` of a PathJoinSubstitution of FindPackageShare(package) and parts."""
    share, *parts = substitution.args[0]
    assert type(share).__name__ == "FindPackageShare"
    return [*share.args, *parts]


def test_launch_description_holds_the_three_nodes_with_their_configs_and_arguments(
        monkeypatch: pytest.MonkeyPatch) -> None:
    for variable in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        monkeypatch.delenv(variable, raising=False)
    entities = _evaluate(monkeypatch)
    declared = {argument.args[0]: argument.kwargs["default_value"] for argument in _kind(entities,
                                                                                       "DeclareLaunchArgument")}
    assert declared == {"seed": "0", "layout": "random", "obstacle_count": "6", "recording_path": "fuzzy_q.rrd",
                        "serve_web_viewer": "false"}
    nodes = _kind(entities, "Node")
    assert sorted(node.kwargs["executable"] for node in nodes) == sorted(NODES)
    for node in nodes:
        name = node.kwargs["executable"]
        assert node.kwargs["package"] == "fuzzy_q_ros" and node.kwargs["name"] == name
        config, overrides = node.kwargs["parameters"]
        assert _share_path(config) == ["fuzzy_q_ros", "config", f"{name}.yaml"]
        parameters = yaml.safe_load((ROOT / "config" / f"{name}.yaml").read_text())[name]["ros__parameters"]
        for parameter, value in overrides.items():
            assert parameter in parameters, f"{name} has no parameter {parameter}"
            (argument,) = value.args
            assert type(value).__name__ == "LaunchConfiguration" and argument in declared
            assert declared[argument] == str(parameters[parameter]).lower(), "the default is the YAML's value"
    profile, discovery = _kind(entities, "SetEnvironmentVariable")
    assert profile.args[0] == "FASTRTPS_DEFAULT_PROFILES_FILE"
    assert _share_path(profile.args[1]) == ["fuzzy_q_ros", "config", "fastdds_profile.xml"]
    assert discovery.args == ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SYSTEM_DEFAULT")
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", "/etc/own_profile.xml")
    assert not _kind(_evaluate(monkeypatch), "SetEnvironmentVariable"), "a profile the environment names is kept"

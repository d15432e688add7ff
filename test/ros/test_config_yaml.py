"""config/<node>.yaml holds exactly the parameters each node declares with a default, with the declared defaults
and types, so a default has one source (the declarations) and the files cannot drift from it. The learner's recipe
parameters are declared without a value and absent from its YAML: started from the YAML, a reduced form learns with
its recipe."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig
from fuzzy_q_ros.navigation.lifecycle import RECIPE_PARAMETERS

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"
RCLPY_OWN = {"use_sim_time", "start_type_description_service"}
"""Parameters every rclpy node declares itself."""
NODES = ["sim_node", "learner_node", "monitor_node", "policy_node", "episode_runner"]
STARTS_WITH = {"policy_node": {"policy": "straight"}}
"""Overrides a node needs to start without a checkpoint; for these the declared default is the table's."""


def _node_class(name: str) -> type:
    if name == "sim_node":
        from sim_node.node import SimNode

        return SimNode
    if name == "learner_node":
        from fuzzy_q_ros.nodes.learner_node import LearnerNode

        return LearnerNode
    if name == "policy_node":
        from fuzzy_q_ros.nodes.policy_node import PolicyNode

        return PolicyNode
    if name == "episode_runner":
        from fuzzy_q_ros.nodes.episode_runner import EpisodeRunner

        return EpisodeRunner
    from fuzzy_q_ros.nodes.monitor_node import MonitorNode

    return MonitorNode


def _declared(name: str, ros_context: object) -> dict[str, object]:
    """The parameters node ``name`` declares, with their default values (run it with no overrides)."""
    from rclpy.parameter import Parameter

    overrides = STARTS_WITH.get(name, {})
    node = _node_class(name)(context=ros_context,
                             parameter_overrides=[Parameter(key, value=value) for key, value in overrides.items()])
    try:
        declared = {key: _plain(parameter.value) for key, parameter in node._parameters.items()
                    if key not in RCLPY_OWN}
    finally:
        node.destroy_node()
    if overrides:
        from fuzzy_q_ros.navigation.driving import policy_node_parameters

        declared.update({key: policy_node_parameters()[key] for key in overrides})
    return declared


def _plain(value: object) -> object:
    """A parameter value as YAML reads it (rclpy gives arrays as lists or array.array; None: declared unset)."""
    return list(value) if not isinstance(value, (bool, int, float, str, type(None))) else value


@pytest.mark.parametrize("name", NODES)
def test_yaml_holds_exactly_the_declared_defaults(name: str, ros_context: object, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    declared = _declared(name, ros_context)
    in_yaml = yaml.safe_load((CONFIG / f"{name}.yaml").read_text())[name]["ros__parameters"]
    unset = {key for key, value in declared.items() if value is None}
    assert sorted(in_yaml) == sorted(set(declared) - unset), \
        "the YAML names other parameters than those the node declares with a default"
    for key, value in declared.items():
        if key in unset:
            continue
        assert in_yaml[key] == value, f"{name}.{key}: YAML {in_yaml[key]!r}, declared default {value!r}"
        assert type(in_yaml[key]) is type(value), f"{name}.{key}: YAML type {type(in_yaml[key]).__name__}, " \
                                                  f"declared {type(value).__name__}"


def test_learner_declarations_come_from_the_navigation_defaults(ros_context: object, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    from fuzzy_q_ros.navigation.lifecycle import learner_node_parameters

    monkeypatch.chdir(tmp_path)
    declared = _declared("learner_node", ros_context)
    assert sorted(key for key, value in declared.items() if value is None) == sorted(RECIPE_PARAMETERS)
    assert {key: value for key, value in declared.items() if value is not None} == {
        key: value for key, value in learner_node_parameters().items() if key not in RECIPE_PARAMETERS}


@pytest.mark.parametrize(("rule_base", "design"), [("reduced_adaptive", "default"), ("reduced", "default"),
                                                   ("full", "default"), ("reduced_adaptive", "dense")])
def test_learner_from_its_yaml_learns_with_the_recipe_of_its_form(rule_base: str, design: str, ros_context: object,
                                                                  tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """As ``ros2 run fuzzy_q_ros learner_node --ros-args --params-file config/learner_node.yaml -p rule_base:=…``:
    the learner's step size, schedule and ranks are its form's recipe, not the full form's."""
    from fuzzy_q_ros.navigation.designs import RECIPES, design_named
    from fuzzy_q_ros.nodes.learner_node import LearnerNode
    from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
    from fuzzy_q_ros.reduction.reduced_rule_base import ReducedRuleBase

    monkeypatch.chdir(tmp_path)
    named = design_named(design)
    overrides = [f"rule_base:={rule_base}"]
    if design != "default":
        overrides += [f"{field}:={list(getattr(named, field))}" for field in
                      ("clearance_centres", "distance_centres", "memory_centres")] + [f"actions:={named.actions}"]
    arguments = ["--ros-args", "--params-file", str(CONFIG / "learner_node.yaml")]
    for override in overrides:
        arguments += ["-p", override]
    node = LearnerNode(context=ros_context, cli_args=arguments)
    try:
        config, vf = node.lifecycle.learner.config, node.lifecycle.learner.value_function
    finally:
        node.destroy_node()
    recipe = RECIPES[design]
    expected = FQLConfig() if rule_base == "full" else recipe
    assert (config.step_size, config.step_size_schedule, config.step_size_exponent, config.step_size_horizon) == (
        expected.step_size, expected.step_size_schedule, expected.step_size_exponent, expected.step_size_horizon)
    if rule_base == "full":
        assert (config.step_size, config.step_size_exponent) != (recipe.step_size, recipe.step_size_exponent)
        return
    assert isinstance(vf, (ReducedValueFunction, ReducedRuleBase))
    assert tuple(vf.ranks) == recipe.ranks
    if isinstance(vf, ReducedValueFunction):
        assert vf.growth_threshold is None, "the recipe keeps the ranks fixed"


@pytest.mark.parametrize("name", NODES)
def test_docs_list_every_declared_parameter(name: str, ros_context: object, tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/nodes.md has a table row per parameter (name in backticks, first column) in the node's section."""
    monkeypatch.chdir(tmp_path)
    text = (ROOT / "docs" / "nodes.md").read_text()
    section = re.search(rf"^## {name}\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert section is not None, f"docs/nodes.md has no section '## {name}'"
    documented = set(re.findall(r"^\| `(\w+)` \|", section.group(1), re.M))
    declared = set(_declared(name, ros_context))
    assert sorted(declared - documented) == [], "declared parameters docs/nodes.md does not list"
    assert sorted(documented - declared) == [], "documented parameters the node lacks"

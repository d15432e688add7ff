"""`fuzzy_q train`'s options for the state design and the rule base: the learner node's parameters they set, and the
refusals before any node starts (exit 2, a message, no traceback)."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

from fuzzy_q_ros.cli.commands.train import DESIGN_PARAMETERS, check_form, node_parameters
from fuzzy_q_ros.cli.main import build_parser
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import ADAPTIVE_MAX_PARAMETERS
from fuzzy_q_ros.navigation.designs import RECIPES, design_named
from fuzzy_q_ros.navigation.lifecycle import RECIPE_PARAMETERS, learner_node_parameters, learner_options


def learner(*args: str) -> dict:
    """The learner node's overrides of `fuzzy_q train ARGS --episodes 3`."""
    parsed = build_parser().parse_args(["train", *args, "--episodes", "3"])
    return node_parameters(parsed, Path("/tmp/run"), None)["learner_node"]


def test_a_named_design_sets_the_learner_nodes_design_parameters() -> None:
    dense = learner("--design", "dense", "--rule-base", "reduced_adaptive", "--growth-threshold", "0.01")
    expected = design_named("dense")
    assert {name: dense[name] for name in DESIGN_PARAMETERS} == {
        "sectors": 8, "clearance_centres": list(expected.clearance_centres),
        "distance_centres": list(expected.distance_centres), "memory": True,
        "memory_centres": list(expected.memory_centres), "progress": False,
        "progress_centres": list(expected.progress_centres), "side": False,
        "side_centres": list(expected.side_centres), "actions": 32}
    assert set(dense) <= set(learner_node_parameters()), "only declared parameters"
    memory = learner("--design", "memory", "--rule-base", "reduced_adaptive")
    assert (memory["progress"], memory["side"], memory["actions"]) == (True, True, 16)
    assert learner_options(memory).settings.reduction_ranks == RECIPES["memory"].ranks
    assert dense["rule_base"] == "reduced_adaptive" and "reduce_after_steps" not in dense, "from scratch (0)"
    assert not set(RECIPE_PARAMETERS) - {"growth_threshold"} & set(dense), \
        "the recipe is the learner's own (its lifecycle), not the CLI's"
    assert dense["growth_threshold"] == 0.01 and "max_parameters" not in dense
    options = learner_options(dense)
    assert options.fql.step_size == RECIPES["dense"].step_size
    assert options.settings.reduction_ranks == RECIPES["dense"].ranks
    assert options.settings.max_parameters == ADAPTIVE_MAX_PARAMETERS
    default = learner()
    assert not set(DESIGN_PARAMETERS) & set(default), "without --design the node keeps its own design"
    assert not set(RECIPE_PARAMETERS) & set(default) and "max_parameters" not in default
    reduced = learner("--rule-base", "reduced")
    assert learner_options(reduced).fql.step_size_exponent == RECIPES["default"].step_size_exponent
    assert learner_options(default).fql.step_size_exponent == FQLConfig().step_size_exponent


@pytest.mark.parametrize(("args", "message"), [
    (("--design", "dense"), "would hold 1.16e10 consequents (93 GB as float64)"),
    (("--design", "dense", "--rule-base", "reduced"), "would hold 1.16e10 consequents"),
    (("--design", "sparse"), "invalid choice: 'sparse'"),
    (("--rule-base", "reduced_adaptive", "--growth-threshold", "0"), "--growth-threshold must be > 0"),
    (("--rule-base", "reduced_adaptive", "--max-parameters", "0"), "must be >= 1"),
])
def test_a_form_the_design_cannot_learn_in_is_refused_before_any_node_starts(
        tmp_path: Path, args: tuple, message: str, fuzzy_q: Callable[..., subprocess.CompletedProcess[str]]) -> None:
    result = fuzzy_q("train", "--out", tmp_path / "run", *args)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "run").exists()


@pytest.mark.parametrize("status", ["interrupted", "terminated", "failed"])
def test_a_run_that_ends_before_its_counters_settle_judges_no_transitions(status: str) -> None:
    """An interrupted or terminated run reported ``transitions_match: false`` from the sim's and the learner's last
    reports, of different instants with steps in flight: unsettled counters leave it null with the reason; settled
    ones (the learner's budget and two sim reports since) judge it."""
    from fuzzy_q_ros.cli.commands.train import summarise
    from fuzzy_q_ros.orchestration.graph_run import RunRecord

    args = build_parser().parse_args(["train", "--steps", "100"])
    record = RunRecord(status=status)
    record.on_counters("sim_node", {"steps": 60})
    record.on_counters("learner_node", {"transitions": 58, "global_step": 58})
    summary = summarise(args, {}, record, 1.0, 100)
    assert summary["transitions_match"] is None
    assert f"the run ended {status} before the counters settled" in summary["transitions_match_unknown"]
    settled = RunRecord(status="complete")
    settled.on_counters("learner_node", {"transitions": 100, "global_step": 100, "budget_reached": 1})
    for _ in range(2):
        settled.on_counters("sim_node", {"steps": 100})
    summary = summarise(args, {}, settled, 1.0, 100)
    assert summary["transitions_match"] is True and summary["transitions_match_unknown"] is None


def test_replay_options_reach_the_learner_and_a_resume_keeps_its_own() -> None:
    assert {key: value for key, value in learner("--replay-ratio", "4", "--replay-capacity", "5000").items()
            if key.startswith("replay")} == {"replay_ratio": 4, "replay_capacity": 5000}
    assert not {key for key in learner() if key.startswith("replay")}, "the node's defaults (no replay) otherwise"
    assert learner_options(learner("--replay-ratio", "4")).fql.replay_ratio == 4
    parsed = build_parser().parse_args(["train", "--resume", "x.npz", "--replay-ratio", "2", "--episodes", "3"])
    with pytest.raises(FuzzyQError, match="--replay-ratio: a resumed run keeps its checkpoint's hyper-parameters"):
        check_form(parsed)

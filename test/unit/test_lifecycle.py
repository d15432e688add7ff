"""RuleBaseLifecycle, without ROS: the forms of the rule base, the switch to rank-adaptive learning, the refine step,
the reduction reports, the checkpoints and the budget, driven by real episodes of the world."""

from __future__ import annotations

import dataclasses
import itertools
import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from fuzzy_q_ros.core.checkpoint import load_learner, read_task, save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation import lifecycle as lifecycle_module
from fuzzy_q_ros.navigation.defaults import DEFAULT_RANKS, DEFAULT_STEPS, learner_config
from fuzzy_q_ros.navigation.designs import design_named, full_consequents
from fuzzy_q_ros.navigation.lifecycle import LearnerSettings, RuleBaseLifecycle, learner_node_parameters
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.navigation.training import run_episode
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
from fuzzy_q_ros.reduction.hosvd import truncation_bound
from sim_node.world import World, WorldConfig

DESIGN = StateDesign(sectors=2, clearance_centres=(0.0, 0.4, 1.5), distance_centres=(0.0, 1.0, 3.0), memory=False,
                     actions=4)
"""A small design: modes of 3, 3, 3 sets and 4 actions (108 consequents)."""
RANKS = (2, 2, 2, 3)
CONSTANT = FQLConfig(step_size=0.3, step_size_schedule="constant", epsilon_start=0.3, epsilon_end=0.3, seed=4)


def episodes(lifecycle: RuleBaseLifecycle, count: int, seed: int = 0) -> list:
    """Play ``count`` episodes of the empty world with the lifecycle's agent, ending each through the lifecycle."""
    ends = []
    with World(WorldConfig(layout="empty", seed=seed)) as world:
        for _ in range(count):
            ends.append(lifecycle.end_episode(run_episode(world, lifecycle.agent).outcome))
    return ends


def settings(**values: object) -> LearnerSettings:
    return LearnerSettings(**{"reduction_ranks": RANKS, "checkpoint_out": "", **values})


@pytest.mark.parametrize(("values", "message"), [
    ({"mode": "act"}, "mode must be one of"),
    ({"rule_base": "tiny"}, "rule_base must be one of"),
    ({"max_steps": -1}, "max_steps must be >= 0"),
    ({"episode_subscribers": -2}, "episode_subscribers must be >= 0"),
    ({"pairing_window": 0}, "pairing_window must be >= 1"),
    ({"max_seconds": math.inf}, "max_seconds must be a finite number"),
    ({"mode": "eval"}, "checkpoint_in must name a checkpoint in eval mode"),
])
def test_settings_refuse_bad_values_naming_them(values: dict, message: str) -> None:
    with pytest.raises(FuzzyQError, match=message):
        LearnerSettings(**values)


def test_node_parameters_are_the_settings_design_and_default_hyper_parameters() -> None:
    parameters = learner_node_parameters()
    groups = (LearnerSettings(), StateDesign(), learner_config(DEFAULT_STEPS))
    names = [field.name for group in groups for field in dataclasses.fields(group)]
    assert sorted(parameters) == sorted(names) and len(names) == len(set(names)), "one parameter per field"
    assert parameters["reduction_ranks"] == list(LearnerSettings().reduction_ranks)
    assert parameters["epsilon_decay_steps"] == DEFAULT_STEPS // 2
    assert all(not isinstance(value, tuple) for value in parameters.values())


def test_full_rule_base_reports_reductions_and_checkpoints_on_schedule(tmp_path: Path) -> None:
    out = tmp_path / "ckpt.npz"
    lifecycle = RuleBaseLifecycle(settings(reduce_every_episodes=3, checkpoint_every_episodes=2,
                                           checkpoint_out=str(out)), DESIGN, CONSTANT)
    ends = episodes(lifecycle, 6)
    assert [end.report_reduction for end in ends] == [False, False, True, False, False, True]
    assert [end.save_checkpoint for end in ends] == [False, True, False, True, False, True]
    assert not any(end.switched or end.refined for end in ends)
    reduction = lifecycle.reduction()
    assert reduction.ranks == RANKS and reduction.stored_full == 108
    assert reduction.error_bound == pytest.approx(truncation_bound(reduction.singular_values, RANKS))
    assert reduction.stored_reduced < reduction.stored_full
    assert lifecycle.save_checkpoint() and lifecycle.counters["checkpoints"] == 1
    saved = load_learner(out).value_function
    assert isinstance(saved, RuleBase) and np.array_equal(saved.q, lifecycle.learner.value_function.q)
    assert lifecycle.stats.totals.total() == 6 and lifecycle.episodes_done == 6


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A checkpoint of the full rule base after 10 episodes (a zero rule base has no subspace to reduce to)."""
    lifecycle = RuleBaseLifecycle(settings(), DESIGN, CONSTANT)
    episodes(lifecycle, 10, seed=7)
    return save_learner(tmp_path_factory.mktemp("lifecycle") / "trained.npz", lifecycle.learner)


def test_reduced_rule_base_learns_in_the_reduced_form(trained: Path) -> None:
    lifecycle = RuleBaseLifecycle(settings(rule_base="reduced", checkpoint_in=str(trained)), DESIGN, CONSTANT)
    vf = lifecycle.learner.value_function
    assert isinstance(vf, ReducedValueFunction) and vf.ranks == RANKS
    before = vf.to_tensor().copy()
    episodes(lifecycle, 3)
    assert lifecycle.learner.value_function is vf and vf.ranks == RANKS, "fixed ranks: no switch, no growth"
    assert not np.allclose(vf.to_tensor(), before), "it learned"


def test_rank_adaptive_switches_once_at_the_first_episode_end_after_the_initial_steps() -> None:
    lifecycle = RuleBaseLifecycle(settings(rule_base="reduced_adaptive", reduce_after_steps=60), DESIGN, CONSTANT)
    assert isinstance(lifecycle.learner.value_function, RuleBase)
    full_learner = lifecycle.learner
    ends = episodes(lifecycle, 8)
    switched = [i for i, end in enumerate(ends) if end.switched]
    assert len(switched) == 1
    learner = lifecycle.learner
    assert isinstance(learner.value_function, ReducedValueFunction) and learner is lifecycle.agent.learner
    assert learner.rng is full_learner.rng and learner.config == full_learner.config
    assert learner.global_step >= 60
    assert lifecycle.form_changed() and not lifecycle.form_changed(), "a rank change is reported once"
    assert lifecycle.counters["rank changes"] == 1
    counts = learner.value_function.visit_counts
    assert counts.total == learner.global_step, "the full learner's visits carried over as marginals, then counted"
    np.testing.assert_allclose(sum(counts.counts[-1]), learner.global_step)


def test_refine_step_adds_a_set_where_the_residual_is_largest_and_keeps_q(trained: Path) -> None:
    lifecycle = RuleBaseLifecycle(settings(rule_base="reduced_adaptive", refine_every_episodes=2,
                                           growth_threshold=1e9, checkpoint_in=str(trained)), DESIGN, CONSTANT)
    vf = lifecycle.learner.value_function
    assert isinstance(vf, ReducedValueFunction), "reduce_after_steps 0: reduced from the start"
    sets = [partition.size for partition in vf.partitions]
    states = np.random.default_rng(1).uniform([0, 0, 0], [1.5, 1.5, 3.0], (20, 3))
    with World(WorldConfig(layout="empty", seed=1)) as world:
        ends = [lifecycle.end_episode(run_episode(world, lifecycle.agent).outcome)]
        outcome = run_episode(world, lifecycle.agent).outcome
        q_before = np.array([vf.q_values(vf.firing(state)) for state in states])
        ends.append(lifecycle.end_episode(outcome))
    refined = ends[-1].refined
    assert ends[0].refined is None and refined is not None
    if refined.skipped:
        pytest.fail(f"the residual of two episodes should say where to refine: {refined.skipped}")
    assert refined.sets == sets[refined.mode] + 1 == vf.partitions[refined.mode].size
    q_after = np.array([vf.q_values(vf.firing(state)) for state in states])
    np.testing.assert_allclose(q_after, q_before, atol=1e-9, err_msg="Method 2 embeds the new set without change")
    assert lifecycle.counters["refinements"] == 1


def test_at_fixed_ranks_the_refine_step_inserts_a_set_where_the_greedy_action_changes_within_the_budget(
        trained: Path) -> None:
    """Episodes among obstacles, so that the visits reach the sets near them, where the greedy action changes."""
    lifecycle = RuleBaseLifecycle(settings(rule_base="reduced_adaptive", refine_every_episodes=3,
                                           checkpoint_in=str(trained)), DESIGN, CONSTANT)
    vf = lifecycle.learner.value_function
    assert isinstance(vf, ReducedValueFunction) and not vf.track_residuals, "fixed ranks: no residuals"
    sets, ranks = [partition.size for partition in vf.partitions], vf.ranks
    states = np.random.default_rng(2).uniform([0, 0, 0], [1.5, 1.5, 3.0], (20, 3))
    with World(WorldConfig(layout="cluttered", seed=2)) as world:
        assert [lifecycle.end_episode(run_episode(world, lifecycle.agent).outcome).refined for _ in range(2)] == [
            None, None]
        outcome = run_episode(world, lifecycle.agent).outcome
        q_before = np.array([vf.q_values(vf.firing(state)) for state in states])
        stored = vf.stored_parameters
        refined = lifecycle.end_episode(outcome).refined
    if refined.skipped:
        pytest.fail(f"the trained rule base's greedy actions should disagree somewhere: {refined.skipped}")
    assert refined.sets == sets[refined.mode] + 1 == vf.partitions[refined.mode].size
    assert vf.ranks[refined.mode] == ranks[refined.mode] + 1, "the new set has a direction of its own"
    q_after = np.array([vf.q_values(vf.firing(state)) for state in states])
    np.testing.assert_allclose(q_after, q_before, atol=1e-9, err_msg="the insertion changes Q nowhere")
    full = RuleBaseLifecycle(settings(rule_base="reduced_adaptive", refine_every_episodes=1,
                                      checkpoint_in=str(trained), max_parameters=stored + 1), DESIGN, CONSTANT)
    with World(WorldConfig(layout="cluttered", seed=2)) as world:
        skipped = full.end_episode(run_episode(world, full.agent).outcome).refined.skipped
    assert "fits the budget" in skipped and not full.counters["refinements"]
    assert full.counters["refinements skipped (no evidence or no room)"] == 1


def test_budget_counts_episodes_transitions_and_wall_time(monkeypatch: pytest.MonkeyPatch) -> None:
    lifecycle = RuleBaseLifecycle(settings(max_episodes=2), DESIGN, CONSTANT)
    episodes(lifecycle, 1)
    assert not lifecycle.budget_spent(0)
    episodes(lifecycle, 1)
    assert lifecycle.budget_spent(0)
    by_steps = RuleBaseLifecycle(settings(max_steps=100), DESIGN, CONSTANT)
    assert not by_steps.budget_spent(99) and by_steps.budget_spent(100)
    clock = [1000.0]
    monkeypatch.setattr(lifecycle_module.time, "monotonic", lambda: clock[0])
    by_time = RuleBaseLifecycle(settings(max_seconds=5.0), DESIGN, CONSTANT)
    assert not by_time.budget_spent(0), "the clock starts with the first command"
    by_time.start_clock()
    clock[0] += 4.9
    assert not by_time.budget_spent(0)
    clock[0] += 0.1
    assert by_time.budget_spent(0)


def test_eval_mode_acts_on_its_checkpoint_and_writes_nothing(tmp_path: Path) -> None:
    learner = FuzzyQLearner(DESIGN.rule_base(), CONSTANT)
    learner.value_function.q[...] = np.random.default_rng(2).normal(size=learner.value_function.q.shape)
    checkpoint = save_learner(tmp_path / "in.npz", learner)
    out = tmp_path / "out.npz"
    lifecycle = RuleBaseLifecycle(settings(mode="eval", checkpoint_in=str(checkpoint), checkpoint_out=str(out),
                                           checkpoint_every_episodes=1), DESIGN, CONSTANT)
    ends = episodes(lifecycle, 3)
    assert not lifecycle.agent.learning and not any(end.save_checkpoint for end in ends)
    assert not lifecycle.save_checkpoint() and not out.exists()
    np.testing.assert_array_equal(lifecycle.learner.value_function.q, learner.value_function.q)
    assert lifecycle.learner.global_step == 0


def test_a_checkpoint_of_another_design_or_form_is_refused(tmp_path: Path) -> None:
    other = StateDesign(sectors=3, clearance_centres=(0.0, 1.5), distance_centres=(0.0, 3.0), memory=False,
                        actions=4)
    checkpoint = save_learner(tmp_path / "other.npz", FuzzyQLearner(other.rule_base(), CONSTANT))
    with pytest.raises(FuzzyQError, match="another state design"):
        RuleBaseLifecycle(settings(checkpoint_in=str(checkpoint)), DESIGN, CONSTANT)
    reduced = RuleBaseLifecycle(settings(rule_base="reduced"), DESIGN, CONSTANT).learner
    checkpoint = save_learner(tmp_path / "reduced.npz", reduced)
    with pytest.raises(FuzzyQError, match="rule_base is 'full' but"):
        RuleBaseLifecycle(settings(checkpoint_in=str(checkpoint)), DESIGN, CONSTANT)
    with pytest.raises(FuzzyQError, match="reduction_ranks"):
        RuleBaseLifecycle(settings(rule_base="reduced", reduction_ranks=(9, 9, 9, 9)), DESIGN, CONSTANT)


def test_rank_adaptive_from_scratch_starts_in_the_reduced_form_at_the_given_ranks() -> None:
    lifecycle = RuleBaseLifecycle(settings(rule_base="reduced_adaptive", growth_threshold=0.02), DESIGN, CONSTANT)
    vf = lifecycle.learner.value_function
    assert isinstance(vf, ReducedValueFunction) and vf.ranks == RANKS and vf.growth_threshold == 0.02
    assert np.all(vf.to_tensor() == 0.0), "Q̃ = 0, as a fresh full rule base"
    assert lifecycle.form_changed() and lifecycle.counters["rank changes"] == 1, "the starting ranks are reported"
    ends = episodes(lifecycle, 4)
    assert not any(end.switched for end in ends), "nothing to switch from"
    assert lifecycle.learner.value_function is vf and vf.updates == lifecycle.learner.global_step > 0
    assert vf.growths and lifecycle.form_changed(), "the residuals grew a rank, reported once"
    assert not lifecycle.form_changed()
    visits = RuleBaseLifecycle(settings(rule_base="reduced_adaptive"), DESIGN, learner_config(1000))
    episodes(visits, 2)
    counts = visits.learner.value_function.visit_counts
    assert counts.total == visits.learner.global_step > 0, "the visits schedule counts in the rank-one model"


def test_the_dense_design_learns_from_scratch_without_the_full_tensor(tmp_path: Path) -> None:
    dense = design_named("dense")
    full_bytes = 8 * full_consequents(dense)
    out = tmp_path / "dense.npz"
    tracemalloc.start()
    try:
        lifecycle = RuleBaseLifecycle(settings(rule_base="reduced_adaptive", reduction_ranks=DEFAULT_RANKS,
                                               max_parameters=400_000, checkpoint_out=str(out)), dense, CONSTANT)
        rng = np.random.default_rng(3)
        states = rng.uniform([0.0] * 9 + [-math.pi], [1.6] * 8 + [3.0, math.pi], (21, 10))
        for state, following in itertools.pairwise(states):
            lifecycle.learner.learn(state, int(rng.integers(32)), float(rng.normal()), following, terminated=False)
        reduction = lifecycle.reduction()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 200 * 2**20, f"peak {peak / 2**20:.0f} MiB; the full tensor would take {full_bytes / 1e9:.0f} GB"
    assert reduction.stored_full == full_consequents(dense) > 10**10 and reduction.error_bound == 0.0
    assert reduction.sets == (7,) * 9 + (9, 32) and reduction.ranks == DEFAULT_RANKS
    assert reduction.stored_reduced == lifecycle.learner.value_function.stored_parameters <= 400_000
    assert lifecycle.save_checkpoint() and read_task(out)["design"] == "dense"
    assert isinstance(load_learner(out).value_function, ReducedValueFunction)


@pytest.mark.parametrize("values", [{"rule_base": "full"}, {"rule_base": "reduced"},
                                    {"rule_base": "reduced_adaptive", "reduce_after_steps": 100}])
def test_a_design_too_large_to_hold_is_refused_with_its_size(values: dict) -> None:
    with pytest.raises(FuzzyQError, match=r"would hold 1\.16e10 consequents \(93 GB as float64\)"):
        RuleBaseLifecycle(settings(**{"reduction_ranks": DEFAULT_RANKS, **values}), design_named("dense"), CONSTANT)


def test_from_scratch_ranks_must_fit_the_modes_of_the_design() -> None:
    with pytest.raises(FuzzyQError, match=r"reduction_ranks: 4 ranks for the 11 modes of this design"):
        RuleBaseLifecycle(settings(rule_base="reduced_adaptive"), design_named("dense"), CONSTANT)
    with pytest.raises(FuzzyQError, match=r"reduction_ranks \[2, 2, 2, 9\]: each rank must be in \[1, its mode's "
                                          r"size\] \(mode 3: 9 not in \[1, 4\]\)"):
        RuleBaseLifecycle(settings(rule_base="reduced_adaptive", reduction_ranks=(2, 2, 2, 9)), DESIGN, CONSTANT)


@pytest.mark.parametrize("ranks", [(0,), (0, 2, 2, 3), (100, 100, 100, 100)])
@pytest.mark.parametrize("rule_base", ["full", "reduced", "reduced_adaptive"])
def test_ranks_that_do_not_fit_the_design_are_refused_at_start_up(ranks: tuple[int, ...], rule_base: str) -> None:
    """Before any step: the full rule base uses its ranks at its first reduction report, episodes later."""
    with pytest.raises(FuzzyQError, match=r"^reduction_ranks"):
        RuleBaseLifecycle(settings(rule_base=rule_base, reduction_ranks=ranks, reduce_every_episodes=1), DESIGN,
                          CONSTANT)


def test_checkpoints_name_the_design_when_it_is_a_named_one(tmp_path: Path) -> None:
    out = tmp_path / "default.npz"
    RuleBaseLifecycle(settings(checkpoint_out=str(out), reduction_ranks=DEFAULT_RANKS), StateDesign(),
                      CONSTANT).save_checkpoint()
    assert read_task(out)["design"] == "default"
    RuleBaseLifecycle(settings(checkpoint_out=str(out)), DESIGN, CONSTANT).save_checkpoint()
    assert "design" not in read_task(out), "a design of its own has no name"

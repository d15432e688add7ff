"""Trials and sweep specifications: the expansion into trials, seeded samples, stable identifiers, refusals with
names, and one real trial of each learner."""

from __future__ import annotations

import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.experiments.peer_settings import ZOO, hyper_parameters
from fuzzy_q_ros.experiments.trial import Trial, expand, run_trial


def test_grid_times_seeds_with_every_parameter_kind() -> None:
    trials = expand({"base": {"steps": 500, "design.actions": 8, "ranks": [3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 4]},
                     "grid": {"learner": ["full", "reduced"], "hyper.step_size": [0.3, 0.5, 0.7]},
                     "seeds": [0, 1]})
    assert len(trials) == 2 * 3 * 2 == len({trial.trial_id for trial in trials})
    assert {(t.learner, t.hyper["step_size"], t.seed) for t in trials} == {
        (learner, alpha, seed) for learner in ("full", "reduced") for alpha in (0.3, 0.5, 0.7) for seed in (0, 1)}
    assert all(t.steps == 500 and t.design == {"actions": 8} and t.fql().step_size == t.hyper["step_size"]
               for t in trials)


def test_points_are_named_one_by_one_beside_the_grid() -> None:
    """``points``: trials given one by one (each over ``base``), after the grid's, before the samples, each with every
    seed; without a grid only the points (not the base alone)."""
    spec = {"base": {"steps": 100}, "grid": {"obstacles": [6, 8]}, "seeds": [0, 1],
            "points": [{"obstacles": 10, "ranks": [2] * 10 + [4]}, {"layout": "corridor"}]}
    trials = expand(spec)
    assert [(t.obstacles, t.layout, t.ranks[-1], t.seed) for t in trials] == [
        (6, "random", 6, 0), (6, "random", 6, 1), (8, "random", 6, 0), (8, "random", 6, 1),
        (10, "random", 4, 0), (10, "random", 4, 1), (6, "corridor", 6, 0), (6, "corridor", 6, 1)]
    assert [t.layout for t in expand({"points": [{"layout": "cluttered"}]})] == ["cluttered"]
    with pytest.raises(FuzzyQError, match="points must be a list of mappings"):
        expand({"points": ["corridor"]})


def test_samples_are_seeded_and_inside_their_distributions() -> None:
    spec = {"samples": {"count": 20, "seed": 3, "params": {
        "hyper.step_size": {"uniform": [0.2, 0.8]}, "hyper.epsilon_start": {"log_uniform": [0.05, 0.5]},
        "obstacles": {"integer": [4, 8]}, "layout": {"choice": ["random", "cluttered"]}}}}
    first, again = expand(spec), expand(spec)
    assert [t.trial_id for t in first] == [t.trial_id for t in again], "the same seed draws the same trials"
    assert len(first) >= 15, "a handful of exact repeats at most"
    assert all(0.2 <= t.hyper["step_size"] <= 0.8 and 0.05 <= t.hyper["epsilon_start"] <= 0.5 for t in first)
    assert {t.obstacles for t in first} <= {4, 5, 6, 7, 8} and {t.layout for t in first} <= {"random", "cluttered"}
    other = expand({**spec, "samples": {**spec["samples"], "seed": 4}})
    assert {t.trial_id for t in other} != {t.trial_id for t in first}


def test_identifiers_are_stable_and_name_every_parameter() -> None:
    trial = Trial(steps=100, seed=2, hyper={"discount": 0.9})
    assert trial.trial_id == Trial(steps=100, seed=2, hyper={"discount": 0.9}).trial_id
    assert trial.trial_id != Trial(steps=100, seed=3, hyper={"discount": 0.9}).trial_id
    assert trial.trial_id != Trial(steps=100, seed=2, hyper={"discount": 0.95}).trial_id
    assert expand({"grid": {"seed": [1, 1]}, "seeds": [5]}) == [Trial(seed=5)], "duplicates dropped"


@pytest.mark.parametrize(("spec", "message"), [
    ({"grids": {}}, "unknown sweep key"),
    ({"grid": {"learnr": ["full"]}}, "unknown trial parameter 'learnr'"),
    ({"grid": {"learner": []}}, "grid.learner must be a non-empty list"),
    ({"grid": {"learner": ["tiny"]}}, "learner must be one of"),
    ({"base": {"hyper.alpha": 0.1}}, "unknown or fixed hyper-parameter"),
    ({"base": {"hyper.seed": 3}}, "unknown or fixed hyper-parameter"),
    ({"base": {"hyper.discount": 2.0}}, "discount"),
    ({"base": {"design.sector": 4}}, "design"),
    ({"base": {"learner": "dqn", "hyper.lr": 1e-3}}, r"unknown dqn hyper-parameter\(s\) \['lr'\]"),
    ({"base": {"learner": "ppo", "hyper.target_update_interval": 5}}, "unknown ppo hyper-parameter"),
    ({"base": {"learner": "dqn", "hyper.step_size": 0.5}}, "unknown dqn hyper-parameter"),
    ({"base": {"learner": "dqn", "hyper.batch_size": 1.5}}, "hyper.batch_size of dqn must be an integer"),
    ({"base": {"learner": "td3", "hyper.learning_rate": float("inf")}}, "hyper.learning_rate of td3 must be a number"),
    ({"base": {"learner": "td3", "hyper.gamma": "0.9"}}, "hyper.gamma of td3 must be a number in"),
    ({"base": {"learner": "ppo", "hyper.net_arch": 64}}, "hyper.net_arch of ppo must be a list of integers"),
    ({"base": {"learner": "ppo", "hyper.net_arch": [64, 0]}}, "hyper.net_arch of ppo must be a list of integers"),
    ({"base": {"learner": "td3", "hyper.noise": "pink"}}, "hyper.noise must be one of"),
    ({"base": {"learner": "dqn", "hyper.gradient_steps": 0}}, "hyper.gradient_steps of dqn must be an integer"),
    ({"base": {"learner": "dqn", "hyper.buffer_size": 10**8}}, "hyper.buffer_size of dqn must be an integer"),
    ({"base": {"learner": "ppo", "hyper.batch_size": 1}}, "ppo needs batch_size >= 2"),
    ({"base": {"learner": "ppo", "hyper.n_steps": 1, "hyper.n_envs": 1}}, "n_steps \\* n_envs >= 2"),
    ({"base": {"learner": "td3", "design.sectors": 6}}, "td3 is a peer .* takes no design_name, design.<field>"),
    ({"base": {"learner": "ppo", "ranks": [2] * 11}}, "ppo is a peer .* takes no design_name, design.<field>, ranks"),
    ({"base": {"learner": "dqn", "design_name": "memory"}}, "dqn is a peer .* takes no design_name"),
    ({"base": {"learner": "dqn", "eval_worlds": ["corridor"]}}, "dqn is a peer .* or eval_worlds"),
    ({"base": {"design_name": "sparse"}}, "design must be one of"),
    ({"base": {"eval_worlds": ["maze"]}}, r"eval_worlds must be a list of distinct names among \['random6'"),
    ({"base": {"eval_worlds": ["corridor", "corridor"]}}, "eval_worlds must be a list of distinct names"),
    ({"base": {"eval_worlds": "corridor"}}, "eval_worlds must be a list of distinct names"),
    ({"base": {"learner": "scratch", "design_name": "memory", "design.side": False}}, "13 ranks for the 12 modes"),
    ({"base": {"learner": "full", "observation": "raw"}}, "full sees its own state .* are a peer's"),
    ({"base": {"learner": "scratch", "wall_seconds": 600}}, "scratch sees its own state .* are a peer's"),
    ({"base": {"learner": "full", "refine_every_episodes": 5}}, "refine_every_episodes and max_parameters are a"),
    ({"base": {"learner": "scratch", "max_parameters": -1}}, "max_parameters must be an integer >= 0"),
    ({"base": {"steps": 0}}, "steps must be an integer >= 1"),
    ({"samples": {"count": 2, "params": {"hyper.step_size": {"normal": [0, 1]}}}}, "must be one of"),
    ({"samples": {"count": 2, "params": {"hyper.step_size": {"uniform": [0.8, 0.2]}}}}, "low <= high"),
    ({"samples": {"count": 0, "params": {"obstacles": {"integer": [1, 2]}}}}, "samples.count"),
    ({"seeds": "0"}, "seeds must be a non-empty list"),
    ([1, 2], "a sweep specification is a mapping"),
])
def test_bad_specifications_are_refused_naming_the_fault(spec: object, message: str) -> None:
    with pytest.raises(FuzzyQError, match=message):
        expand(spec)


def test_a_peer_takes_its_zoo_entry_with_the_sweep_overrides_checked_and_typed() -> None:
    trials = expand({"base": {"learner": "dqn", "hyper.batch_size": 64.0},
                     "grid": {"hyper.learning_rate": [1e-4, 1e-3], "hyper.net_arch": [[64], [128, 128]]}})
    assert len(trials) == 4
    for trial in trials:
        settings = hyper_parameters(trial.learner, trial.hyper)
        assert settings == {**ZOO["dqn"], "batch_size": 64, "learning_rate": trial.hyper["learning_rate"],
                            "net_arch": trial.hyper["net_arch"]}
        assert type(settings["batch_size"]) is int, "an integral float from YAML reaches SB3 as an int"
    same = Trial(learner="dqn", hyper={"batch_size": 64.0}), Trial(learner="dqn", hyper={"batch_size": 64})
    assert same[0].trial_id == same[1].trial_id, "a trial keeps its checked, typed overrides"
    assert hyper_parameters("td3", {}) == ZOO["td3"] and Trial(learner="td3").hyper == {}


def test_a_bad_specification_file_exits_2_before_any_ray(
        tmp_path: Path, fuzzy_q: Callable[..., subprocess.CompletedProcess[str]]) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text("grid: {learner: [tiny]}\n")
    done = fuzzy_q("sweep", spec, "--out", tmp_path, timeout=60)
    assert done.returncode == 2 and "learner must be one of" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "trials.jsonl").exists()


def test_one_trial_of_each_learner_trains_reduces_and_evaluates() -> None:
    full = run_trial(Trial(steps=300, eval_episodes=4, seed=1))
    reduced = run_trial(Trial(steps=300, eval_episodes=4, seed=1, learner="reduced"))
    assert full.learned_steps == reduced.learned_steps >= 300, "the same seed trains the same run"
    assert full.stored_parameters == 2_099_520 and reduced.stored_parameters == 105_162
    scratch = run_trial(Trial(steps=300, eval_episodes=4, seed=1, learner="scratch"))
    assert scratch.stored_parameters == 105_162, "the default recipe's ranks, never the full tensor"
    lower = run_trial(Trial(steps=300, eval_episodes=4, seed=1, learner="scratch", ranks=(2,) * 10 + (4,)))
    assert lower.stored_parameters == 2**10 * 4 + 2 * (3 * 8 + 4 + 5) + 16 * 4, "the trial's ranks are learned in"
    for result in (full, reduced, scratch):
        assert result.success_rate + result.collision_rate + result.timeout_rate == pytest.approx(1.0)
        assert result.curve and all(0.0 <= success <= 1.0 for _, success in result.curve)
        assert result.train_cpu_seconds > 0.0


def test_a_held_out_curve_is_measured_when_asked_and_changes_no_other_trial() -> None:
    plain = Trial(steps=400, eval_episodes=6, seed=1, learner="scratch")
    curved = Trial(steps=400, eval_episodes=6, seed=1, learner="scratch", held_out_every=200)
    assert "held_out_every" not in plain.parameters(), "a trial without a curve keeps the id it always had"
    assert curved.parameters()["held_out_every"] == 200 and curved.trial_id != plain.trial_id
    without, measured = run_trial(plain), run_trial(curved)
    assert without.held_out_curve == [] and without.steps_to_90 is None
    steps = [point[0] for point in measured.held_out_curve]
    assert len(steps) == 2 and 200 <= steps[0] < 400 <= steps[1], "a point after each 200 steps"
    assert measured.held_out_curve[-1][1] == measured.success_rate, "the last point is the final learner on the " \
                                                                    "same held-out worlds"
    assert (measured.success_rate, measured.learned_steps) == (without.success_rate, without.learned_steps), \
        "measuring the curve changes nothing the trial learns"
    with pytest.raises(FuzzyQError, match="a peer's is not measured"):
        Trial(learner="td3", held_out_every=100)


def test_a_named_design_learns_at_its_recipes_ranks_and_is_evaluated_on_the_named_worlds() -> None:
    """``design_name`` and ``eval_worlds`` stay out of a default trial's parameters (its id is kept); a scratch
    trial of the progress design learns at that design's recipe ranks; a named world is evaluated as the trial's own
    layout is, on the same worlds (the trial's layout is that world: the same rates)."""
    from fuzzy_q_ros.navigation.defaults import DEFAULT_RANKS
    from fuzzy_q_ros.navigation.designs import DESIGNS, RECIPES

    assert Trial().ranks == DEFAULT_RANKS
    assert {"design_name", "eval_worlds"}.isdisjoint(Trial().parameters())
    trial = Trial(steps=300, eval_episodes=8, eval_seed=9_000_000, seed=1, learner="scratch", design_name="progress",
                  obstacles=10, eval_worlds=("obstacles10", "corridor"))
    assert trial.ranks == RECIPES["progress"].ranks and trial.state_design() == DESIGNS["progress"]
    assert trial.parameters()["eval_worlds"] == ["obstacles10", "corridor"]
    result = run_trial(trial)
    sizes = [partition.size for partition in DESIGNS["progress"].partitions()] + [16]
    assert result.stored_parameters == math.prod(trial.ranks) + sum(
        size * rank for size, rank in zip(sizes, trial.ranks, strict=True))
    assert set(result.eval_worlds) == {"obstacles10", "corridor"}
    assert result.eval_worlds["obstacles10"] == {"success_rate": result.success_rate,
                                                 "collision_rate": result.collision_rate,
                                                 "timeout_rate": result.timeout_rate}
    assert sum(result.eval_worlds["corridor"].values()) == pytest.approx(1.0)


def test_a_scratch_trial_inserts_sets_within_its_budget_and_a_default_trial_keeps_its_id() -> None:
    assert {"refine_every_episodes", "max_parameters"}.isdisjoint(Trial(learner="scratch").parameters())
    refined = run_trial(Trial(steps=1500, eval_episodes=2, seed=0, learner="scratch", layout="cluttered",
                              refine_every_episodes=10))
    assert 105_162 < refined.stored_parameters <= 500_000, "sets inserted (the default budget)"
    held = run_trial(Trial(steps=1500, eval_episodes=2, seed=0, learner="scratch", layout="cluttered",
                           refine_every_episodes=10, max_parameters=105_170))
    assert held.stored_parameters == 105_162, "no set fits 8 more parameters"


@pytest.mark.parametrize("results", ["peers", "dqn_tuning", "memory_inputs"])
def test_every_committed_trial_is_still_a_valid_trial_with_its_identifier(results: str) -> None:
    """A new check on the parameters must not strand finished trials: each committed row builds again, same id."""
    from fuzzy_q_ros.benchmarks.peers import RESULTS
    from fuzzy_q_ros.orchestration.sweep import rows

    committed = rows(RESULTS.parent / results)
    assert committed, f"no committed trials in bench/results/{results}"
    for trial_id, row in committed.items():
        assert Trial(**row["parameters"]).trial_id == trial_id

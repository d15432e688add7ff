"""The in-process episode loop on the real pybullet world: one learning transition per world step, greedy evaluation
on fixed seeds, the straight baseline, and that training actually learns (an untrained greedy policy cannot)."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.defaults import learner_config
from fuzzy_q_ros.navigation.evaluation import evaluate, greedy_success
from fuzzy_q_ros.navigation.metrics import EpisodeStats, stability, steps_to, windowed_curve
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.navigation.training import TrainConfig, run_episode, train
from sim_node.world import World, WorldConfig

EMPTY = WorldConfig(layout="empty")


class CountingLearner(FuzzyQLearner):
    """A real learner that records every transition it learns."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        self.transitions: list[tuple[bool, bool]] = []

    def learn(self, *args: object, terminated: bool, truncated: bool = False) -> float:
        self.transitions.append((terminated, truncated))
        return super().learn(*args, terminated=terminated, truncated=truncated)


def test_every_world_step_is_one_learning_transition() -> None:
    learner = CountingLearner(StateDesign().rule_base(), learner_config(2000))
    agent = NavigationAgent(learner, StateDesign(), learn=True)
    lengths = []
    with World(WorldConfig(seed=3)) as world:
        for _ in range(30):
            outcome, _, length = run_episode(world, agent)
            lengths.append(length)
            assert learner.transitions[-1] == (outcome != "timeout", outcome == "timeout")
    assert learner.global_step == len(learner.transitions) == sum(lengths) == agent.transitions
    assert learner.episode == 30
    assert sum(1 for t in learner.transitions if t[0] or t[1]) == 30


def test_training_learns_what_an_untrained_greedy_policy_cannot() -> None:
    """Zero consequents make the greedy action 0 (heading away from the goal); a few thousand steps fix that."""
    untrained = FuzzyQLearner(StateDesign().rule_base())
    assert evaluate(untrained, 10, layout="empty").success_rate == 0.0
    result = train(TrainConfig(steps=4000, seed=1, world=EMPTY, curve_every=5))
    assert result.steps >= 4000 and result.learner.global_step == result.steps
    report = evaluate(result.learner, 20, layout="empty")
    assert report.success_rate >= 0.9


def test_evaluate_is_seeded_and_reports_rates() -> None:
    learner = FuzzyQLearner(StateDesign().rule_base())
    learner.value_function.q[..., 8] = 1.0
    first = evaluate(learner, 25, seed=123)
    again = evaluate(learner, 25, seed=123)
    assert first == again
    assert first.seeds == (123, 147) and first.episodes == 25
    assert first.success_rate + first.collision_rate + first.timeout_rate == pytest.approx(1.0)
    straight = evaluate("straight", 25, seed=123)
    assert straight.outcomes == first.outcomes, "action 8 is 'straight to the goal'"
    assert evaluate("straight", 10, layout="empty").success_rate == 1.0
    assert learner.global_step == 0, "evaluation must not learn"


def test_episode_stats_and_stability() -> None:
    stats = EpisodeStats(window=4)
    for outcome in ("goal", "collision", "goal", "goal", "timeout"):
        stats.add(outcome)
    assert stats.rates() == {"success_rate": 0.5, "collision_rate": 0.25, "timeout_rate": 0.25}
    rates = np.linspace(0.5, 0.9, 10)
    curve = [{"global_step": 10 * i, "success_rate": r} for i, r in enumerate(rates)]
    curve[-1]["success_rate"] = 0.8
    assert stability(curve) == pytest.approx({"best_success_rate": 0.9 - 0.4 / 9, "tail_min_success_rate": 0.8,
                                              "tail_drop": 0.1 - 0.4 / 9})


def test_bad_input_is_refused() -> None:
    with pytest.raises(FuzzyQError, match="outcome"):
        EpisodeStats().add("won")
    with pytest.raises(FuzzyQError, match="episodes"):
        evaluate("straight", 0)
    with pytest.raises(FuzzyQError, match="policy"):
        evaluate("greedy", 5)
    with pytest.raises(FuzzyQError, match="partitions"):
        NavigationAgent(FuzzyQLearner(StateDesign(actions=8).rule_base()), StateDesign(), learn=True)
    agent = NavigationAgent(None, StateDesign(), learn=False, policy="straight")
    with pytest.raises(FuzzyQError, match="reset"):
        agent.step(np.full(16, 4.0), np.zeros(16), 0.0, 1.0, reward=0.0, terminated=False, truncated=False)


def test_windowed_curve_and_stability_judge_consecutive_episodes() -> None:
    outcomes = ["goal"] * 6 + ["collision"] * 2 + ["goal"] * 2
    episodes = [{"outcome": o, "global_step": 10 * (i + 1)} for i, o in enumerate(outcomes)]
    curve = windowed_curve(episodes, 4)
    assert [p["success_rate"] for p in curve] == [1.0, 1.0, 1.0, 0.75, 0.5, 0.5, 0.5]
    assert [p["global_step"] for p in curve] == [40, 50, 60, 70, 80, 90, 100]
    result = stability(curve, tail=0.5)
    assert result == {"best_success_rate": 1.0, "tail_min_success_rate": 0.5, "tail_drop": 0.5}
    assert windowed_curve(episodes[:3], 4) == []
    with pytest.raises(FuzzyQError, match="window"):
        windowed_curve(episodes, 0)


def test_a_held_out_curve_is_measured_without_changing_what_is_learned() -> None:
    """Every ``held_out_every`` steps a greedy snapshot is measured on held-out worlds; the training run learns the
    same rule base, counters and generator states as without the measure."""
    config = TrainConfig(steps=1200, seed=2, held_out_every=400)
    measure = greedy_success(5, 900_000)
    plain, measured = train(config), train(config, held_out=measure)
    assert np.array_equal(plain.learner.value_function.q, measured.learner.value_function.q)
    assert (plain.learner.global_step, plain.learner.episode) == (measured.learner.global_step,
                                                                   measured.learner.episode)
    assert plain.learner.rng.bit_generator.state == measured.learner.rng.bit_generator.state
    assert plain.held_out == [], "no measure, no curve"
    assert len(measured.held_out) == 3 and all(400 * (k + 1) <= steps < 400 * (k + 1) + 201
                                               for k, (steps, _) in enumerate(measured.held_out)), \
        "one point at the first episode end after each 400 steps (an episode is at most 200 steps)"
    final = measure(measured.learner)
    assert measured.held_out[-1][1] == final, "the last point is the greedy success of the final learner"
    assert all(0.0 <= success <= 1.0 for _, success in measured.held_out)


def test_steps_to_a_level_reads_the_first_point_at_or_above_it() -> None:
    curve = [(10_000, 0.5), (20_000, 0.91), (30_000, 0.88), (40_000, 0.96)]
    assert (steps_to(curve, 0.9), steps_to(curve, 0.95), steps_to(curve, 0.99)) == (20_000, 40_000, None)

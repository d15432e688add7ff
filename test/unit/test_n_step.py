"""Multi-step returns (FQLConfig.n_step) against an independent tabular oracle: on the cores of a grid every state
fires one rule, so fuzzy Q-learning with n-step targets is tabular n-step Q-learning, whose update of step t of an
episode of T steps uses G = Σ_{i<k} γ^i g_{t+i} + γ^k max Q(s_{t+k}), k = min(n, T − t), with no bootstrap when the
episode terminated at s_T."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from fuzzy_q_ros.cli.commands.train import check_form, node_parameters
from fuzzy_q_ros.cli.main import build_parser
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.experiments.trial import Trial
from fuzzy_q_ros.navigation.lifecycle import build_learner, learner_options
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction

GAMMA, ALPHA = 0.9, 0.3
Episode = tuple[list[int], list[int], list[float], str]
"""Cells s_0 … s_T, actions u_0 … u_{T-1}, rewards g_0 … g_{T-1}, and how it ended (terminated or truncated)."""


def tabular_n_step(table: np.ndarray, episodes: list[Episode], n: int, exponent: float = 0.0) -> np.ndarray:
    """Tabular n-step Q-learning, the updates of an episode in the order of its steps (each one with the table as
    the earlier ones left it), α / (1 + visits)^exponent with the visits of the cell-action before the update."""
    table, visits = table.copy(), np.zeros(table.shape)
    for cells, actions, rewards, end in episodes:
        length = len(actions)
        for t in range(length):
            k = min(n, length - t)
            target = sum(GAMMA ** i * rewards[t + i] for i in range(k))
            if not (t + k == length and end == "terminated"):
                target += GAMMA ** k * table[cells[t + k]].max()
            cell, action = cells[t], actions[t]
            rate = ALPHA / (1.0 + visits[cell, action]) ** exponent
            table[cell, action] += rate * (target - table[cell, action])
            visits[cell, action] += 1.0
    return table


def run(learner: FuzzyQLearner, episodes: list[Episode], state: Callable[[int], np.ndarray]) -> None:
    for cells, actions, rewards, end in episodes:
        learner.start_episode()
        for t, (action, reward) in enumerate(zip(actions, rewards, strict=True)):
            last = t == len(actions) - 1
            learner.learn(state(cells[t]), action, reward, state(cells[t + 1]),
                          terminated=last and end == "terminated", truncated=last and end == "truncated")


def random_episodes(rng: np.random.Generator, lengths: list[int], cells: int, actions: int) -> list[Episode]:
    return [([int(c) for c in rng.integers(cells, size=length + 1)], [int(a) for a in rng.integers(actions,
             size=length)], [float(g) for g in rng.normal(size=length)], ("terminated", "truncated")[k % 2])
            for k, length in enumerate(lengths)]


@pytest.mark.parametrize(("n", "schedule"), [(1, "constant"), (2, "constant"), (3, "visits"), (5, "constant"),
                                             (5, "visits"), (40, "constant")])
def test_n_step_on_the_cores_is_tabular_n_step_q_learning(n: int, schedule: str, core_grid) -> None:
    rng = np.random.default_rng(11)
    cells, actions = core_grid.cells, core_grid.actions
    base = core_grid.rule_base(rng)
    start = base.q.reshape(cells, actions).copy()
    episodes = random_episodes(rng, [1, 2, 3, 4, 5, 7, 12, 30, 6, 1], cells, actions)
    exponent = 0.6 if schedule == "visits" else 0.0
    config = FQLConfig(step_size_schedule=schedule, step_size=ALPHA, step_size_exponent=exponent or 0.6,
                       discount=GAMMA, n_step=n)
    learner = FuzzyQLearner(base, config)
    run(learner, episodes, core_grid.core)
    expected = tabular_n_step(start, episodes, n, exponent)
    np.testing.assert_allclose(base.q.reshape(cells, actions), expected, rtol=0, atol=1e-12)
    steps = sum(len(episode[1]) for episode in episodes)
    assert learner.global_step == steps and learner.episode == len(episodes) and not learner.pending
    assert base.visits.sum() == steps, "one visit per update"


def test_a_hand_computed_episode_ending_inside_the_window(core_grid) -> None:
    """γ = 0.5, α = 1 (the update sets Q to its target), n = 3, three steps over cells 0, 1, 2 to cell 3, whose
    values are (4, 8, 0): rewards 1, 2, 3."""
    for end, expected in (("terminated", (1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3.0)),
                          ("truncated", (1 + 0.5 * 2 + 0.25 * 3 + 0.125 * 8, 2 + 0.5 * 3 + 0.25 * 8,
                                         3 + 0.5 * 8))):
        base = core_grid.rule_base()
        q = base.q.reshape(core_grid.cells, core_grid.actions)
        q[3] = (4.0, 8.0, 0.0)
        learner = FuzzyQLearner(base, FQLConfig(step_size_schedule="constant", step_size=1.0, discount=0.5,
                                                n_step=3))
        core = core_grid.core
        first = learner.learn(core(0), 0, 1.0, core(1), terminated=False)
        second = learner.learn(core(1), 1, 2.0, core(2), terminated=False)
        assert first == second == 0.0 and np.count_nonzero(base.q) == 2, "nothing updated before the window fills"
        learner.learn(core(2), 2, 3.0, core(3), terminated=end == "terminated", truncated=end == "truncated")
        assert (q[0, 0], q[1, 1], q[2, 2]) == pytest.approx(expected, abs=1e-12)


def test_an_interrupted_episode_leaves_its_waiting_updates_out(core_grid) -> None:
    rng = np.random.default_rng(4)
    interrupted, base = core_grid.rule_base(np.random.default_rng(1)), core_grid.rule_base(np.random.default_rng(1))
    config = FQLConfig(step_size_schedule="constant", step_size=ALPHA, discount=GAMMA, n_step=4)
    learner, reference = FuzzyQLearner(interrupted, config), FuzzyQLearner(base, config)
    for step in range(3):
        learner.learn(core_grid.core(step), 0, 1.0, core_grid.core(step + 1), terminated=False)
    assert len(learner.pending) == 3
    episodes = random_episodes(rng, [6, 3], core_grid.cells, core_grid.actions)
    run(learner, episodes, core_grid.core)
    run(reference, episodes, core_grid.core)
    np.testing.assert_array_equal(interrupted.q, base.q)


def test_every_form_learns_the_n_step_target_from_the_one_parameter() -> None:
    small = StateDesign(sectors=2, clearance_centres=(0.0, 0.4, 1.5), distance_centres=(0.0, 1.0, 3.0),
                        memory=False, actions=4)
    partitions, actions = small.partitions(), RuspiniPartition(small.action_angles)
    config = FQLConfig(step_size=0.3, step_size_schedule="constant", discount=0.9, n_step=4)
    full = FuzzyQLearner(small.rule_base(), config)
    scratch = ReducedValueFunction.from_scratch(partitions, actions, [p.size for p in partitions] + [actions.size])
    reduced = FuzzyQLearner(scratch, config)
    rng = np.random.default_rng(0)
    states = rng.uniform([0, 0, 0], [1.5, 1.5, 3.0], (300, 3))
    episodes = [(list(range(k, k + 50)), [int(a) for a in rng.integers(4, size=49)],
                 [float(g) for g in rng.normal(size=49)], ("terminated", "truncated")[k % 2]) for k in range(6)]
    for learner in (full, reduced):
        run(learner, episodes, state=lambda index: states[index])
    np.testing.assert_allclose(scratch.to_tensor(), full.value_function.q, atol=1e-10)
    assert np.abs(full.value_function.q).max() > 0.1, "it learned something"
    for rule_base in ("full", "reduced", "reduced_adaptive"):
        assert build_learner({"rule_base": rule_base, "n_step": 3}, steps=1000).config.n_step == 3
    assert Trial(learner="scratch", steps=1000, hyper={"n_step": 5}).fql().n_step == 5


def test_the_command_line_sets_n_step_and_bad_values_are_refused() -> None:
    parsed = build_parser().parse_args(["train", "--n-step", "3", "--episodes", "3"])
    overrides = node_parameters(parsed, Path("/tmp/run"), None)["learner_node"]
    assert overrides["n_step"] == 3 and learner_options(overrides).fql.n_step == 3
    assert "n_step" not in node_parameters(build_parser().parse_args(["train", "--episodes", "3"]), Path("/tmp/run"),
                                           None)["learner_node"], "the node's default otherwise"
    with pytest.raises(FuzzyQError, match="--n-step: a resumed run keeps its checkpoint's hyper-parameters"):
        check_form(build_parser().parse_args(["train", "--resume", "x.npz", "--n-step", "2", "--episodes", "3"]))
    with pytest.raises(FuzzyQError, match="n_step"):
        FQLConfig(n_step=0)
    with pytest.raises(FuzzyQError, match="n_step and replay_ratio"):
        FQLConfig(n_step=3, replay_ratio=1)
    with pytest.raises(FuzzyQError, match="n_step and trace_decay"):
        FQLConfig(n_step=3, trace_decay=0.5)

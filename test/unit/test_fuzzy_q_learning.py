"""Eq. 7 learning: tabular equivalence on the cores, convergence to value iteration's Q*, exploration, Q(λ)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner, StepSize, ValueFunction
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.state import StateDesign

CENTRES = ([0.0, 0.3, 1.0, 1.2], [-1.0, 0.5, 2.0])


def grid_rule_base(rng: np.random.Generator, n_actions: int = 3) -> RuleBase:
    """A 4 x 3 uneven grid with random consequents; its states are the 12 cores."""
    partitions = [RuspiniPartition(c) for c in CENTRES]
    shape = (*(len(c) for c in CENTRES), n_actions)
    return RuleBase(partitions, RuspiniPartition.uniform(0.0, 1.0, n_actions), rng.normal(size=shape))


def core(index: int) -> np.ndarray:
    """The state at the core of grid cell ``index`` (C order)."""
    i, j = np.unravel_index(index, tuple(len(c) for c in CENTRES))
    return np.array([CENTRES[0][i], CENTRES[1][j]])


@pytest.mark.parametrize(("terminated", "truncated"), [(False, False), (True, False), (False, True)])
def test_update_on_the_cores_is_tabular_q_learning(terminated: bool, truncated: bool) -> None:
    rng = np.random.default_rng(1)
    rule_base = grid_rule_base(rng)
    learner = FuzzyQLearner(rule_base, FQLConfig(step_size_schedule="constant", discount=0.9, step_size=0.3))
    for _ in range(30):
        table = rule_base.q.reshape(12, 3).copy()
        i, j, action, reward = rng.integers(12), rng.integers(12), int(rng.integers(3)), float(rng.normal())
        target = reward if terminated else reward + 0.9 * table[j].max()
        expected_delta = target - table[i, action]
        table[i, action] += 0.3 * expected_delta
        delta = learner.learn(core(i), action, reward, core(j), terminated=terminated, truncated=truncated)
        np.testing.assert_array_equal(rule_base.q.reshape(12, 3), table)
        assert delta == expected_delta
    assert learner.global_step == 30
    assert learner.episode == (30 if terminated or truncated else 0)


def test_update_between_cores_spreads_by_firing_strength() -> None:
    rule_base = RuleBase([RuspiniPartition([0.0, 1.0])], RuspiniPartition([0.0, 1.0]))
    learner = FuzzyQLearner(rule_base, FQLConfig(step_size_schedule="constant", step_size=0.5))
    learner.learn(np.array([0.25]), 1, 1.0, np.array([0.0]), terminated=True)
    np.testing.assert_allclose(rule_base.q, [[0.0, 0.375], [0.0, 0.125]])
    np.testing.assert_allclose(rule_base.visits, [[0.0, 0.75], [0.0, 0.25]])


def test_visit_decaying_step_size() -> None:
    rule_base = RuleBase([RuspiniPartition([0.0, 1.0])], RuspiniPartition([0.0, 1.0]))
    config = FQLConfig(step_size=0.8, step_size_schedule="visits", step_size_exponent=1.0)
    learner = FuzzyQLearner(rule_base, config)
    for _ in range(4):
        learner.learn(np.array([0.0]), 0, 1.0, np.array([0.0]), terminated=True)
    expected = 0.0
    for n in range(4):
        expected += 0.8 / (1 + n) * (1.0 - expected)
    assert rule_base.q[0, 0] == pytest.approx(expected, rel=1e-12)
    assert rule_base.visits[0, 0] == 4.0
    np.testing.assert_allclose(StepSize(0.5, 0.5).rates(np.array([0.0, 3.0])), [0.5, 0.25])


def value_iteration(next_state: np.ndarray, reward: np.ndarray, terminal: np.ndarray, gamma: float) -> np.ndarray:
    """Q* of a deterministic MDP by value iteration: the independent oracle. Arrays (S, U)."""
    q = np.zeros(reward.shape)
    for _ in range(2000):
        updated = reward + gamma * np.where(terminal, 0.0, q.max(axis=1)[next_state])
        if np.abs(updated - q).max() < 1e-13:
            break
        q = updated
    return updated


def test_learning_converges_to_value_iteration_q_star() -> None:
    rng = np.random.default_rng(7)
    n_states, n_actions, gamma = 12, 3, 0.9
    next_state = rng.integers(n_states, size=(n_states, n_actions))
    reward = rng.uniform(-1.0, 1.0, size=(n_states, n_actions))
    terminal = rng.random((n_states, n_actions)) < 0.15
    q_star = value_iteration(next_state, reward, terminal, gamma)
    rule_base = grid_rule_base(rng, n_actions)
    rule_base.q[...] = 0.0
    config = FQLConfig(step_size_schedule="constant", discount=gamma, step_size=0.5, epsilon_start=1.0,
                       epsilon_end=1.0, seed=3)
    learner = FuzzyQLearner(rule_base, config)
    state = int(rng.integers(n_states))
    for step in range(30_000):
        action = learner.act(core(state))
        successor = int(next_state[state, action])
        done = bool(terminal[state, action])
        truncated = not done and step % 25 == 24
        learner.learn(core(state), action, float(reward[state, action]), core(successor), terminated=done,
                      truncated=truncated)
        state = int(rng.integers(n_states)) if done or truncated else successor
    np.testing.assert_allclose(rule_base.q.reshape(n_states, n_actions), q_star, atol=1e-3)
    assert all(learner.greedy_action(core(s)) == int(np.argmax(q_star[s])) for s in range(n_states))


def test_exploration_frequencies_and_seeded_reproducibility() -> None:
    rule_base = RuleBase([RuspiniPartition([0.0, 1.0])], RuspiniPartition.uniform(0.0, 1.0, 4),
                         np.array([[0.0, 0.1, 0.3, 0.2], [0.0, 0.0, 0.0, 0.0]]))
    state = np.array([0.0])
    epsilon = FuzzyQLearner(rule_base, FQLConfig(epsilon_start=0.4, epsilon_end=0.4, seed=5))
    counts = np.bincount([epsilon.act(state) for _ in range(20_000)], minlength=4) / 20_000
    np.testing.assert_allclose(counts, [0.1, 0.1, 0.7, 0.1], atol=0.015)
    np.testing.assert_allclose(epsilon.exploration_probabilities(rule_base.q[0]), [0.1, 0.1, 0.7, 0.1])
    boltzmann = FuzzyQLearner(rule_base, FQLConfig(exploration="boltzmann", temperature=0.1, seed=5))
    softmax = np.exp(rule_base.q[0] / 0.1) / np.exp(rule_base.q[0] / 0.1).sum()
    counts = np.bincount([boltzmann.act(state) for _ in range(20_000)], minlength=4) / 20_000
    np.testing.assert_allclose(counts, softmax, atol=0.015)
    np.testing.assert_allclose(boltzmann.exploration_probabilities(rule_base.q[0]), softmax)
    again = [FuzzyQLearner(rule_base, FQLConfig(seed=9)).act(state) for _ in range(2)]
    sequences = [[learner.act(state) for _ in range(50)] for learner in
                 (FuzzyQLearner(rule_base, FQLConfig(seed=9)), FuzzyQLearner(rule_base, FQLConfig(seed=9)))]
    assert sequences[0] == sequences[1] and again[0] == again[1]
    assert epsilon.greedy_action(state) == 2 and epsilon.action_value(2) == pytest.approx(2 / 3)


def test_epsilon_schedule_is_linear_then_constant() -> None:
    rule_base = RuleBase([RuspiniPartition([0.0, 1.0])], RuspiniPartition([0.0, 1.0]))
    learner = FuzzyQLearner(rule_base, FQLConfig(epsilon_start=0.5, epsilon_end=0.1, epsilon_decay_steps=4))
    values = []
    for _ in range(6):
        values.append(learner.epsilon)
        learner.learn(np.array([0.0]), 0, 0.0, np.array([1.0]), terminated=False)
    np.testing.assert_allclose(values, [0.5, 0.4, 0.3, 0.2, 0.1, 0.1])


def test_watkins_traces_match_a_tabular_q_lambda_oracle() -> None:
    """Accumulating traces cut on non-greedy actions, against a dense tabular implementation on the cores."""
    rng = np.random.default_rng(11)
    gamma, lam, alpha = 0.9, 0.8, 0.2
    rule_base = grid_rule_base(rng)
    oracle = rule_base.q.reshape(12, 3).copy()
    traces = np.zeros_like(oracle)
    config = FQLConfig(step_size_schedule="constant", discount=gamma, step_size=alpha, trace_decay=lam,
                       trace_cutoff=0.0, epsilon_start=0.3, epsilon_end=0.3, seed=2)
    learner = FuzzyQLearner(rule_base, config)
    state, cuts = int(rng.integers(12)), 0
    action = learner.act(core(state))
    for step in range(400):
        successor, reward = int(rng.integers(12)), float(rng.normal())
        done = step % 40 == 39
        traces[state, action] += 1.0
        delta = reward + (0.0 if done else gamma * oracle[successor].max()) - oracle[state, action]
        oracle += alpha * delta * traces
        traces *= gamma * lam
        learner.learn(core(state), action, reward, core(successor), terminated=done)
        np.testing.assert_allclose(rule_base.q.reshape(12, 3), oracle, rtol=0, atol=1e-12)
        state = int(rng.integers(12)) if done else successor
        action = learner.act(core(state))
        if done or oracle[state, action] < oracle[state].max():
            cuts += 0 if done else 1
            traces[:] = 0.0
    assert cuts > 20


def test_traces_propagate_a_terminal_reward_down_a_chain() -> None:
    rule_base = RuleBase([RuspiniPartition.uniform(0.0, 4.0, 5)], RuspiniPartition([0.0, 1.0]))
    learner = FuzzyQLearner(rule_base, FQLConfig(step_size_schedule="constant", discount=0.9, step_size=0.5,
                                                 trace_decay=0.5, trace_cutoff=0.0, epsilon_start=0.0, epsilon_end=0.0))
    for k in range(4):
        assert learner.act(np.array([float(k)])) == 0
        learner.learn(np.array([float(k)]), 0, 1.0 if k == 3 else 0.0, np.array([k + 1.0]), terminated=k == 3)
    np.testing.assert_allclose(rule_base.q[:4, 0], [0.5 * 0.45**3, 0.5 * 0.45**2, 0.5 * 0.45, 0.5])
    assert learner.episode == 1


@pytest.mark.parametrize(
    ("field", "value"),
    [("discount", 1.5), ("discount", float("nan")), ("step_size", 0.0), ("step_size_schedule", "adam"),
     ("step_size_exponent", 0.0), ("exploration", "ucb"), ("epsilon_start", -0.1), ("epsilon_end", 2.0),
     ("epsilon_decay_steps", -1), ("epsilon_decay_steps", 1.5), ("temperature", 0.0), ("trace_decay", 1.0),
     ("trace_cutoff", -0.5), ("seed", True), ("discount", "0.9")],
)
def test_bad_config_fields_are_rejected_by_name(field: str, value: object) -> None:
    with pytest.raises(FuzzyQError, match=f"FQLConfig.{field}"):
        FQLConfig(**{field: value})


def test_config_round_trip_and_unknown_keys() -> None:
    config = FQLConfig(discount=0.8, exploration="boltzmann", trace_decay=0.5)
    assert FQLConfig.from_dict(config.to_dict()) == config
    with pytest.raises(FuzzyQError, match="unknown FQLConfig field"):
        FQLConfig.from_dict({"gamma": 0.9})


def test_bad_transitions_and_value_functions_are_rejected() -> None:
    rule_base = RuleBase([RuspiniPartition([0.0, 1.0])], RuspiniPartition([0.0, 1.0]))
    assert isinstance(rule_base, ValueFunction)
    learner = FuzzyQLearner(rule_base)
    with pytest.raises(FuzzyQError, match="action"):
        learner.learn(np.array([0.0]), 2, 0.0, np.array([0.0]), terminated=False)
    with pytest.raises(FuzzyQError, match="reward"):
        learner.learn(np.array([0.0]), 0, float("nan"), np.array([0.0]), terminated=False)
    with pytest.raises(FuzzyQError, match="finite"):
        learner.learn(np.array([0.0]), 0, 0.0, np.array([np.inf]), terminated=False)
    with pytest.raises(FuzzyQError, match="ValueFunction"):
        FuzzyQLearner(object())


@given(st.floats(0.01, 1.0), st.floats(0.05, 1.0), st.integers(1, 10**6), st.integers(0, 10**7))
@settings(max_examples=50, deadline=None)
def test_the_steps_schedule_decays_with_the_learning_step(alpha: float, exponent: float, horizon: int,
                                                          step: int) -> None:
    config = FQLConfig(step_size=alpha, step_size_schedule="steps", step_size_exponent=exponent,
                       step_size_horizon=horizon)
    at = config.step_at(step)
    assert at.exponent == 0.0, "one α for every rule: no per-rule counts"
    assert math.isclose(at.alpha, alpha * (1 + step / horizon) ** -exponent, rel_tol=1e-12)
    assert config.step_at(step + horizon).alpha < at.alpha
    assert FQLConfig(step_size=alpha).step_at(step) == FQLConfig(step_size=alpha).step


def test_a_learner_under_the_steps_schedule_updates_with_the_decayed_alpha() -> None:
    design = StateDesign(sectors=1, memory=False, actions=2)
    config = FQLConfig(step_size=0.5, step_size_schedule="steps", step_size_exponent=1.0, step_size_horizon=1)
    learner = FuzzyQLearner(design.rule_base(), config)
    state = np.array([1.5, 3.0])
    for _ in range(3):
        learner.learn(state, 0, 0.0, state, terminated=True)
    learner.learn(state, 0, 1.0, state, terminated=True)
    assert learner.value_function.q_values_at(state)[0] == pytest.approx(0.5 / 4), "α = 0.5 / (1 + 3)"

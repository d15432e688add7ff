"""Experience replay (fuzzy_q_ros.core.replay, FuzzyQLearner.replay) against an independent tabular oracle: on the
cores of a grid every state fires one rule, so fuzzy Q-learning with replay is tabular Q-learning whose every step
applies the new transition and then K transitions drawn uniformly from a ring of the last C."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzy_q_ros.core.fuzzy_q_learning import REPLAY_STREAM, FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.replay import ReplayBuffer
from fuzzy_q_ros.errors import FuzzyQError

GAMMA, ALPHA = 0.9, 0.3


def tabular_with_replay(table: np.ndarray, transitions: list[tuple[int, int, float, int, bool]], ratio: int,
                        capacity: int, seed: int) -> np.ndarray:
    """Q-learning on a table: each transition applied, stored in a ring of ``capacity``, then ``ratio`` stored
    ones (uniform indices of the ring's filled part, from the generator the learner documents) applied again."""
    table = table.copy()
    ring: list[tuple[int, int, float, int, bool]] = []
    cursor = 0
    sampler = np.random.default_rng([seed, REPLAY_STREAM])

    def apply(i: int, action: int, reward: float, j: int, terminated: bool) -> None:
        target = reward if terminated else reward + GAMMA * table[j].max()
        table[i, action] += ALPHA * (target - table[i, action])

    for transition in transitions:
        apply(*transition)
        if len(ring) < capacity:
            ring.append(transition)
        else:
            ring[cursor] = transition
        cursor = (cursor + 1) % capacity
        for index in sampler.integers(len(ring), size=ratio):
            apply(*ring[int(index)])
    return table


@pytest.mark.parametrize(("ratio", "capacity"), [(1, 1000), (4, 1000), (3, 5)])
def test_replay_on_the_cores_is_tabular_q_learning_with_replay(ratio: int, capacity: int, core_grid) -> None:
    rng = np.random.default_rng(7)
    cells, actions = core_grid.cells, core_grid.actions
    base = core_grid.rule_base(rng)
    start = base.q.reshape(cells, actions).copy()
    transitions = [(int(rng.integers(cells)), int(rng.integers(actions)), float(rng.normal()), int(rng.integers(cells)),
                    bool(rng.random() < 0.2)) for _ in range(60)]
    config = FQLConfig(step_size_schedule="constant", step_size=ALPHA, discount=GAMMA, seed=5, replay_ratio=ratio,
                       replay_capacity=capacity)
    learner = FuzzyQLearner(base, config)
    for i, action, reward, j, terminated in transitions:
        learner.learn(core_grid.core(i), action, reward, core_grid.core(j), terminated=terminated)
    expected = tabular_with_replay(start, transitions, ratio, capacity, seed=5)
    np.testing.assert_allclose(base.q.reshape(cells, actions), expected, rtol=0, atol=1e-12)
    assert learner.global_step == len(transitions), "replays are not learning steps"
    assert learner.replay_buffer is not None and learner.replay_buffer.size == min(capacity, len(transitions))


def test_replays_count_no_visits_and_no_replay_changes_nothing(core_grid) -> None:
    rng = np.random.default_rng(3)
    transitions = [(rng.random(2) * 2 - 1, int(rng.integers(core_grid.actions)), float(rng.normal()),
                    rng.random(2) * 2 - 1) for _ in range(40)]
    bases = {}
    for ratio in (0, 4):
        base = core_grid.rule_base(np.random.default_rng(1))
        learner = FuzzyQLearner(base, FQLConfig(seed=2, replay_ratio=ratio))
        for state, action, reward, next_state in transitions:
            learner.learn(state, action, reward, next_state, terminated=False)
        bases[ratio] = base
        assert (learner.replay_buffer is None) == (ratio == 0)
    np.testing.assert_array_equal(bases[4].visits, bases[0].visits)
    assert not np.array_equal(bases[4].q, bases[0].q), "the replays learned something"
    plain = core_grid.rule_base(np.random.default_rng(1))
    reference = FuzzyQLearner(plain, FQLConfig(seed=2))
    for state, action, reward, next_state in transitions:
        reference.learn(state, action, reward, next_state, terminated=False)
    np.testing.assert_array_equal(plain.q, bases[0].q)


def test_replay_leaves_the_exploration_draws_unchanged(core_grid) -> None:
    base = core_grid.rule_base(np.random.default_rng(1))
    with_replay = FuzzyQLearner(base, FQLConfig(seed=4, replay_ratio=2, epsilon_start=1.0, epsilon_end=1.0))
    without = FuzzyQLearner(core_grid.rule_base(np.random.default_rng(1)), FQLConfig(seed=4, epsilon_start=1.0,
                                                                                    epsilon_end=1.0))
    for step in range(20):
        state = core_grid.core(step % core_grid.cells)
        assert with_replay.act(state) == without.act(state)
        for learner in (with_replay, without):
            learner.learn(state, 0, 1.0, core_grid.core((step + 1) % core_grid.cells), terminated=False)


def test_ring_buffer_keeps_the_newest_and_refuses_bad_sizes() -> None:
    buffer = ReplayBuffer(3, 2)
    for k in range(5):
        buffer.add(np.full(2, float(k)), k, float(k), np.full(2, k + 0.5), k % 2 == 0)
    assert buffer.size == 3 and sorted(buffer.actions.tolist()) == [2, 3, 4]
    assert buffer[(buffer.cursor - 1) % 3].action == 4
    with pytest.raises(FuzzyQError, match="capacity >= 1"):
        ReplayBuffer(0, 2)
    with pytest.raises(FuzzyQError, match="replay_ratio"):
        FQLConfig(replay_ratio=-1)
    with pytest.raises(FuzzyQError, match="replay_ratio and trace_decay"):
        FQLConfig(replay_ratio=2, trace_decay=0.5)

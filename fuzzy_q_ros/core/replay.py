"""Experience replay for fuzzy Q-learning: a ring buffer of compact raw transitions (s, u, g, s', terminated).

The buffer keeps the state vectors (the inputs of the membership functions), not their firings: a transition costs
2N + 3 numbers whatever the rule base's size or form, and a replayed transition is fired again on the value function
as it is now (full, reduced, or one whose partitions were refined since). Replays apply eq. 7 with the current step
sizes and do not count as visits (:meth:`fuzzy_q_ros.core.fuzzy_q_learning.FuzzyQLearner.replay`). The buffer is not
part of a checkpoint: a resumed run starts it empty.

References
----------
L.-J. Lin, "Self-improving reactive agents based on reinforcement learning, planning and teaching", Machine
Learning 8, 1992 (experience replay). S. Zhang, R. S. Sutton, "A deeper look at experience replay", 2017 (combined
replay: the newest transition is always among the updates of a step).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError


class Transition(NamedTuple):
    """One stored transition: states (N,), the action index, the reward and whether s' is terminal."""

    state: np.ndarray
    action: int
    reward: float
    next_state: np.ndarray
    terminated: bool


class ReplayBuffer:
    """The last ``capacity`` transitions of a learner, as arrays.

    Attributes
    ----------
    states, next_states : ndarray, shape (capacity, N), float64
    actions : ndarray, shape (capacity,), int64
    rewards : ndarray, shape (capacity,), float64
    terminated : ndarray, shape (capacity,), bool
    size : transitions held (at most ``capacity``); the newest is at ``(cursor - 1) % capacity``.
    """

    def __init__(self, capacity: int, dimensions: int) -> None:
        if capacity < 1 or dimensions < 1:
            raise FuzzyQError(f"a replay buffer needs capacity >= 1 and N >= 1, got {capacity}, {dimensions}")
        self.states = np.zeros((capacity, dimensions))
        self.next_states = np.zeros((capacity, dimensions))
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity)
        self.terminated = np.zeros(capacity, dtype=bool)
        self.capacity, self.size, self.cursor = capacity, 0, 0

    def add(self, state: np.ndarray, action: int, reward: float, next_state: np.ndarray, terminated: bool) -> None:
        """Store a transition over the oldest one when full."""
        i = self.cursor
        self.states[i], self.next_states[i] = state, next_state
        self.actions[i], self.rewards[i], self.terminated[i] = action, reward, terminated
        self.cursor = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` indices drawn uniformly, with replacement, from the held transitions."""
        return rng.integers(self.size, size=count)

    def __getitem__(self, index: int) -> Transition:
        return Transition(self.states[index], int(self.actions[index]), float(self.rewards[index]),
                          self.next_states[index], bool(self.terminated[index]))

"""The unit tier imports no rclpy: a session that collected only unit tests and finds rclpy imported names the
offence (one of the modules collected needs the ros tier). ``trained_learner`` gives the checkpoint tests a learner
with every field of a checkpoint set; ``bearings`` and ``sector_oracle`` give the state and driving tests one set of
goal bearings and one loop oracle of the sector clearances; ``core_grid`` gives the replay and multi-step tests one
small grid on whose cores fuzzy Q-learning is tabular."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import strategies as st

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.core.ruspini import RuspiniPartition


def pytest_collection_finish(session: pytest.Session) -> None:
    if session.items and all(item.get_closest_marker("unit") for item in session.items) and "rclpy" in sys.modules:
        raise pytest.UsageError("rclpy was imported while collecting the unit tier: a test that needs rclpy belongs "
                                "in test/ros or test/e2e")


def trained_learner(seed: int = 0) -> FuzzyQLearner:
    """A learner on an uneven 3 x 4 x 2 rule base with 5 actions after 300 random transitions (10 episodes), with
    per-rule visit counts and Boltzmann exploration, so that a checkpoint of it holds every field."""
    rng = np.random.default_rng(seed)
    partitions = [RuspiniPartition([0.0, 0.4, 1.0]), RuspiniPartition.uniform(-1.0, 1.0, 4), RuspiniPartition([0, 2])]
    rule_base = RuleBase(partitions, RuspiniPartition.uniform(-np.pi, np.pi, 5))
    config = FQLConfig(step_size_schedule="visits", exploration="boltzmann", temperature=0.2, seed=seed)
    learner = FuzzyQLearner(rule_base, config)
    for step in range(300):
        state = rng.uniform([0, -1, 0], [1, 1, 2])
        action = learner.act(state)
        learner.learn(state, action, float(rng.normal()), rng.uniform([0, -1, 0], [1, 1, 2]),
                      terminated=step % 30 == 29)
    return learner


@pytest.fixture(scope="session", name="trained_learner")
def trained_learner_fixture() -> Callable[[int], FuzzyQLearner]:
    """:func:`trained_learner`, called with a seed."""
    return trained_learner


BEARINGS = st.floats(-math.pi, math.pi - 1e-9).filter(lambda b: abs(abs(math.remainder(b, math.pi / 8)) - 1e-9) > 1e-12)
"""Goal bearings, except those within 1e-12 of k·π/8 ± 1e-9, where a ray of a 16-beam ring sits exactly on a sector's
tolerance boundary (edge + 1e-9) and whether it counts is decided by rounding (the oracle's, and differently after a
rotation): no implementation can match both there. Rays exactly on the edges (bearing k·π/8) stay in."""


@pytest.fixture(scope="session")
def bearings() -> st.SearchStrategy[float]:
    """:data:`BEARINGS`, drawn with ``data.draw`` inside a hypothesis test (so that no test module imports it from
    another)."""
    return BEARINGS


def sector_oracle(ranges: np.ndarray, angles: np.ndarray, bearing: float, sectors: int, radius: float) -> list[float]:
    """Per sector, the smallest range among the rays within pi/S of its centre, less ``radius`` (loops and math only:
    the reference the vectorised sector functions are checked against)."""
    out = []
    for j in range(sectors):
        centre = bearing + 2 * math.pi * j / sectors
        inside = []
        for r, a in zip(ranges, angles, strict=True):
            difference = math.remainder(a - centre, 2 * math.pi)
            if abs(difference) <= math.pi / sectors + 1e-9:
                inside.append(r)
        out.append(max(min(inside) - radius, 0.0))
    return out


@pytest.fixture(scope="session", name="sector_oracle")
def sector_oracle_fixture() -> Callable[[np.ndarray, np.ndarray, float, int, float], list[float]]:
    """:func:`sector_oracle`."""
    return sector_oracle


@dataclass(frozen=True)
class CoreGrid:
    """Two state dimensions of 4 and 3 uneven Ruspini sets and 3 actions on [0, 1]: at the core of a cell
    (:meth:`core`) a state fires that one rule, so fuzzy Q-learning over cores is tabular Q-learning over the 12
    cells (the independent oracle of the replay and multi-step tests)."""

    centres: tuple[tuple[float, ...], ...] = ((0.0, 0.3, 1.0, 1.2), (-1.0, 0.5, 2.0))
    actions: int = 3

    @property
    def cells(self) -> int:
        return math.prod(len(c) for c in self.centres)

    def rule_base(self, rng: np.random.Generator | None = None) -> RuleBase:
        """The grid's rule base, with standard normal consequents drawn from ``rng`` (zeros without one)."""
        shape = (*(len(c) for c in self.centres), self.actions)
        return RuleBase([RuspiniPartition(c) for c in self.centres], RuspiniPartition.uniform(0.0, 1.0, self.actions),
                        None if rng is None else rng.normal(size=shape))

    def core(self, cell: int) -> np.ndarray:
        """The state (2,) at the cores of cell ``cell`` (row-major over the two dimensions)."""
        index = np.unravel_index(cell, tuple(len(c) for c in self.centres))
        return np.array([centres[i] for centres, i in zip(self.centres, index, strict=True)])


@pytest.fixture(scope="session")
def core_grid() -> CoreGrid:
    """:class:`CoreGrid`."""
    return CoreGrid()

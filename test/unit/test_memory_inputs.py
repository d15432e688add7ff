"""The episode-memory inputs of the ``memory`` design (progress deficit δ, follow side σ): hand-computed episodes,
the policy node's driving policy building them from odometry and the goal exactly as the lockstep learner does,
and the design kept by a checkpoint."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fuzzy_q_ros.core.checkpoint import save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.designs import DESIGNS, RECIPES
from fuzzy_q_ros.navigation.driving import DriveSettings, DrivingPolicy, RangeScan
from fuzzy_q_ros.navigation.state import StateBuilder, StateDesign
from fuzzy_q_ros.navigation.trained_task import design_of
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
from sim_node.world import World, WorldConfig

MEMORY = DESIGNS["memory"]
STRAIGHT, LEFT, RIGHT, AWAY = 8, 12, 4, 0
"""Actions of the 16 goal-relative headings -π + 2πu/16: 0 rad, +π/2 (left of the goal), -π/2 (right), -π."""
CLEAR = np.full(MEMORY.sectors, 1.5)


def memory_of(state: np.ndarray) -> tuple[float, float]:
    """(δ, σ): the last two dimensions of a memory-design state."""
    return float(state[-2]), float(state[-1])


def test_a_hand_computed_episode() -> None:
    """Goal distances and commands of a made-up episode, δ and σ worked out by hand: δ is the distance over the best
    so far; σ takes the side of the command that led to the first state losing ground, is held while ground is lost
    and forgotten once the best distance is reached again; heading away from the goal names no side; a new episode
    forgets both."""
    builder = StateBuilder(MEMORY)
    builder.reset()
    episode = [  # (goal distance, expected δ, expected σ, the command after the state)
        (5.0, 0.0, 0.0, STRAIGHT),
        (4.75, 0.0, 0.0, LEFT),
        (4.8, 0.05, 1.0, RIGHT),    # lost ground after heading left: following with the goal on the right
        (4.9, 0.15, 1.0, STRAIGHT),  # held: the side of the run's first state
        (4.75, 0.0, 0.0, AWAY),      # back at the best distance: the leave condition, side forgotten
        (4.9, 0.15, 0.0, RIGHT),     # lost ground heading away from the goal: no side yet
        (5.0, 0.25, -1.0, LEFT),     # the first command of the run that headed to a side: right
        (4.5, 0.0, 0.0, STRAIGHT),   # a new best
        (4.6, 0.1, 0.0, LEFT),       # lost ground heading straight at the goal (pushed back): no side
    ]
    for distance, deficit, side, action in episode:
        state = builder.state_of(CLEAR, 0.3, distance)
        assert memory_of(state) == pytest.approx((deficit, side), abs=1e-12)
        assert state[MEMORY.sectors] == distance
        builder.command(action, 0.3)
    builder.reset()
    assert memory_of(builder.state_of(CLEAR, -1.0, 7.0)) == (0.0, 0.0)
    assert memory_of(builder.state_of(CLEAR, -1.0, 7.5)) == pytest.approx((0.5, 0.0))


def test_the_modes_and_their_order() -> None:
    """Sectors, goal distance, memory heading, δ, σ; each of progress and side on its own; the named designs'
    recipes hold the new modes at full rank; the progress design's partitions are recognised as it."""
    assert MEMORY.n_dimensions == 12
    assert [p.size for p in MEMORY.partitions()] == [3] * 8 + [4, 5, 3, 3]
    assert MEMORY.partitions()[-2] == RuspiniPartition(MEMORY.progress_centres)
    assert MEMORY.partitions()[-1] == RuspiniPartition(MEMORY.side_centres)
    progress_only = StateDesign(progress=True, memory=False)
    builder = StateBuilder(progress_only)
    builder.reset()
    assert builder.state_of(CLEAR, 0.0, 2.0)[-1] == 0.0
    builder.command(LEFT, 0.0)
    assert builder.state_of(CLEAR, 0.0, 2.5)[-1] == pytest.approx(0.5)
    assert RECIPES["memory"].ranks[-3:] == (3, 3, 6) and RECIPES["progress"].ranks[-2:] == (3, 6)
    progress = DESIGNS["progress"]
    assert progress == StateDesign(progress=True) and progress.n_dimensions == 11
    assert design_of(ReducedValueFunction.from_scratch(progress.partitions(), RuspiniPartition(progress.action_angles),
                                                       RECIPES["progress"].ranks)) == progress
    with pytest.raises(FuzzyQError, match=r"StateDesign\.side must be a bool"):
        StateDesign(side=1)
    with pytest.raises(FuzzyQError, match=r"StateDesign\.progress_centres"):
        StateDesign(progress_centres=(0.0, 0.0))


def random_memory_learner(seed: int = 4) -> FuzzyQLearner:
    """A reduced value function of the memory design at its recipe's ranks with a random core."""
    vf = ReducedValueFunction.from_scratch(MEMORY.partitions(), RuspiniPartition(MEMORY.action_angles),
                                           RECIPES["memory"].ranks)
    vf.core[...] = np.random.default_rng(seed).normal(size=vf.core.shape)
    return FuzzyQLearner(vf, FQLConfig(seed=seed))


def test_the_driving_policy_builds_the_memory_from_odometry_and_goal_as_the_learner_does() -> None:
    """Differential: the simulator's corridor episodes given to the policy node's driving policy as a scan, an
    odometry pose and a goal pose (a new goal per episode), and to the lockstep learner's greedy agent as its
    decoded observation; same random rule base: the same state (δ and σ included) and command at every step, and
    the episodes lose ground on both sides."""
    learner = random_memory_learner()
    agent = NavigationAgent(learner, MEMORY, learn=False)
    policy = DrivingPolicy(DriveSettings(checkpoint="in memory"), StateDesign(), learner=learner)
    assert policy.design == MEMORY, "the checkpoint's partitions give the memory design"
    config = WorldConfig(layout="corridor")
    sides: set[float] = set()
    with World(config) as world:
        for seed in range(6):
            obs = world.reset(seed)
            policy.set_goal(*world.goal)
            expected = agent.start(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance)
            for _ in range(80):
                scan = RangeScan(obs.ranges.astype(float), np.ones(config.num_rays, dtype=bool), -math.pi,
                                 2 * math.pi / config.num_rays)
                decision = policy.decide(scan, PlanarPose(*obs.pose))
                np.testing.assert_allclose(decision.state, agent.state, atol=1e-9)
                assert decision.command == pytest.approx(expected, abs=1e-9)
                sides.add(float(decision.state[-1]))
                obs, _, terminated, truncated, _ = world.step(decision.command)
                if terminated or truncated:
                    break
                expected = agent.step(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance, reward=0.0,
                                      terminated=False, truncated=False)
    assert sides == {-1.0, 0.0, 1.0}, "the episodes follow obstacles on both sides"


def test_a_checkpoint_keeps_the_memory_design(tmp_path: Path) -> None:
    """A saved memory-design learner loads with its design: the driving policy takes δ and σ from the checkpoint
    (every design parameter at its default), and its partitions are inferred as the named design's."""
    learner = random_memory_learner(1)
    path = save_learner(tmp_path / "memory.npz", learner, {"robot": "omni", "design": "memory"})
    policy = DrivingPolicy(DriveSettings(checkpoint=str(path)), StateDesign())
    assert policy.design == MEMORY
    assert design_of(learner.value_function) == MEMORY
    np.testing.assert_allclose(policy.learner.value_function.core, learner.value_function.core)

"""The peers' view of the task: the features wrapper gives exactly the fuzzy learner's state and commands, the
robot-frame headings are the ones named, and an evaluation reset reaches the same world as the fuzzy evaluation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzy_q_ros.experiments.peers import HEADINGS, environment
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.state import StateBuilder, StateDesign
from fuzzy_q_ros.navigation.training import run_episode
from sim_node.world import World
from sim_node.world_config import WorldConfig

WORLD = WorldConfig()


def test_features_are_the_fuzzy_state_and_discrete_actions_its_commands() -> None:
    env = environment("features", "dqn", WORLD, seed=3)
    builder = StateBuilder(StateDesign())
    with World(WORLD) as world:
        for episode in range(3):
            features, _ = env.reset(options={"episode_seed": 10**6 + episode})
            obs = world.reset(10**6 + episode)
            builder.reset()
            actions = np.random.default_rng(episode).integers(StateDesign().actions, size=30)
            for action in actions:
                state = builder.state(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance)
                np.testing.assert_allclose(features, state, rtol=1e-6, atol=1e-6)
                command = builder.command(int(action), obs.goal_bearing)
                obs, _, terminated, truncated, _ = world.step(command)
                features, _, env_terminated, env_truncated, _ = env.step(action)
                assert (terminated, truncated) == (env_terminated, env_truncated)
                if terminated or truncated:
                    break
    env.close()


def test_straight_heading_reaches_what_the_straight_policy_reaches() -> None:
    """Action U/2 on the features is 'straight to the goal': the same outcomes as the straight baseline."""
    design = StateDesign()
    env = environment("features", "dqn", WORLD, seed=0)
    agent = NavigationAgent(None, design, learn=False, policy="straight")
    with World(WORLD) as world:
        for episode in range(5):
            env.reset(options={"episode_seed": 5 * 10**6 + episode})
            while True:
                _, _, terminated, truncated, info = env.step(design.actions // 2)
                if terminated or truncated:
                    break
            assert info["outcome"] == run_episode(world, agent, 5 * 10**6 + episode).outcome
    env.close()


def test_raw_dqn_headings_and_continuous_goal_frame() -> None:
    raw = environment("raw", "dqn", WORLD, seed=1)
    assert raw.action_space.n == HEADINGS
    np.testing.assert_allclose(raw.action(HEADINGS // 2), [1.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(raw.action(HEADINGS // 4), [0.0, -1.0], atol=1e-7)
    continuous = environment("features", "td3", WORLD, seed=1)
    continuous.reset(options={"episode_seed": 7})
    bearing = continuous._bearing
    continuous.step(np.array([1.0, 0.0], dtype=np.float32))
    assert continuous.builder.previous_heading == pytest.approx(bearing), "(1, 0) is straight at the goal"
    assert math.isclose(float(np.abs(raw.observation_space.low[-2])), math.pi, rel_tol=1e-6)
    raw.close()
    continuous.close()

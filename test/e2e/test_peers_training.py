"""Each SB3 peer trains on the navigation task and is evaluated on the held-out worlds (the ``bench`` extra), with
the hyper-parameters a sweep sets."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from fuzzy_q_ros.experiments.peer_settings import hyper_parameters
from fuzzy_q_ros.experiments.peers import _model
from fuzzy_q_ros.experiments.trial import Trial, run_trial
from fuzzy_q_ros.navigation.state import StateDesign
from sim_node.world_config import WorldConfig

pytestmark = [pytest.mark.bench, pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None, reason=(
    "the peers need the bench extra (SB3 and CPU torch): `make test-extras`"))]


@pytest.mark.parametrize("peer", ["dqn", "ppo", "td3"])
def test_each_peer_trains_and_is_evaluated_on_the_held_out_worlds(peer: str) -> None:
    result = run_trial(Trial(learner=peer, steps=1000, eval_episodes=3, seed=0))
    assert result.learned_steps >= 1000 and result.stored_parameters > 0
    assert result.success_rate + result.collision_rate + result.timeout_rate == pytest.approx(1.0)


def test_a_wall_clock_budget_stops_a_peer_on_the_trial_process_cpu_time() -> None:
    """DQN checks the budget at every environment step and its updates are small, so it overruns by little (PPO
    checks it only while collecting a rollout: one update of its 2,048-step rollout, about a second of CPU here, may
    come after the budget)."""
    budget = 4.0
    result = run_trial(Trial(learner="dqn", steps=10**7, wall_seconds=budget, eval_episodes=1, seed=0))
    assert 0 < result.learned_steps < 10**7, "the budget, not the step count, ended the training"
    assert budget / 2 <= result.train_cpu_seconds <= budget + 1, "calibration and training share the budget"
    assert result.train_cpu_seconds <= result.train_seconds * 1.5, "one torch thread: CPU time tracks wall time"


def test_sweep_hyper_parameters_reach_the_peer() -> None:
    """DQN's hidden layers set by the sweep give its Q-network and target network exactly that many weights; TD3
    gets the other noise process with the standard deviation set."""
    from stable_baselines3.common.noise import NormalActionNoise

    design = StateDesign()
    inputs, actions = design.n_dimensions, design.actions
    dqn = run_trial(Trial(learner="dqn", steps=300, eval_episodes=1, seed=0,
                          hyper={"net_arch": [7, 5], "learning_starts": 100, "buffer_size": 1000}))
    one_network = (inputs * 7 + 7) + (7 * 5 + 5) + (5 * actions + actions)
    assert dqn.stored_parameters == 2 * one_network
    settings = hyper_parameters("td3", {"noise": "normal", "noise_std": 0.2})
    model, env = _model("td3", settings, "features", WorldConfig(), seed=0)
    assert isinstance(model.action_noise, NormalActionNoise) and np.allclose(model.action_noise._sigma, 0.2)
    env.close()

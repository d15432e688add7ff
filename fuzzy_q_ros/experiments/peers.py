"""Peers on the same task: Stable-Baselines3 DQN, PPO and TD3 on ``FuzzyQNav-v0``, on the raw observation or on the
features the fuzzy learner sees, trained to a step or wall-clock budget and evaluated greedily on the same held-out
seeds as the fuzzy learners (the ``bench`` extra: SB3 and CPU torch).

Observations and actions:

* ``raw``: the env's observation (the K ray distances, the goal bearing and distance, robot frame). PPO and TD3 act
  in the env's continuous space (the robot-frame velocity over ``max_speed``); DQN picks one of ``HEADINGS``
  robot-frame headings at full speed.
* ``features``: the fuzzy learner's state (:class:`~fuzzy_q_ros.navigation.state.StateBuilder`: S goal-aligned
  sector clearances, the goal distance, the previous heading relative to the goal). DQN picks one of the fuzzy
  learner's U goal-relative headings; PPO and TD3 give a velocity in the goal's frame (rotated by the goal bearing).

Hyper-parameters: RL Baselines3 Zoo (``hyperparams/{dqn,ppo,td3}.yml``), the entries of its closest tasks — a
low-dimensional vector observation, a shaped reward and terminal success / crash: ``LunarLander-v2`` for DQN,
``LunarLanderContinuous-v2`` for PPO and TD3 — with this task's step budget
(:data:`~fuzzy_q_ros.experiments.peer_settings.ZOO`), and a sweep's overrides.
"""

from __future__ import annotations

import math
import os
import socket
import time
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.experiments.peer_settings import NOISES, hyper_parameters
from fuzzy_q_ros.navigation.defaults import CURVE_EVERY, OBSERVATIONS, ROLLING_WINDOW
from fuzzy_q_ros.navigation.state import StateBuilder, StateDesign
from sim_node.env import FuzzyQNavEnv
from sim_node.world_config import WorldConfig

HEADINGS = 16
"""Robot-frame headings of DQN on the raw observation (as many as the fuzzy learner's actions)."""
CALIBRATION_STEPS = 2000
"""Steps a wall-clock run first times to learn its rate."""
budget_clock = time.process_time
"""The clock a wall-clock budget is counted on: the trial process's CPU time (all its threads; torch has one). On a
dedicated core it equals the wall time; on a shared machine it keeps a peer's budget from shrinking with whatever
else runs there."""


def environment(observation: str, peer: str, world: WorldConfig, seed: int) -> gymnasium.Env:
    """``FuzzyQNav-v0`` on ``world`` wrapped for ``peer`` on ``observation`` (module docstring), seeded."""
    if observation not in OBSERVATIONS:
        raise FuzzyQError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")
    env: gymnasium.Env = FuzzyQNavEnv(world)
    if observation == "features":
        design = StateDesign(robot_radius=world.robot_radius, max_speed=world.max_speed)
        env = Features(env, design, discrete=peer == "dqn")
    elif peer == "dqn":
        env = RobotHeadings(env)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


class RobotHeadings(gymnasium.ActionWrapper):
    """Discrete(:data:`HEADINGS`) robot-frame headings at full speed over the env's continuous action."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.action_space = gymnasium.spaces.Discrete(HEADINGS)
        angles = -math.pi + 2 * math.pi * np.arange(HEADINGS) / HEADINGS
        self._directions = np.stack([np.cos(angles), np.sin(angles)], axis=1).astype(np.float32)

    def action(self, action: int) -> np.ndarray:
        return self._directions[int(action)]


class Features(gymnasium.Wrapper):
    """The fuzzy learner's state (N,) as the observation; goal-relative actions: one of its U headings
    (``discrete``) or a velocity in the goal's frame over ``max_speed``."""

    def __init__(self, env: gymnasium.Env, design: StateDesign, *, discrete: bool) -> None:
        super().__init__(env)
        self.design, self.discrete = design, discrete
        self.builder = StateBuilder(design)
        self._angles = np.asarray(env.unwrapped.config.ray_angles, dtype=float)
        self._bearing = 0.0
        low = np.concatenate([np.zeros(design.sectors + 1), [-math.pi] * design.memory]).astype(np.float32)
        high = np.concatenate([np.full(design.sectors + 1, np.inf), [math.pi] * design.memory]).astype(np.float32)
        self.observation_space = gymnasium.spaces.Box(low, high)
        self.action_space = (gymnasium.spaces.Discrete(design.actions) if discrete
                             else gymnasium.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32))

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        vector, info = self.env.reset(**kwargs)
        self.builder.reset()
        return self._state(vector), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self.discrete:
            vx, vy, _ = self.builder.command(int(action), self._bearing)
            velocity = np.array([vx, vy]) / self.design.max_speed
        else:
            c, s = math.cos(self._bearing), math.sin(self._bearing)
            ax, ay = np.asarray(action, dtype=float).reshape(2)
            velocity = np.array([c * ax - s * ay, s * ax + c * ay])
            if ax or ay:
                self.builder.previous_heading = math.atan2(velocity[1], velocity[0])
        vector, reward, terminated, truncated, info = self.env.step(velocity.astype(np.float32))
        return self._state(vector), reward, terminated, truncated, info

    def _state(self, vector: np.ndarray) -> np.ndarray:
        self._bearing = float(vector[-2])
        ranges = np.asarray(vector[:-2], dtype=float)
        return self.builder.state(ranges, self._angles, self._bearing, float(vector[-1])).astype(np.float32)


def train_and_evaluate(peer: str, observation: str, *, seed: int, steps: int, wall_seconds: float,
                       world: WorldConfig, eval_episodes: int, eval_seed: int,
                       hyper: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Train ``peer`` with :func:`hyper_parameters` (``hyper``: overrides of its zoo entry) on ``observation`` for
    ``steps`` environment steps, or, with ``wall_seconds`` > 0, for as many as fit in what is left of that time on
    :data:`budget_clock` after a timing run of :data:`CALIBRATION_STEPS` steps by a throw-away model (so that the
    schedules of the peer, e.g. DQN's exploration, span the run it gets; ``wall_seconds`` after the timing run also
    stops it), then act greedily on the worlds of seeds ``eval_seed + i``; returns the measured fields (the whole
    training curve, which :func:`~fuzzy_q_ros.experiments.trial.run_trial` thins)."""
    settings = hyper_parameters(peer, hyper or {})
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    began = time.perf_counter()
    budget_began = budget_clock()
    if wall_seconds:
        probe, probe_env = _model(peer, settings, observation, world, seed)
        started = budget_clock()
        probe.learn(total_timesteps=CALIBRATION_STEPS)
        rate = probe.num_timesteps / (budget_clock() - started)
        probe_env.close()
        steps = max(CALIBRATION_STEPS, int(rate * (wall_seconds - (budget_clock() - budget_began))))
        began, budget_began = time.perf_counter(), budget_clock()
    model, env = _model(peer, settings, observation, world, seed)
    curve: list[tuple[int, float]] = []
    outcomes: list[bool] = []

    class Budget(BaseCallback):
        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    outcomes.append(info.get("outcome") == "goal")
                    if len(outcomes) % CURVE_EVERY == 0:
                        recent = outcomes[-ROLLING_WINDOW:]
                        curve.append((int(self.num_timesteps), sum(recent) / len(recent)))
            return not (wall_seconds and budget_clock() - budget_began >= wall_seconds)

    model.learn(total_timesteps=steps, callback=Budget())
    train_seconds = time.perf_counter() - began
    train_cpu_seconds = budget_clock() - budget_began
    learned = int(model.num_timesteps)
    env.close()
    evaluation = environment(observation, peer, world, seed)
    results = []
    for i in range(eval_episodes):
        vector, _ = evaluation.reset(options={"episode_seed": eval_seed + i})
        while True:
            action, _ = model.predict(vector, deterministic=True)
            vector, _, terminated, truncated, info = evaluation.step(action)
            if terminated or truncated:
                results.append(info["outcome"])
                break
    evaluation.close()
    count = len(results)
    stored = sum(p.numel() for p in model.policy.parameters())
    return {"success_rate": results.count("goal") / count, "collision_rate": results.count("collision") / count,
            "timeout_rate": results.count("timeout") / count, "stored_parameters": int(stored),
            "learned_steps": learned, "episodes": len(outcomes), "train_seconds": train_seconds,
            "train_cpu_seconds": train_cpu_seconds,
            "seconds": time.perf_counter() - began, "curve": curve,
            "host": socket.gethostname(), "worker_pid": os.getpid()}


def _model(peer: str, settings: Mapping[str, Any], observation: str, world: WorldConfig,
           seed: int) -> tuple[Any, Any]:
    """The SB3 model of ``peer`` with its hyper-parameters ``settings``, and its (vectorised) training env."""
    from stable_baselines3 import DQN, PPO, TD3
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv

    kwargs = dict(settings)
    common: dict[str, Any] = {"seed": seed, "device": "cpu"}
    if "net_arch" in kwargs:
        common["policy_kwargs"] = {"net_arch": kwargs.pop("net_arch")}
    if peer == "ppo":
        envs = DummyVecEnv([lambda i=i: environment(observation, peer, world, seed + 7919 * i)
                            for i in range(kwargs.pop("n_envs"))])
        return PPO("MlpPolicy", envs, **common, **kwargs), envs
    env = environment(observation, peer, world, seed)
    if peer == "dqn":
        return DQN("MlpPolicy", env, **common, **kwargs), env
    std = kwargs.pop("noise_std")
    process = dict(zip(NOISES, (OrnsteinUhlenbeckActionNoise, NormalActionNoise), strict=True))[kwargs.pop("noise")]
    return TD3("MlpPolicy", env, action_noise=process(np.zeros(2), std * np.ones(2)), **common, **kwargs), env

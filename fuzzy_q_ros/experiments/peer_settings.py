"""The peers' hyper-parameters: RL Baselines3 Zoo entries and the overrides a sweep may set, checked before any trial
runs (no SB3, torch or gymnasium needed: a fuzzy-only sweep imports this through its trials)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import PEERS

ZOO: dict[str, dict[str, Any]] = {
    "dqn": {"learning_rate": 8.8e-4, "batch_size": 32, "buffer_size": 1_000_000, "learning_starts": 0,
            "gamma": 0.99, "target_update_interval": 10_000, "train_freq": 16, "gradient_steps": -1,
            "exploration_fraction": 0.2, "exploration_final_eps": 0.1, "net_arch": [256, 256]},
    "ppo": {"n_envs": 16, "n_steps": 1024, "batch_size": 64, "gae_lambda": 0.98, "gamma": 0.999, "n_epochs": 4,
            "ent_coef": 0.01},
    "td3": {"batch_size": 256, "learning_starts": 1000, "noise": "ornstein-uhlenbeck", "noise_std": 0.1},
}
"""RL Baselines3 Zoo hyper-parameters (:mod:`fuzzy_q_ros.experiments.peers`); ``net_arch``, ``n_envs`` and the
noise are applied as the zoo applies them."""
NOISES = ("ornstein-uhlenbeck", "normal")
"""TD3's exploration noise processes (the zoo's ``noise_type``), of standard deviation ``noise_std``."""
HYPER_BOUNDS: dict[str, tuple[type, float, float]] = {
    "learning_rate": (float, 1e-7, 1.0), "batch_size": (int, 1, 10**6), "buffer_size": (int, 1, 10**7),
    "learning_starts": (int, 0, 10**9), "gamma": (float, 0.0, 1.0), "target_update_interval": (int, 1, 10**9),
    "train_freq": (int, 1, 10**9), "gradient_steps": (int, -1, 10**6), "exploration_fraction": (float, 0.0, 1.0),
    "exploration_final_eps": (float, 0.0, 1.0), "net_arch": (int, 1, 4096), "n_envs": (int, 1, 256),
    "n_steps": (int, 1, 10**6), "gae_lambda": (float, 0.0, 1.0), "n_epochs": (int, 1, 1000),
    "ent_coef": (float, 0.0, 1.0), "noise_std": (float, 0.0, 10.0)}
"""Type and inclusive bounds of every numeric tunable hyper-parameter (``net_arch``: of each layer width; a replay
buffer of at most 10^7 transitions fits a worker's memory); ``gradient_steps`` is -1 (as many as steps) or >= 1,
``noise`` one of :data:`NOISES`."""
TUNABLE: dict[str, tuple[str, ...]] = {peer: tuple(sorted(set(entry) | {"learning_rate", "gamma", "net_arch"}))
                                       for peer, entry in ZOO.items()}
"""The hyper-parameters a sweep may set per peer (``hyper.<key>``): its zoo entry's, and the learning rate, the
discount and the hidden layers (SB3's defaults where the zoo sets none)."""


def hyper_parameters(peer: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """:data:`ZOO` of ``peer`` with :func:`checked_overrides`."""
    return {**ZOO[peer], **checked_overrides(peer, overrides)}


def checked_overrides(peer: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``overrides`` of ``peer``'s zoo entry (a sweep's ``hyper.<key>``, keys of :data:`TUNABLE`), each checked
    against :data:`HYPER_BOUNDS` and typed (an integral float from YAML becomes an int); raises
    :class:`FuzzyQError` naming the first fault, also for a PPO rollout SB3 cannot split into batches."""
    if peer not in PEERS:
        raise FuzzyQError(f"peer must be one of {PEERS}, got {peer!r}")
    unknown = sorted(set(overrides) - set(TUNABLE[peer]))
    if unknown:
        raise FuzzyQError(f"unknown {peer} hyper-parameter(s) {unknown}; expected some of {list(TUNABLE[peer])}")
    checked = {}
    for name, value in overrides.items():
        if name == "noise":
            if value not in NOISES:
                raise FuzzyQError(f"hyper.noise must be one of {NOISES}, got {value!r}")
            checked[name] = value
            continue
        kind, low, high = HYPER_BOUNDS[name]
        listed = name == "net_arch" and isinstance(value, Sequence) and not isinstance(value, str) and value
        values = list(value) if listed else [value]
        if ((name == "net_arch") != bool(listed) or not all(_within(v, kind, low, high) for v in values)
                or (name == "gradient_steps" and value == 0)):
            what = "a list of integers" if name == "net_arch" else "an integer" if kind is int else "a number"
            raise FuzzyQError(f"hyper.{name} of {peer} must be {what} in [{low:g}, {high:g}], got {value!r}")
        checked[name] = [kind(v) for v in values] if listed else kind(value)
    if peer == "ppo":
        merged = {**ZOO[peer], **checked}
        if merged["batch_size"] < 2 or merged["n_steps"] * merged["n_envs"] < 2:
            raise FuzzyQError(f"ppo needs batch_size >= 2 and n_steps * n_envs >= 2, got batch_size "
                              f"{merged['batch_size']}, n_steps {merged['n_steps']}, n_envs {merged['n_envs']}")
    return checked


def _within(value: object, kind: type, low: float, high: float) -> bool:
    """Whether ``value`` is a finite number in [low, high], integral when ``kind`` is int."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return False
    return math.isfinite(value) and (kind is float or float(value).is_integer()) and low <= value <= high

"""`fuzzy_q bench step`: µs per fuzzy Q-learning step (eq. 6 at s and s' + the eq. 7 update), sparse vs dense.

Rule bases of N = 9 state dimensions × 3 or 5 Ruspini sets × U = 8 actions (157,464 and 15,625,000 consequents).
A step is ``FuzzyQLearner.learn(s, u, g, s')`` on random states spread over the whole grid (the worst case for
caches). Two sparse figures are reported: ``chain`` feeds each step's s' in as the next step's s, as a training loop
does, so the firing of s is the one computed for the previous s'; ``independent`` draws a fresh s every step (two
full firings per step). The dense step evaluates the tensor-product form at s and s' and adds the outer-product
update to every consequent: O(∏ I_n · U), so it is measured at 3 sets only. Medians over repeated blocks.

Beside them, in the same run, the world's step with 16 rays (:func:`fuzzy_q_ros.benchmarks.world.world_steps_per_s`,
the sim's side of a training step): ``step_over_world_ratio`` is the sparse step at 3 sets over it, how much of a
training step's compute the learning takes beside the simulation.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.inference import dense_firing_strengths, dense_q_values
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.core.ruspini import RuspiniPartition

NAME = "step"
TARGETS = {"sparse_step_us_n9_s3": "<= 50", "sparse_step_us_n9_s5": "<= 50", "step_over_world_ratio": "<= 0.5"}
WORLD_RAYS = 16
DIMENSIONS = 9
ACTIONS = 8
TIMED_CONFIG = FQLConfig(step_size=0.2, step_size_schedule="constant")
"""The step timed: eq. 7 with a constant α (no per-rule visit counts), as the committed figures were measured."""


def rule_base(sets: int) -> RuleBase:
    """N = 9 dimensions of ``sets`` uniform sets on [0, 1], 8 headings, small random consequents."""
    partitions = [RuspiniPartition.uniform(0.0, 1.0, sets)] * DIMENSIONS
    base = RuleBase(partitions, RuspiniPartition.uniform(-np.pi, 0.75 * np.pi, ACTIONS))
    base.q[...] = np.random.default_rng(sets).normal(scale=0.1, size=base.shape)
    return base


def per_step_us(step, n_steps: int, blocks: int) -> list[float]:
    """Per-step µs of each of ``blocks`` timed blocks of ``n_steps`` calls ``step(k)`` (after one warm-up block)."""
    times = []
    for block in range(blocks + 1):
        start = time.perf_counter()
        for k in range(n_steps):
            step(k)
        if block:
            times.append((time.perf_counter() - start) / n_steps * 1e6)
    return times


def sparse_times(sets: int, n_steps: int, blocks: int, chain: bool) -> list[float]:
    """µs per ``FuzzyQLearner.learn`` on a rule base with ``sets`` sets per dimension."""
    learner = FuzzyQLearner(rule_base(sets), TIMED_CONFIG)
    rng = np.random.default_rng(0)
    states = rng.random((2 * n_steps + 1, DIMENSIONS))
    actions = rng.integers(ACTIONS, size=n_steps)
    rewards = rng.normal(size=n_steps)

    def step(k: int) -> None:
        s, s_next = (states[k], states[k + 1]) if chain else (states[2 * k], states[2 * k + 1])
        learner.learn(s, int(actions[k]), float(rewards[k]), s_next, terminated=False)

    return per_step_us(step, n_steps, blocks)


def dense_times(sets: int, n_steps: int, blocks: int) -> list[float]:
    """µs per dense step: tensor-product eq. 6 at s and s', eq. 7 applied to all ∏ I_n rules of the action."""
    base = rule_base(sets)
    q, antecedents, config = base.q, base.antecedents, TIMED_CONFIG
    rng = np.random.default_rng(0)
    states = rng.random((2 * n_steps, DIMENSIONS))
    actions = rng.integers(ACTIONS, size=n_steps)

    def step(k: int) -> None:
        memberships = antecedents.memberships(states[2 * k])
        target = 0.1 + config.discount * dense_q_values(q, antecedents.memberships(states[2 * k + 1])).max()
        td_error = target - dense_q_values(q, memberships)[actions[k]]
        q[..., actions[k]] += config.step_size * td_error * dense_firing_strengths(memberships)

    return per_step_us(step, n_steps, blocks)


def run(quick: bool) -> dict:
    from fuzzy_q_ros.benchmarks.world import world_steps_per_s

    n_steps, blocks = (300, 5) if quick else (2000, 9)
    world_step_us = 1e6 / world_steps_per_s(WORLD_RAYS, n_steps, blocks)["steps_per_s"]
    series = {
        "sparse_chain_s3": sparse_times(3, n_steps, blocks, chain=True),
        "sparse_chain_s5": sparse_times(5, n_steps, blocks, chain=True),
        "sparse_independent_s3": sparse_times(3, n_steps, blocks, chain=False),
        "sparse_independent_s5": sparse_times(5, n_steps, blocks, chain=False),
        "dense_s3": dense_times(3, max(n_steps // 20, 20), blocks),
    }
    medians = {name: float(np.median(values)) for name, values in series.items()}
    metrics = {
        "sparse_step_us_n9_s3": medians["sparse_chain_s3"],
        "sparse_step_us_n9_s5": medians["sparse_chain_s5"],
        "dense_step_us_n9_s3": medians["dense_s3"],
        "sparse_independent_step_us_n9_s3": medians["sparse_independent_s3"],
        "sparse_independent_step_us_n9_s5": medians["sparse_independent_s5"],
        "dense_over_sparse_n9_s3": medians["dense_s3"] / medians["sparse_chain_s3"],
        "sparse_s5_over_s3": medians["sparse_chain_s5"] / medians["sparse_chain_s3"],
        "world_step_us_k16": world_step_us,
        "step_over_world_ratio": medians["sparse_chain_s3"] / world_step_us,
    }
    data = {"block_us": series, "dimensions": DIMENSIONS, "actions": ACTIONS, "steps_per_block": n_steps,
            "consequents": {"s3": 3**DIMENSIONS * ACTIONS, "s5": 5**DIMENSIONS * ACTIONS}}
    return {"metrics": metrics, "data": data}


def plot(result: dict, out_dir: Path) -> list[Path]:
    """Bar chart of median µs per step (log scale) with the 50 µs target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = result["data"]["block_us"]
    names = list(series)
    medians = [float(np.median(series[name])) for name in names]
    figure, axis = plt.subplots(figsize=(7, 4))
    bars = axis.bar(names, medians, color=["C0", "C0", "C1", "C1", "C3"])
    axis.bar_label(bars, labels=[f"{m:.0f}" for m in medians])
    axis.axhline(50.0, color="k", linestyle="--", label="target 50 µs (sparse)")
    axis.set_yscale("log")
    axis.set_ylabel("µs per learning step (median)")
    axis.set_title("Fuzzy Q-learning step, N = 9 dims, U = 8 actions, 3 or 5 sets per dim")
    axis.tick_params(axis="x", labelrotation=20)
    axis.legend()
    figure.tight_layout()
    path = Path(out_dir) / "step.png"
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return [path]

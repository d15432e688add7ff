"""The one home of every default of the navigation task, its training runs and its adapters.

The nodes declare their parameters from these values (:mod:`fuzzy_q_ros.navigation.lifecycle` for the learner,
:class:`sim_node.world.WorldConfig` for the world), the CLI takes its option defaults from here, and a test checks
``config/*.yaml`` against the declarations, so a default has one source and cannot drift. The facts the simulator
shares with the learner (robots, layouts, beams, sizes and speeds) are :mod:`fuzzy_q_ros.task`, below both.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple, Protocol

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.task import OBSTACLE_COUNT

DEFAULT_STEPS = 300_000
"""The default step budget of a training run (``fuzzy_q train``, :class:`~.training.TrainConfig`) and the run
length the learner node's exploration schedule is set for."""
EVAL_SEED = 10**6
"""First evaluation episode seed: evaluation episode i runs on the world of seed ``EVAL_SEED + i``, far from the
63-bit training episode seeds (:mod:`fuzzy_q_ros.navigation.training`)."""
EVAL_EPISODES = 500
"""Episodes of ``fuzzy_q eval``."""


class EvalWorld(NamedTuple):
    """A world a trained policy is evaluated on: a layout (:data:`~fuzzy_q_ros.task.LAYOUTS`) and, for ``random``,
    its obstacle count."""

    layout: str
    obstacles: int


EVAL_WORLDS: dict[str, EvalWorld] = {"random6": EvalWorld("random", OBSTACLE_COUNT),
                                     "obstacles10": EvalWorld("random", 10),
                                     "cluttered": EvalWorld("cluttered", OBSTACLE_COUNT),
                                     "corridor": EvalWorld("corridor", OBSTACLE_COUNT)}
"""The named evaluation worlds (metric suffixes): the default random layout, the random layout with 10 obstacles,
``cluttered`` and ``corridor`` (layouts a policy trained on ``random`` never saw)."""
FINAL_EVAL_EPISODES = 200
"""Greedy evaluation episodes after ``fuzzy_q train``."""
DEFAULT_RANKS = (3, 3, 3, 2, 2, 2, 3, 3, 3, 3, 6)
"""Default HOSVD ranks per mode of the default design: sectors 0-2 and 6-7 (towards the goal) at the full 3, the
rear sectors 3-5 at rank 2, goal distance 3 (its set at 0 m never fires: the goal is reached at 0.3 m), memory 3,
action 6 (about 20x fewer stored parameters; docs/decisions)."""
RESIDUAL_SKETCH = 32
"""Columns p of the residual sketches of rank-adaptive learning (:mod:`fuzzy_q_ros.reduced_learning.sketch`): O(Σ I_n p)
per update, where the exact accumulators cost several core-sized products; their norm estimates are within about
15 % at this width (test/unit/test_residual_sketch.py)."""
ADAPTIVE_MAX_PARAMETERS = 500_000
"""The stored-size budget of rank growth (``max_parameters``, with ``growth_threshold`` > 0; 4 MB as float64): about
5x what learning from scratch starts with at :data:`DEFAULT_RANKS` (105,363 parameters on either named design), a
quarter of the default design's full rule base, 2.3·10^4 times fewer than the dense design's."""
ROLLING_WINDOW = 200
"""Episodes of the rolling success, collision and timeout rates."""
CURVE_EVERY = 20
"""An in-process learning-curve point every this many episodes."""
STABILITY_WINDOW = 1000
"""Episodes per point of the success curve that :func:`~.metrics.stability` judges: with fewer, the binomial noise
of one window spreads best and worst by several points with no change in the policy."""
STABILITY_TAIL = 0.2
"""The last fraction of a run's steps over which :func:`~.metrics.stability` takes the lowest success."""
MAX_MINUTES = 9.0
"""The default wall-clock cap of ``fuzzy_q train``, so that `make run` (start-up, training and evaluation) stays
within 10 minutes on a slower machine: the learner stops at the first episode end after it."""
PAIRING_WINDOW = 8
"""Incomplete steps the learner node keeps while it waits for their other messages."""
LATENCY_WINDOW = 1000
"""Steps of the decision-latency percentiles the learner node reports."""
CHECKPOINT_EVERY_EPISODES = 1000
"""Episodes between the learner node's checkpoints (0: only at shutdown)."""
CHECKPOINT_EVERY_SECONDS = 30.0
"""Wall time after which the learner node checkpoints at the next episode end even if ``checkpoint_every_episodes``
is not due, so that a learner killed without warning loses at most this much learning (0: by episodes only)."""
REDUCE_EVERY_EPISODES = 1000
"""Episodes between the learner node's published HOSVD reductions (0: never)."""
CHECKPOINT_FILE = "fuzzy_q_checkpoint.npz"
"""The learner node's checkpoint path when none is given."""
RUN_CHECKPOINT = "checkpoint.npz"
"""The checkpoint a training run writes into its output directory."""
RUN_RECORDING = "fuzzy_q.rrd"
"""The rerun recording of a training run, in its output directory."""
RUN_SUMMARY = "summary.json"
"""The summary of a training run, in its output directory."""
RUN_BAG = "bag"
"""The rosbag2 bag (MCAP) of a training run's topics (``fuzzy_q train --bag``), in its output directory."""

ROBOT_DESIGNS: dict[str, dict[str, Any]] = {
    "omni": {},
    "diff_drive": {"clearance_centres": (0.0, 0.2, 0.8), "distance_centres": (0.0, 0.16, 0.5, 1.6),
                   "memory_centres": tuple(k * math.pi / 4.0 for k in range(-4, 5))},
}
"""The :class:`StateDesign` fields of each robot's design that differ from the defaults (the omni robot's): the
diff_drive robot's clearance and distance centres are the omni ones scaled with its layout
(:data:`~sim_node.world_config.ROBOT_PRESETS`), and its memory dimension (the heading it still turns to, relative to
the goal) has 9 sets 45° apart (docs/decisions/0018-diff-drive-design.md)."""
MODES = ("train", "eval")
"""Learner modes: learn by eq. 7 with exploration, or act greedily without learning."""
RULE_BASES = ("full", "reduced", "reduced_adaptive")
"""The value functions a learner node can act on: the full rule base, its HOSVD reduction (Method 1), or
rank-adaptive learning in the reduced form (§3.2)."""
EVAL_RULE_BASES = RULE_BASES[:2]
"""The rule bases ``fuzzy_q eval`` offers (``fuzzy_q train`` offers every one of :data:`RULE_BASES`)."""
TRIAL_LEARNERS = ("full", "reduced", "scratch")
"""The fuzzy learners of an experiment trial: the trained rule base, its HOSVD (Method 1) at the trial's ranks, or
the reduced form learned from Q̃ = 0 by the default design's recipe (§3.2, ``reduced_adaptive`` from scratch,
:func:`~fuzzy_q_ros.navigation.lifecycle.form_recipe`: the full tensor never held)."""
PEERS = ("dqn", "ppo", "td3")
"""Stable-Baselines3 peers on the same task (:mod:`fuzzy_q_ros.experiments.peers`; the ``bench`` extra)."""
OBSERVATIONS = ("features", "raw")
"""What a peer observes: the fuzzy learner's state, or the env's rays and goal."""
POLICIES = ("learned", "straight")
"""Evaluated policies: the learner's greedy one, or heading straight for the goal (the baseline)."""


class RobotWorld(Protocol):
    """What a robot's state design takes from its world (:class:`sim_node.world_config.WorldConfig` is one)."""

    robot: str
    robot_radius: float
    max_speed: float
    max_yaw_rate: float
    control_period: float


def robot_design(world: RobotWorld, **overrides: Any) -> StateDesign:
    """The state design of ``world``'s robot: its :data:`ROBOT_DESIGNS` entry with the world's robot radius, speed,
    yaw rate and control period; ``overrides`` replace fields."""
    values = {"robot": world.robot, "robot_radius": world.robot_radius, "max_speed": world.max_speed,
              "max_yaw_rate": world.max_yaw_rate, "control_period": world.control_period,
              **ROBOT_DESIGNS[world.robot], **overrides}
    return StateDesign(**values)


def learner_config(steps: int = DEFAULT_STEPS, seed: int = 0, **overrides: Any) -> FQLConfig:
    """:class:`FQLConfig`'s defaults for a run of ``steps`` learning steps: ε falls over the first half of the run;
    ``overrides`` replace fields."""
    return dataclasses.replace(FQLConfig(), epsilon_decay_steps=max(steps // 2, 1), seed=seed, **overrides)

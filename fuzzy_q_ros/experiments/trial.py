"""One experiment trial of the navigation task, in process, and the expansion of a sweep specification into trials.

A :class:`Trial` trains a fuzzy Q-learner in process (:func:`~fuzzy_q_ros.navigation.training.train`: no ROS, so
trials are fast and isolated), optionally reduces the trained rule base by HOSVD (Method 1) to ``ranks``, and
evaluates the result greedily on held-out seeds ``eval_seed + i`` (:func:`~fuzzy_q_ros.navigation.evaluation.
evaluate`), far from the 63-bit training episode seeds. A trial is identified by a hash of its parameters, so a
sweep that is run again knows which trials it has already finished.

A sweep specification (YAML or a mapping) names the parameters of every trial::

    base: {steps: 20000, eval_episodes: 100}      # the parameters every trial shares
    grid: {learner: [full, reduced], obstacles: [6, 8]}   # every combination ...
    points: [{ranks: [2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 6]}, {obstacles: 10}]   # ... and/or points named one by one ...
    samples:                                      # ... and/or random draws, seeded
      count: 4
      seed: 0
      params: {hyper.step_size: {uniform: [0.2, 0.8]}, hyper.discount: {choice: [0.9, 0.95]}}
    seeds: [0, 1, 2]                              # each of the above with every training seed

Parameters: ``learner`` (``full``, ``reduced``, ``scratch``, or a peer: ``dqn``, ``ppo``, ``td3``), ``observation`` and
``wall_seconds`` (peers), ``steps``, ``layout``, ``obstacles``, ``ranks``,
``eval_episodes``, ``eval_seed``, ``eval_worlds`` (named worlds the trained learner is also evaluated on,
:data:`~fuzzy_q_ros.navigation.defaults.EVAL_WORLDS`), ``held_out_every`` (a fuzzy learner's held-out curve),
``refine_every_episodes`` and ``max_parameters`` (``scratch``: the refine step of set insertion and its budget,
docs/decisions/0027-set-insertion.md),
``design_name`` (a named design, :data:`~fuzzy_q_ros.navigation.designs.DESIGNS`), ``design.<field>`` (a
:class:`~fuzzy_q_ros.navigation.state.StateDesign` field over it),
``hyper.<field>`` (an :class:`~fuzzy_q_ros.core.fuzzy_q_learning.FQLConfig` field, over
:func:`~fuzzy_q_ros.navigation.defaults.learner_config`; of a peer, one of
:data:`~fuzzy_q_ros.experiments.peer_settings.TUNABLE` over its RL Baselines3 Zoo entry).
Distributions: ``uniform: [low, high]``, ``log_uniform: [low, high]``, ``integer: [low, high]`` (both included),
``choice: [values]``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import socket
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.threads import one_blas_thread
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.experiments.peer_settings import checked_overrides
from fuzzy_q_ros.navigation.defaults import (
    ADAPTIVE_MAX_PARAMETERS,
    DEFAULT_RANKS,
    DEFAULT_STEPS,
    EVAL_SEED,
    EVAL_WORLDS,
    FINAL_EVAL_EPISODES,
    OBSERVATIONS,
    PEERS,
    TRIAL_LEARNERS,
    learner_config,
)
from fuzzy_q_ros.navigation.designs import DESIGN_NAMES, RECIPES, design_named, full_consequents
from fuzzy_q_ros.navigation.evaluation import EvaluationResult, evaluate, greedy_success
from fuzzy_q_ros.navigation.lifecycle import check_ranks, refuse_unholdable
from fuzzy_q_ros.navigation.metrics import steps_to
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.navigation.training import TrainConfig, train
from fuzzy_q_ros.reduction.hosvd import reduce_rule_base
from fuzzy_q_ros.task import LAYOUTS, OBSTACLE_COUNT
from sim_node.world_config import WorldConfig

LEARNERS = TRIAL_LEARNERS + PEERS
HELD_OUT_EPISODES = 200
"""Held-out worlds of each point of a trial's held-out curve (at most its ``eval_episodes``): ±3 points at 90 %."""
CURVE_POINTS = 50
"""Learning-curve points a result keeps (evenly spaced over the run)."""
TRIAL_CURVE_EVERY = 5
"""Episodes between a fuzzy learner's training-curve points in a trial (finer than the in-process default
:data:`~fuzzy_q_ros.navigation.defaults.CURVE_EVERY`, so that short trials too have a curve)."""
SPEC_KEYS = {"base", "grid", "points", "samples", "seeds"}
MAX_TRIALS = 10_000
"""Trials a sweep specification may expand to, counted before anything is expanded: months of a two-worker sweep
at the default budget; a spec beyond it (a 10-value grid of 12 parameters is 10^12 points) is refused, naming the
count, instead of hanging in the expansion."""
MAX_TRIAL_STEPS = 10**9
"""Largest training budget of one trial (days of one worker at the in-process rate)."""
MAX_EVAL_EPISODES = 10**6
"""Largest greedy evaluation of one trial."""
DISTRIBUTIONS = ("uniform", "log_uniform", "integer", "choice")


@dataclass(frozen=True)
class Trial:
    """The parameters of one trial (module docstring); validated on construction."""

    learner: str = LEARNERS[0]
    seed: int = 0
    """Training seed: world episode seeds and exploration."""
    steps: int = DEFAULT_STEPS
    layout: str = LAYOUTS[0]
    """World layout of training and evaluation."""
    obstacles: int = OBSTACLE_COUNT
    ranks: tuple[int, ...] = ()
    """Ranks (state modes, then the action) of a ``reduced`` learner's HOSVD, or of the reduced form a ``scratch``
    learner learns in (its recipe's other settings kept); () gives the ranks of the named design's recipe
    (:data:`~fuzzy_q_ros.navigation.designs.RECIPES`; :data:`DEFAULT_RANKS` for the default design)."""
    eval_episodes: int = FINAL_EVAL_EPISODES
    eval_seed: int = EVAL_SEED
    observation: str = OBSERVATIONS[0]
    """A peer's observation (a fuzzy learner always sees its state and takes only the default)."""
    wall_seconds: float = 0.0
    """A peer's training wall-clock budget in seconds, which then replaces ``steps`` (0: ``steps``; a fuzzy learner
    takes only 0)."""
    design_name: str = DESIGN_NAMES[0]
    """The named design (:data:`~fuzzy_q_ros.navigation.designs.DESIGNS`) of a fuzzy learner; ``scratch`` learns it
    by its recipe (:func:`~fuzzy_q_ros.navigation.lifecycle.form_recipe`), at ``ranks`` (one per mode of the design).
    Left out of the trial's parameters when ``default``, so that the trials without it keep their ids."""
    design: Mapping[str, Any] = field(default_factory=dict)
    """:class:`StateDesign` fields that differ from the named design (a peer takes none, nor ``ranks``)."""
    hyper: Mapping[str, Any] = field(default_factory=dict)
    """:class:`FQLConfig` fields over :func:`learner_config` (steps, seed); of a peer, its hyper-parameters over its
    zoo entry (:func:`~fuzzy_q_ros.experiments.peer_settings.checked_overrides`)."""
    held_out_every: int = 0
    """A fuzzy learner's held-out learning curve: its greedy success on the first :data:`HELD_OUT_EPISODES` of the
    trial's evaluation worlds every this many learning steps (0: none; left out of the trial's parameters, so that
    the trials without it keep their ids)."""
    eval_worlds: tuple[str, ...] = ()
    """Named worlds (:data:`~fuzzy_q_ros.navigation.defaults.EVAL_WORLDS`) a fuzzy learner is also evaluated on after
    training, each on ``eval_episodes`` worlds from ``eval_seed`` (left out of the parameters when empty)."""
    refine_every_episodes: int = 0
    """``scratch``: the learner's refine step every this many episodes (set insertion at fixed ranks,
    :class:`~fuzzy_q_ros.navigation.lifecycle.LearnerSettings`; 0: never, and left out of the parameters)."""
    max_parameters: int = ADAPTIVE_MAX_PARAMETERS
    """``scratch``: the stored-parameter budget of the refine step and of rank growth (0: none; left out of the
    parameters at its default)."""

    def __post_init__(self) -> None:
        if self.learner not in LEARNERS:
            raise FuzzyQError(f"learner must be one of {LEARNERS}, got {self.learner!r}")
        if self.observation not in OBSERVATIONS:
            raise FuzzyQError(f"observation must be one of {OBSERVATIONS}, got {self.observation!r}")
        if not (isinstance(self.wall_seconds, (int, float)) and math.isfinite(self.wall_seconds)
                and self.wall_seconds >= 0):
            raise FuzzyQError(f"wall_seconds must be a finite number >= 0, got {self.wall_seconds!r}")
        if self.layout not in LAYOUTS:
            raise FuzzyQError(f"layout must be one of {LAYOUTS}, got {self.layout!r}")
        for name in ("seed", "obstacles", "eval_seed", "held_out_every", "refine_every_episodes", "max_parameters"):
            _integer(name, getattr(self, name), 0)
        if self.learner != "scratch" and (self.refine_every_episodes or self.max_parameters != ADAPTIVE_MAX_PARAMETERS):
            raise FuzzyQError(f"learner {self.learner}: refine_every_episodes and max_parameters are a scratch "
                              "learner's")
        for name, most in (("steps", MAX_TRIAL_STEPS), ("eval_episodes", MAX_EVAL_EPISODES)):
            _integer(name, getattr(self, name), 1)
            if getattr(self, name) > most:
                raise FuzzyQError(f"{name} must be <= {most:,}, got {getattr(self, name):,}")
        object.__setattr__(self, "design", dict(self.design))
        object.__setattr__(self, "hyper", dict(self.hyper))
        object.__setattr__(self, "eval_worlds", _names("eval_worlds", self.eval_worlds, tuple(EVAL_WORLDS)))
        design = self.state_design()
        ranks = self.ranks or RECIPES[self.design_name].ranks
        object.__setattr__(self, "ranks", tuple(int(rank) for rank in ranks))
        if self.learner in ("full", "reduced"):
            refuse_unholdable(full_consequents(design), f"learner {self.learner}: the full rule base of this design")
        if self.learner in ("reduced", "scratch"):
            check_ranks(self.ranks, design, "ranks")
        if self.learner in PEERS:
            if self.held_out_every:
                raise FuzzyQError(f"learner {self.learner}: held_out_every measures a fuzzy learner's curve; a peer's "
                                  "is not measured")
            if self.design or self.design_name != DESIGN_NAMES[0] or self.ranks != DEFAULT_RANKS or self.eval_worlds:
                raise FuzzyQError(f"learner {self.learner} is a peer on the env's default features: it takes no "
                                  "design_name, design.<field>, ranks or eval_worlds")
            object.__setattr__(self, "hyper", checked_overrides(self.learner, self.hyper))
            return
        if self.observation != OBSERVATIONS[0] or self.wall_seconds:
            raise FuzzyQError(f"learner {self.learner} sees its own state and trains to steps: observation and "
                              "wall_seconds are a peer's")
        unknown = (set(self.hyper) - {f.name for f in dataclasses.fields(FQLConfig)}) | (set(self.hyper) & {"seed"})
        if unknown:
            raise FuzzyQError(f"unknown or fixed hyper-parameter(s) {sorted(unknown)} (the seed is the trial's)")
        self.fql()

    def state_design(self) -> StateDesign:
        """The named design with the ``design`` fields over it."""
        return design_named(self.design_name, **self.design)

    def fql(self) -> FQLConfig:
        return learner_config(self.steps, self.seed, **self.hyper)

    def parameters(self) -> dict[str, Any]:
        """Every parameter as JSON-able values (``ranks`` a list)."""
        values = dataclasses.asdict(self)
        values["ranks"] = list(self.ranks)
        values["eval_worlds"] = list(self.eval_worlds)
        for name, absent in (("held_out_every", 0), ("design_name", DESIGN_NAMES[0]), ("eval_worlds", []),
                             ("refine_every_episodes", 0), ("max_parameters", ADAPTIVE_MAX_PARAMETERS)):
            if values[name] == absent:
                del values[name]
        return values

    @property
    def trial_id(self) -> str:
        """A stable identifier: the first 16 hex digits of the SHA-256 of the sorted parameters."""
        text = json.dumps(self.parameters(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class TrialResult:
    """What one trial measured."""

    trial_id: str
    parameters: dict[str, Any]
    success_rate: float
    collision_rate: float
    timeout_rate: float
    stored_parameters: int
    """Parameters the evaluated value function stores."""
    learned_steps: int
    """Learning steps done (the run ends at the first episode end at or after ``steps``)."""
    episodes: int
    """Training episodes."""
    train_seconds: float
    """Wall time of the training."""
    train_cpu_seconds: float
    """CPU time of the trial process during the training (the clock of a peer's wall-clock budget)."""
    seconds: float
    """Wall time of the whole trial (training, reduction, evaluation)."""
    curve: list[tuple[int, float]]
    """(global step, rolling training success) at up to :data:`CURVE_POINTS` points."""
    host: str
    worker_pid: int
    held_out_curve: list[tuple[int, float]] = field(default_factory=list)
    """(learning steps, held-out greedy success) every ``held_out_every`` steps (a fuzzy learner's; [] otherwise)."""
    steps_to_90: int | None = None
    """Learning steps of the held-out curve's first point at or above 90 % (None: none)."""
    steps_to_95: int | None = None
    eval_worlds: dict[str, dict[str, float]] = field(default_factory=dict)
    """Per named evaluation world of the trial (:data:`~fuzzy_q_ros.navigation.defaults.EVAL_WORLDS`): its
    ``success_rate``, ``collision_rate`` and ``timeout_rate``."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def run_trial(trial: Trial) -> TrialResult:
    """Train (``scratch``: in the reduced form from the start), reduce (``reduced``) and evaluate one trial (one BLAS
    thread: a worker shares its host)."""
    one_blas_thread()
    began = time.perf_counter()
    world = WorldConfig(layout=trial.layout, obstacle_count=trial.obstacles)
    if trial.learner in PEERS:
        from fuzzy_q_ros.experiments.peers import train_and_evaluate

        measured = train_and_evaluate(trial.learner, trial.observation, seed=trial.seed, steps=trial.steps,
                                      wall_seconds=trial.wall_seconds, world=world,
                                      eval_episodes=trial.eval_episodes, eval_seed=trial.eval_seed,
                                      hyper=trial.hyper)
        return TrialResult(trial.trial_id, trial.parameters(), **{**measured, "curve": _thinned(measured["curve"])})
    design = trial.state_design()
    form = ({"rule_base": "reduced_adaptive",
             "parameters": {"reduction_ranks": trial.ranks, "refine_every_episodes": trial.refine_every_episodes,
                            "max_parameters": trial.max_parameters, **trial.hyper}}
            if trial.learner == "scratch" else {"fql": trial.fql()})
    held_out = _HeldOut(greedy_success(min(trial.eval_episodes, HELD_OUT_EPISODES), trial.eval_seed,
                                       layout=trial.layout, obstacles=trial.obstacles, world=world, design=design))
    cpu_began = time.process_time()
    trained = train(TrainConfig(steps=trial.steps, seed=trial.seed, world=world, design=design,
                                curve_every=TRIAL_CURVE_EVERY, held_out_every=trial.held_out_every, **form),
                    held_out=held_out)
    train_cpu_seconds = time.process_time() - cpu_began - held_out.cpu_seconds
    learner = trained.learner
    if trial.learner == "reduced":
        rule_base = learner.value_function
        reduced = reduce_rule_base(rule_base.q, rule_base.partitions, rule_base.action_partition, ranks=trial.ranks)
        learner = FuzzyQLearner(reduced, learner.config, learner.rng)
        stored = reduced.n_parameters
    else:
        stored = learner.value_function.stored_parameters
    result = evaluate(learner, trial.eval_episodes, trial.eval_seed, layout=trial.layout, obstacles=trial.obstacles,
                      world=world, design=design)
    worlds = {name: _rates(evaluate(learner, trial.eval_episodes, trial.eval_seed, layout=EVAL_WORLDS[name].layout,
                                    obstacles=EVAL_WORLDS[name].obstacles, world=world, design=design))
              for name in trial.eval_worlds}
    curve = _thinned([(int(point["global_step"]), float(point["success_rate"])) for point in trained.curve])
    return TrialResult(trial.trial_id, trial.parameters(), result.success_rate, result.collision_rate,
                       result.timeout_rate, int(stored), trained.steps, trained.episodes,
                       trained.seconds - held_out.seconds, train_cpu_seconds, time.perf_counter() - began, curve,
                       socket.gethostname(), os.getpid(), trained.held_out, steps_to(trained.held_out, 0.9),
                       steps_to(trained.held_out, 0.95), worlds)


def _rates(result: EvaluationResult) -> dict[str, float]:
    """The success, collision and timeout rates of an evaluation."""
    return {"success_rate": result.success_rate, "collision_rate": result.collision_rate,
            "timeout_rate": result.timeout_rate}


class _HeldOut:
    """A held-out measure that keeps the wall and CPU time it took, so that a trial's training times leave it out."""

    def __init__(self, measure: Callable[[FuzzyQLearner], float]) -> None:
        self.measure, self.seconds, self.cpu_seconds = measure, 0.0, 0.0

    def __call__(self, learner: FuzzyQLearner) -> float:
        began, cpu_began = time.perf_counter(), time.process_time()
        success = self.measure(learner)
        self.seconds += time.perf_counter() - began
        self.cpu_seconds += time.process_time() - cpu_began
        return success


def _thinned(curve: list[tuple[int, float]]) -> list[tuple[int, float]]:
    """Every k-th (global step, success) point of ``curve``, k the smallest that keeps at most
    :data:`CURVE_POINTS`."""
    return curve[:: max(1, math.ceil(len(curve) / CURVE_POINTS))]


def expand(spec: Mapping[str, Any]) -> list[Trial]:
    """The trials of a sweep specification (module docstring), in a stable order, duplicates dropped."""
    if not isinstance(spec, Mapping):
        raise FuzzyQError(f"a sweep specification is a mapping, got {type(spec).__name__}")
    unknown = set(spec) - SPEC_KEYS
    if unknown:
        raise FuzzyQError(f"unknown sweep key(s) {sorted(unknown)}; expected {sorted(SPEC_KEYS)}")
    base = _mapping(spec, "base")
    grid = _mapping(spec, "grid")
    for name, values in grid.items():
        if not isinstance(values, Sequence) or isinstance(values, str) or not values:
            raise FuzzyQError(f"grid.{name} must be a non-empty list of values")
    named = spec.get("points") or []
    if isinstance(named, str) or not isinstance(named, Sequence) or not all(isinstance(p, Mapping) for p in named):
        raise FuzzyQError("points must be a list of mappings of trial parameters")
    samples = _mapping(spec, "samples")
    seeds = spec.get("seeds", [base.get("seed", 0)])
    if not isinstance(seeds, Sequence) or isinstance(seeds, str) or not seeds:
        raise FuzzyQError("seeds must be a non-empty list of training seeds")
    if samples:
        _integer("samples.count", samples.get("count"), 1)
    grid_points = math.prod(len(values) for values in grid.values()) if grid or not (named or samples) else 0
    count = (grid_points + len(named) + (samples["count"] if samples else 0)) * len(seeds)
    if count > MAX_TRIALS:
        raise FuzzyQError(f"the specification expands to {count:,} trials, more than the {MAX_TRIALS:,} a sweep "
                          "runs; split it or narrow the grid, samples or seeds")
    points = [dict(zip(grid, combination, strict=True)) for combination in itertools.product(*grid.values())]
    points = (points if grid_points else []) + [dict(point) for point in named] + (_samples(samples) if samples
                                                                                   else [])
    trials: dict[str, Trial] = {}
    for point, seed in itertools.product(points, seeds):
        trial = _trial({**base, **point, "seed": seed})
        trials.setdefault(trial.trial_id, trial)
    return list(trials.values())


def _trial(values: Mapping[str, Any]) -> Trial:
    """A :class:`Trial` from flat parameter names (``design.x`` and ``hyper.x`` into their mappings)."""
    direct: dict[str, Any] = {"design": {}, "hyper": {}}
    fields = {f.name for f in dataclasses.fields(Trial)} - {"design", "hyper"}
    for name, value in values.items():
        group, _, key = name.partition(".")
        if key and group in ("design", "hyper"):
            direct[group][key] = value
        elif name in fields:
            direct[name] = value
        else:
            raise FuzzyQError(f"unknown trial parameter {name!r}; expected one of {sorted(fields)}, design.<field> "
                              "or hyper.<field>")
    try:
        return Trial(**direct)
    except (TypeError, ValueError) as error:
        raise FuzzyQError(f"trial {dict(values)}: {error}") from None


def _samples(samples: Mapping[str, Any]) -> list[dict[str, Any]]:
    count, seed, params = samples.get("count"), samples.get("seed", 0), _mapping(samples, "params")
    _integer("samples.count", count, 1)
    _integer("samples.seed", seed, 0)
    if not params:
        raise FuzzyQError("samples.params must name at least one parameter and its distribution")
    rng = np.random.default_rng(seed)
    return [{name: _draw(name, distribution, rng) for name, distribution in params.items()} for _ in range(count)]


def _draw(name: str, distribution: object, rng: np.random.Generator) -> Any:
    if not isinstance(distribution, Mapping) or len(distribution) != 1 or next(iter(distribution)) not in DISTRIBUTIONS:
        raise FuzzyQError(f"samples.params.{name} must be one of {{{', '.join(DISTRIBUTIONS)}: ...}}, "
                          f"got {distribution!r}")
    kind, values = next(iter(distribution.items()))
    if kind == "choice":
        if not isinstance(values, Sequence) or isinstance(values, str) or not values:
            raise FuzzyQError(f"samples.params.{name}.choice must be a non-empty list")
        return values[int(rng.integers(len(values)))]
    if (not isinstance(values, Sequence) or len(values) != 2
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values) or values[0] > values[1]):
        raise FuzzyQError(f"samples.params.{name}.{kind} must be [low, high] with finite low <= high")
    low, high = values
    if kind == "integer":
        return int(rng.integers(int(low), int(high) + 1))
    if kind == "log_uniform":
        if low <= 0:
            raise FuzzyQError(f"samples.params.{name}.log_uniform needs low > 0")
        return float(math.exp(rng.uniform(math.log(low), math.log(high))))
    return float(rng.uniform(low, high))


def _mapping(spec: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = spec.get(key) or {}
    if not isinstance(value, Mapping):
        raise FuzzyQError(f"{key} must be a mapping, got {value!r}")
    return dict(value)


def _names(name: str, values: object, choices: tuple[str, ...]) -> tuple[str, ...]:
    """``values`` as a tuple of distinct names among ``choices``; FuzzyQError naming ``name`` otherwise."""
    if isinstance(values, str) or not isinstance(values, Sequence) or any(v not in choices for v in values) \
            or len(set(values)) != len(values):
        raise FuzzyQError(f"{name} must be a list of distinct names among {list(choices)}, got {values!r}")
    return tuple(values)


def _integer(name: str, value: object, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise FuzzyQError(f"{name} must be an integer >= {low}, got {value!r}")

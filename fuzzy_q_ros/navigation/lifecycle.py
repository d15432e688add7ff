"""The learner's rule base over a run, without ROS: which form learns, when it is reduced, switched, refined,
checkpointed, and when the run's budget is spent.

``learner_node`` is an adapter over :class:`RuleBaseLifecycle`: it decodes and pairs a step's messages, hands the
step to :attr:`RuleBaseLifecycle.agent`, calls :meth:`RuleBaseLifecycle.end_episode` at every episode end and
publishes what it reports. The forms (:data:`~fuzzy_q_ros.navigation.defaults.RULE_BASES`):

* ``full``: eq. 7 on the full rule base; every ``reduce_every_episodes`` episodes Method 1 (HOSVD to
  ``reduction_ranks``) is computed for the report (singular values of every mode, the Remark 2 bound).
* ``reduced``: the HOSVD of the full rule base (or a reduced checkpoint) is the value function; in train mode it
  learns in the reduced form (:class:`~fuzzy_q_ros.reduced_learning.learning.ReducedValueFunction` with fixed ranks).
* ``reduced_adaptive`` (§3.2): the full rule base learns for ``reduce_after_steps`` steps, then at the next
  episode end it is reduced to ``reduction_ranks``; with ``reduce_after_steps`` 0 and no ``checkpoint_in`` learning
  starts in the reduced form from the first step (:meth:`ReducedValueFunction.from_scratch
  <fuzzy_q_ros.reduced_learning.learning.ReducedValueFunction.from_scratch>` at ``reduction_ranks``: Q̃ = 0, polynomial
  bases), and the full tensor is never allocated. Learning continues on a rank-adaptive reduced value function that
  grows a mode's rank when its accumulated
  unrepresented update exceeds ``growth_threshold``, up to ``max_ranks`` ((0,): the mode sizes) and within
  ``max_parameters`` stored parameters (0: no budget). Every ``refine_every_episodes`` episodes (0: never) the
  refine step inserts a new antecedent set (Method 2, no SVD; the represented Q̃ is unchanged, the rule density
  rises): with growing ranks into the state dimension with the largest residual ‖R_n‖_F
  (:func:`~fuzzy_q_ros.reduced_learning.refinement.choose_refinement`), whose rank the residuals then grow; at fixed
  ranks where the greedy action changes between neighbouring centres of the visited states, with a basis direction
  of its own, while it fits ``max_parameters``
  (:func:`~fuzzy_q_ros.reduced_learning.insertion.choose_insertion`,
  :meth:`~fuzzy_q_ros.reduced_learning.learning.ReducedValueFunction.insert_set`). A refined rule base no longer
  matches the state design, so it cannot be resumed.

A design whose full rule base would hold more than :data:`MAX_FULL_CONSEQUENTS` consequents (the ``dense`` design of
:mod:`~fuzzy_q_ros.navigation.designs`: 1.16·10^10) is refused at start-up for every form that would build it
(``full``, ``reduced``, ``reduced_adaptive`` with ``reduce_after_steps`` > 0), with its size, never by running out
of memory. Checkpoints record the design's name (:data:`~fuzzy_q_ros.navigation.designs.DESIGNS`) in their ``task``
when the partitions are those of a named design.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from fuzzy_q_ros.core.checkpoint import MAX_CHECKPOINT_BYTES, save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.core.rule_base import RuleBase
from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.checkpoints import load_learner
from fuzzy_q_ros.navigation.defaults import (
    ADAPTIVE_MAX_PARAMETERS,
    CHECKPOINT_EVERY_EPISODES,
    CHECKPOINT_EVERY_SECONDS,
    CHECKPOINT_FILE,
    DEFAULT_RANKS,
    DEFAULT_STEPS,
    LATENCY_WINDOW,
    MODES,
    PAIRING_WINDOW,
    REDUCE_EVERY_EPISODES,
    RESIDUAL_SKETCH,
    ROLLING_WINDOW,
    RULE_BASES,
    learner_config,
)
from fuzzy_q_ros.navigation.designs import DESIGN_NAMES, DESIGNS, RECIPES, coarse_partitions, full_consequents
from fuzzy_q_ros.navigation.metrics import EpisodeStats
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.navigation.trained_task import require_robot
from fuzzy_q_ros.reduced_learning.insertion import choose_insertion
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
from fuzzy_q_ros.reduced_learning.refinement import choose_refinement
from fuzzy_q_ros.reduced_learning.visits import MarginalVisits
from fuzzy_q_ros.reduction.hosvd import reduce_rule_base
from fuzzy_q_ros.reduction.reduced_rule_base import ReducedRuleBase
from fuzzy_q_ros.task import NUM_RAYS

ParameterValue = bool | int | float | str | list[int] | list[float]
"""A ROS parameter value as the learner node declares it."""
_COUNTS_NEVER = ("checkpoint_every_episodes", "reduce_every_episodes", "max_steps", "max_episodes",
                 "reduce_after_steps", "refine_every_episodes", "max_parameters", "episode_subscribers")
_AT_LEAST_ONE = ("num_rays", "pairing_window", "latency_window", "rolling_window")
MAX_FULL_CONSEQUENTS = MAX_CHECKPOINT_BYTES // 16
"""The largest full rule base a learner builds: 2^27 consequents, whose q and visit counts (8 bytes each) fill a
checkpoint (:data:`~fuzzy_q_ros.core.checkpoint.MAX_CHECKPOINT_BYTES`); the default design holds 2.1 M."""


@dataclass(frozen=True)
class LearnerSettings:
    """The learner node's own parameters (its state design and hyper-parameters are :class:`StateDesign` and
    :class:`~fuzzy_q_ros.core.fuzzy_q_learning.FQLConfig`); validated on construction."""

    mode: str = "train"
    """``train`` (eq. 7, exploration) or ``eval`` (greedy, no learning; needs ``checkpoint_in``)."""
    rule_base: str = "full"
    """``full``, ``reduced`` or ``reduced_adaptive`` (module docstring)."""
    checkpoint_in: str = ""
    """Resume from this checkpoint ("": a fresh rule base)."""
    checkpoint_out: str = CHECKPOINT_FILE
    """Written every ``checkpoint_every_episodes`` episodes, at the budget and at shutdown (train mode; "": never)."""
    checkpoint_every_episodes: int = CHECKPOINT_EVERY_EPISODES
    """0: only at the budget and at shutdown."""
    checkpoint_every_seconds: float = CHECKPOINT_EVERY_SECONDS
    """Also checkpoint at the first episode end this much wall time (s) after the last checkpoint (0: never); a
    checkpoint is always taken at an episode end, where a resumed run can start."""
    reduce_every_episodes: int = REDUCE_EVERY_EPISODES
    """Report Method 1 (singular values, Remark 2 bound) every this many episodes (0: never)."""
    reduction_ranks: tuple[int, ...] = DEFAULT_RANKS
    """HOSVD ranks per mode (state modes, then the action); for ``reduced_adaptive`` from scratch the starting
    ranks. One per mode of the design: :data:`DEFAULT_RANKS` fits both named designs (11 modes)."""
    num_rays: int = NUM_RAYS
    """Beams of ``/scan`` the node accepts; other lengths are rejected."""
    pairing_window: int = PAIRING_WINDOW
    """Incomplete steps kept while waiting for their other messages."""
    latency_window: int = LATENCY_WINDOW
    """Steps of the decision-latency percentiles."""
    rolling_window: int = ROLLING_WINDOW
    """Episodes of the rolling rates."""
    episode_subscribers: int = 0
    """Hold the first command until ``/fuzzy_q/episode`` has this many matched subscriptions, so that they see every
    episode report (``fuzzy_q train`` asks for its own and the monitor's)."""
    max_steps: int = 0
    """Stop commanding at the first episode end after this many transitions (0: never)."""
    max_episodes: int = 0
    """Stop commanding after this many episodes (0: never)."""
    max_seconds: float = 0.0
    """Stop commanding at the first episode end after this much wall time since the first command (0: never)."""
    reduce_after_steps: int = 0
    """``reduced_adaptive``: full learning for this many steps, then HOSVD to ``reduction_ranks`` (0 without
    ``checkpoint_in``: learning in the reduced form from the first step)."""
    growth_threshold: float = 0.0
    """``reduced_adaptive``: grow a mode's rank when its unrepresented update norm exceeds this (0: fixed ranks, the
    recipe of both named designs)."""
    max_ranks: tuple[int, ...] = (0,)
    """``reduced_adaptive``: per-mode rank caps ((0,): the mode sizes)."""
    max_parameters: int = ADAPTIVE_MAX_PARAMETERS
    """``reduced_adaptive``: stored-size budget of rank growth (0: none)."""
    residual_sketch: int = RESIDUAL_SKETCH
    """``reduced_adaptive``: width of the residual sketches that decide growth (0: the exact accumulators)."""
    refine_every_episodes: int = 0
    """``reduced_adaptive``: the refine step every this many episodes (0: never)."""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise FuzzyQError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.rule_base not in RULE_BASES:
            raise FuzzyQError(f"rule_base must be one of {RULE_BASES}, got {self.rule_base!r}")
        for name in _COUNTS_NEVER:
            if getattr(self, name) < 0:
                raise FuzzyQError(f"{name} must be >= 0 (0: never), got {getattr(self, name)}")
        for name in _AT_LEAST_ONE:
            if getattr(self, name) < 1:
                raise FuzzyQError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("max_seconds", "checkpoint_every_seconds", "growth_threshold"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise FuzzyQError(f"{name} must be a finite number >= 0 (0: off), got {getattr(self, name)}")
        if self.growth_threshold and self.rule_base != "reduced_adaptive":
            raise FuzzyQError(f"growth_threshold {self.growth_threshold:g}: ranks grow only with rule_base "
                              f"reduced_adaptive, not {self.rule_base!r}")
        if self.mode == "eval" and not self.checkpoint_in:
            raise FuzzyQError("checkpoint_in must name a checkpoint in eval mode")
        object.__setattr__(self, "reduction_ranks", tuple(self.reduction_ranks))
        object.__setattr__(self, "max_ranks", tuple(self.max_ranks))

    @property
    def learning(self) -> bool:
        return self.mode == "train"


RECIPE_PARAMETERS = ("reduction_ranks", "growth_threshold", "step_size", "step_size_schedule", "step_size_exponent",
                     "step_size_horizon")
"""The learner's parameters that belong to its rule base form's recipe (:func:`form_recipe`): the learner node
declares them without a value, and one left unset takes the recipe's, whatever starts the learner (``fuzzy_q train``,
``ros2 run`` or ``ros2 launch`` with the YAML, a sweep, :func:`learner_options` from the API)."""
STEP_SIZE_FIELDS = ("step_size", "step_size_schedule", "step_size_exponent", "step_size_horizon")


def learner_node_parameters() -> dict[str, ParameterValue]:
    """Every parameter of the learner node with its default, as declared (tuples as lists): the
    :class:`LearnerSettings`, the :class:`StateDesign` and the :class:`FQLConfig` of
    :func:`~fuzzy_q_ros.navigation.defaults.learner_config` for :data:`DEFAULT_STEPS`; a name of
    :data:`RECIPE_PARAMETERS` shows the full form's recipe on the default design (its type; the node declares it
    unset)."""
    values: dict[str, Any] = {}
    for group in (LearnerSettings(), StateDesign(), learner_config(DEFAULT_STEPS)):
        values.update(dataclasses.asdict(group))
    values.update(form_recipe(LearnerSettings.rule_base, StateDesign()))
    return {name: list(value) if isinstance(value, tuple) else value for name, value in values.items()}


def form_recipe(rule_base: str, design: StateDesign) -> dict[str, Any]:
    """The values of :data:`RECIPE_PARAMETERS` with which ``rule_base`` learns on ``design``: the ranks of the
    design's recipe (:data:`~fuzzy_q_ros.navigation.designs.RECIPES`; the default design's for an unnamed one),
    fixed unless the recipe grows them, and the step sizes of the recipe for the reduced forms or
    :class:`FQLConfig`'s (per-rule visit counts) for the full rule base."""
    recipe = RECIPES[design_name(design) or DESIGN_NAMES[0]]
    full = FQLConfig()
    steps = ({name: getattr(full, name) for name in STEP_SIZE_FIELDS} if rule_base == "full"
             else recipe.step_size_parameters())
    return {"reduction_ranks": recipe.ranks, "growth_threshold": recipe.growth_threshold or 0.0, **steps}


class LearnerOptions(NamedTuple):
    """Everything a learner is built from: :class:`RuleBaseLifecycle`'s arguments."""

    settings: LearnerSettings
    design: StateDesign
    fql: FQLConfig


def learner_options(values: Mapping[str, Any], steps: int = DEFAULT_STEPS) -> LearnerOptions:
    """The options of a learner from parameter values (names of :func:`learner_node_parameters`; a missing name
    takes its default, with ε decaying over the first half of ``steps``; a name of :data:`RECIPE_PARAMETERS` that
    is missing or None the form's recipe, :func:`form_recipe`). FuzzyQError names a bad value."""
    unknown = sorted(set(values) - set(learner_node_parameters()))
    if unknown:
        raise FuzzyQError(f"unknown learner parameter(s) {', '.join(unknown)}")
    given = {name: value for name, value in values.items() if value is not None}
    design = StateDesign(**_fields(StateDesign, given))
    recipe = form_recipe(given.get("rule_base", LearnerSettings.rule_base), design)
    resolved = {**recipe, **given}
    settings = LearnerSettings(**_fields(LearnerSettings, resolved))
    fql = dataclasses.replace(learner_config(steps), **_fields(FQLConfig, resolved))
    return LearnerOptions(settings, design, fql)


def build_learner(values: Mapping[str, Any], steps: int = DEFAULT_STEPS) -> FuzzyQLearner:
    """The learner the learner node would start with from these parameter values (:func:`learner_options`; no
    checkpoint is written unless ``checkpoint_out`` is given): the one builder of the CLI's graph, the in-process
    trainer, the sweeps' trials and the benchmarks."""
    return RuleBaseLifecycle(*learner_options({"checkpoint_out": "", **values}, steps)).learner


def _fields(cls: type, values: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``values`` that are fields of dataclass ``cls`` (lists as tuples where the field is one)."""
    names = {field.name for field in dataclasses.fields(cls)}
    return {name: tuple(value) if isinstance(value, list) else value
            for name, value in values.items() if name in names}


class Reduction(NamedTuple):
    """What a reduction of the current value function reports (Method 1, Remark 2)."""

    singular_values: tuple[np.ndarray, ...]
    """The n-mode singular values of every mode, largest first."""
    ranks: tuple[int, ...]
    error_bound: float
    """The Remark 2 bound of the truncation (0 for a value function learned in the reduced form)."""
    stored_full: int
    """Consequents of the full rule base (counted, never allocated for a reduced form)."""
    stored_reduced: int
    """Parameters stored in the reduced form."""
    sets: tuple[int, ...]
    """Antecedent sets per mode (I_1, …, I_N, U), as many as ``ranks``."""


def refuse_unholdable(consequents: int, what: str) -> None:
    """FuzzyQError naming the size when ``what`` (a full rule base) would hold more than
    :data:`MAX_FULL_CONSEQUENTS` consequents."""
    if consequents > MAX_FULL_CONSEQUENTS:
        raise FuzzyQError(f"{what} would hold {_count(consequents)} consequents ({8 * consequents / 1e9:.3g} GB "
                          f"as float64), more than the {_count(MAX_FULL_CONSEQUENTS)} a learner builds; learn in the "
                          "reduced form from scratch (rule_base reduced_adaptive, reduce_after_steps 0)")


def check_ranks(ranks: Sequence[int], design: StateDesign, what: str = "reduction_ranks") -> None:
    """FuzzyQError naming ``what`` unless ``ranks`` has one rank per mode of ``design`` (its state dimensions, then
    the action), each in ``[1, the mode's size]``: a rank of 0 or above the antecedent sets would fail only at the
    first reduction, long after start-up."""
    sizes = [*(partition.size for partition in design.partitions()), design.actions]
    if len(ranks) != len(sizes):
        raise FuzzyQError(f"{what}: {len(ranks)} ranks for the {len(sizes)} modes of this design "
                          f"({design.n_dimensions} state dimensions and the action)")
    wrong = [f"mode {mode}: {rank} not in [1, {size}]"
             for mode, (rank, size) in enumerate(zip(ranks, sizes, strict=True)) if not 1 <= rank <= size]
    if wrong:
        raise FuzzyQError(f"{what} {list(ranks)}: each rank must be in [1, its mode's size] ({'; '.join(wrong)})")


def _count(value: int) -> str:
    """A large count in three digits: 11,565,158,400 -> ``1.16e10``."""
    mantissa, exponent = f"{value:.2e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def design_name(design: StateDesign) -> str | None:
    """The name of the :data:`~fuzzy_q_ros.navigation.designs.DESIGNS` entry whose partitions and actions are
    ``design``'s (None: none is)."""
    partitions = design.partitions()
    return next((name for name, named in DESIGNS.items()
                 if named.partitions() == partitions and named.actions == design.actions), None)


class Refined(NamedTuple):
    """The result of a refine step: a new antecedent set at ``centre`` in state dimension ``mode``, or
    ``skipped`` (the reason) when no residual says where."""

    mode: int
    centre: float
    sets: int
    """Antecedent sets of ``mode`` after the step."""
    stored_parameters: int
    skipped: str = ""


class EpisodeEnd(NamedTuple):
    """What :meth:`RuleBaseLifecycle.end_episode` did and what is due at this episode end."""

    switched: bool
    """The full rule base was reduced and rank-adaptive learning starts."""
    refined: Refined | None
    """The refine step ran (or was skipped, with the reason)."""
    report_reduction: bool
    """A reduction report is due (``reduce_every_episodes``)."""
    save_checkpoint: bool
    """A checkpoint is due (``checkpoint_every_episodes`` or ``checkpoint_every_seconds``, train mode)."""


class RuleBaseLifecycle:
    """The learner, its agent and the life of its rule base through a run (module docstring).

    Parameters
    ----------
    settings : LearnerSettings
    design : StateDesign
        Must match ``settings.checkpoint_in``'s partitions when one is given.
    fql : FQLConfig
        Hyper-parameters of a fresh learner (a checkpoint brings its own).
    """

    def __init__(self, settings: LearnerSettings, design: StateDesign, fql: FQLConfig) -> None:
        out = Path(settings.checkpoint_out)
        if settings.checkpoint_out and settings.learning and not out.parent.is_dir():
            raise FuzzyQError(f"checkpoint_out: the directory of {out} does not exist (the learning would be lost at "
                              "the first checkpoint)")
        if settings.checkpoint_out and out.is_dir():
            raise FuzzyQError(f"checkpoint_out: {out} is a directory; give a file name")
        if settings.rule_base != "full" or settings.reduce_every_episodes:
            check_ranks(settings.reduction_ranks, design)
        self.settings, self.design = settings, design
        self.agent = NavigationAgent(self._make_learner(fql), design, learn=settings.learning)
        self.stats = EpisodeStats(settings.rolling_window)
        self.episodes_done = 0
        self.counters: Counter[str] = Counter()
        self.started_at: float | None = None
        self.saved_at = time.monotonic()
        """When the last checkpoint was written (or the lifecycle began)."""
        self._reported: tuple[tuple[int, ...], tuple[int, ...]] | None = None
        """The ranks and sets per mode of the rank-adaptive value function at the last :meth:`form_changed`."""
        name = design_name(design)
        self.task: dict[str, Any] = {"robot": design.robot, **({"design": name} if name else {})}
        """What a checkpoint records of the task: the robot and, when known, the design's name."""

    @property
    def learner(self) -> FuzzyQLearner:
        return self.agent.learner

    def start_clock(self) -> None:
        """The first command went out: ``max_seconds`` counts from now."""
        self.started_at = time.monotonic()

    def end_episode(self, outcome: str) -> EpisodeEnd:
        """Count the finished episode and run what is due at its end: the switch to rank-adaptive learning or the
        refine step (``reduced_adaptive``, train mode); report which reduction and checkpoint are due."""
        self.stats.add(outcome)
        self.episodes_done += 1
        settings, vf = self.settings, self.learner.value_function
        switched, refined = False, None
        if self.agent.learning and settings.rule_base == "reduced_adaptive":
            if isinstance(vf, RuleBase) and self.learner.global_step >= settings.reduce_after_steps:
                self.agent.learner = _continue(self.learner, self._adaptive(vf))
                switched = True
            elif (isinstance(vf, ReducedValueFunction) and settings.refine_every_episodes
                  and self.episodes_done % settings.refine_every_episodes == 0):
                refined = self._refine(vf)
        timed = bool(settings.checkpoint_every_seconds
                     and time.monotonic() - self.saved_at >= settings.checkpoint_every_seconds)
        return EpisodeEnd(switched, refined, _every(settings.reduce_every_episodes, self.episodes_done),
                          self.agent.learning and (timed or _every(settings.checkpoint_every_episodes,
                                                                   self.episodes_done)))

    def form_changed(self) -> bool:
        """True (once) when the rank-adaptive value function's ranks or sets per mode (a refine step) differ from
        those of the last call that returned True; a change of ranks is counted as ``rank changes``."""
        vf = self.learner.value_function
        if not isinstance(vf, ReducedValueFunction) or (vf.ranks, vf.shape) == self._reported:
            return False
        if self._reported is None or vf.ranks != self._reported[0]:
            self.counters["rank changes"] += 1
        self._reported = vf.ranks, vf.shape
        return True

    def budget_spent(self, transitions: int) -> bool:
        """True once ``max_episodes`` episodes or ``max_steps`` transitions are done, or ``max_seconds`` of wall
        time have passed since :meth:`start_clock` (0: no limit)."""
        settings = self.settings
        return bool(settings.max_episodes and self.episodes_done >= settings.max_episodes) or bool(
            settings.max_steps and transitions >= settings.max_steps) or bool(
            settings.max_seconds and self.started_at is not None
            and time.monotonic() - self.started_at >= settings.max_seconds)

    def final_reduction_due(self) -> bool:
        """At the budget: the last episode end had no reduction report although reports are on."""
        every = self.settings.reduce_every_episodes
        return bool(every and self.episodes_done % every)

    def reduction(self) -> Reduction:
        """Method 1 on the current value function: singular values of every mode and the Remark 2 bound."""
        vf = self.learner.value_function
        self.counters["reductions"] += 1
        if isinstance(vf, RuleBase):
            reduced = self._reduce(vf)
            return Reduction(tuple(reduced.singular_values), tuple(reduced.ranks), reduced.error_bound,
                             vf.stored_parameters, reduced.n_parameters, tuple(vf.shape))
        if isinstance(vf, ReducedValueFunction):
            return Reduction(tuple(vf.singular_values()), tuple(vf.ranks), 0.0, math.prod(vf.shape),
                             vf.stored_parameters, tuple(vf.shape))
        return Reduction(tuple(vf.singular_values), tuple(vf.ranks), vf.error_bound, math.prod(vf.shape),
                         vf.n_parameters, tuple(vf.shape))

    def save_checkpoint(self) -> bool:
        """Write ``checkpoint_out`` (train mode); False when there is nothing to write."""
        if not (self.settings.checkpoint_out and self.agent.learning):
            return False
        save_learner(Path(self.settings.checkpoint_out), self.learner, task=self.task)
        self.saved_at = time.monotonic()
        self.counters["checkpoints"] += 1
        return True

    def _make_learner(self, fql: FQLConfig) -> FuzzyQLearner:
        """A fresh learner, or the one of ``checkpoint_in``, on the rule base ``rule_base`` asks for."""
        settings = self.settings
        scratch = settings.rule_base == "reduced_adaptive" and settings.learning and not settings.reduce_after_steps
        if settings.checkpoint_in:
            learner = load_learner(Path(settings.checkpoint_in))
            require_robot(settings.checkpoint_in, self.design.robot)
            if not self.design.matches(learner.value_function):
                raise FuzzyQError(f"checkpoint_in: {settings.checkpoint_in} was trained with another state design "
                                  "(partitions differ from the sectors/centres/actions parameters)")
        elif scratch:
            return FuzzyQLearner(self._scratch(), fql)
        else:
            refuse_unholdable(full_consequents(self.design), f"rule_base {settings.rule_base!r}: the full rule base "
                                                             "of this design")
            learner = FuzzyQLearner(self.design.rule_base(), fql)
        vf = learner.value_function
        if settings.rule_base == "full":
            if not isinstance(vf, RuleBase):
                raise FuzzyQError(f"rule_base is 'full' but {settings.checkpoint_in} holds a "
                                  f"{vf.checkpoint_kind!r} rule base")
            return learner
        if isinstance(vf, RuleBase):
            vf = self._reduce(vf)
        if settings.rule_base == "reduced_adaptive" and settings.learning:
            if isinstance(learner.value_function, RuleBase) and learner.global_step < settings.reduce_after_steps:
                return learner
            return _continue(learner, self._adaptive(vf))
        if settings.learning and isinstance(vf, ReducedRuleBase):
            vf = ReducedValueFunction.from_reduced(vf, vf.partitions, vf.action_partition, track_residuals=False)
        return _continue(learner, vf)

    def _adaptive(self, vf: object) -> ReducedValueFunction:
        """The rank-adaptive reduced form of a full or reduced rule base (growth settings); a reduced-learning
        checkpoint resumes with its own growth settings and residuals. From a full rule base the visit counts
        carry over as their marginals (the rank-one model of the ``visits`` schedule)."""
        if isinstance(vf, ReducedValueFunction):
            return vf
        counts = vf.visits if isinstance(vf, RuleBase) else None
        if isinstance(vf, RuleBase):
            vf = self._reduce(vf)
        try:
            adaptive = ReducedValueFunction(vf.core, vf.bases, vf.partitions, vf.action_partition, **self._growth())
        except FuzzyQError as error:
            raise FuzzyQError(f"growth_threshold / max_ranks / max_parameters: {error}") from None
        if counts is not None:
            adaptive.visit_counts = MarginalVisits.of_counts(counts)
        return adaptive

    def _scratch(self) -> ReducedValueFunction:
        """Q̃ = 0 in the reduced form at ``reduction_ranks`` with the growth settings, without the full tensor; a
        named design whose recipe starts inside a coarser design's function class starts there
        (:data:`~fuzzy_q_ros.navigation.designs.RECIPES`)."""
        design, ranks = self.design, self.settings.reduction_ranks
        name = design_name(design)
        coarse = coarse_partitions(RECIPES[name]) if name is not None else None
        modes = design.n_dimensions + 1
        if len(ranks) != modes:
            raise FuzzyQError(f"reduction_ranks: {len(ranks)} ranks for the {modes} modes of this design "
                              f"({design.n_dimensions} state dimensions and the action)")
        try:
            return ReducedValueFunction.from_scratch(design.partitions(), RuspiniPartition(design.action_angles),
                                                     ranks, coarse=coarse, **self._growth())
        except FuzzyQError as error:
            raise FuzzyQError(f"reduction_ranks / max_ranks / max_parameters: {error}") from None

    def _growth(self) -> dict[str, Any]:
        """The rank-growth keyword arguments of a :class:`ReducedValueFunction` from the settings: with
        ``growth_threshold`` 0 fixed ranks, no residual statistics."""
        settings = self.settings
        if not settings.growth_threshold > 0.0:
            return {"growth_threshold": None, "track_residuals": False}
        return {"growth_threshold": settings.growth_threshold,
                "max_ranks": None if settings.max_ranks == (0,) else settings.max_ranks,
                "max_parameters": settings.max_parameters or None, "residual_sketch": settings.residual_sketch}

    def _reduce(self, rule_base: RuleBase) -> ReducedRuleBase:
        try:
            return reduce_rule_base(rule_base.q, rule_base.partitions, rule_base.action_partition,
                                    ranks=self.settings.reduction_ranks)
        except FuzzyQError as error:
            raise FuzzyQError(f"reduction_ranks: {error}") from None

    def _refine(self, vf: ReducedValueFunction) -> Refined:
        """The refine step (module docstring): with tracked residuals a new set where the residual is largest
        (its rank grows later from the residuals); with fixed ranks a new set with a direction of its own where the
        greedy action changes between neighbouring centres, within ``max_parameters``."""
        try:
            if vf.track_residuals:
                mode, centre = choose_refinement(vf)
            else:
                site = choose_insertion(vf, self.settings.max_parameters or None)
                mode, centre = site.mode, site.centre
        except FuzzyQError as error:
            self.counters["refinements skipped (no evidence or no room)"] += 1
            return Refined(-1, math.nan, 0, vf.stored_parameters, skipped=str(error))
        if vf.track_residuals:
            vf.refine(mode, [centre])
        else:
            vf.insert_set(mode, centre)
        self.counters["refinements"] += 1
        return Refined(mode, centre, vf.partitions[mode].size, vf.stored_parameters)


def _continue(learner: FuzzyQLearner, value_function: object) -> FuzzyQLearner:
    """A learner on ``value_function`` that continues ``learner``'s run (configuration, generator, counters)."""
    continued = FuzzyQLearner(value_function, learner.config, learner.rng)
    continued.episode, continued.global_step = learner.episode, learner.global_step
    continued.replay_buffer, continued.replay_rng = learner.replay_buffer, learner.replay_rng
    return continued


def _every(period: int, count: int) -> bool:
    return bool(period and count % period == 0)

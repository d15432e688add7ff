"""Named state designs (``--design NAME``): the default of the paper's task, and a dense one whose full rule base
would not fit in memory (paper §4), learned only in the reduced form (:mod:`fuzzy_q_ros.reduced_learning.learning`).

* ``default``: :class:`~fuzzy_q_ros.navigation.state.StateDesign` as it is, 3^8·4·5 state rules × 16 headings,
  2.1 M consequents (16.8 MB as float64).
* ``dense``: the same eight goal-aligned sectors with seven clearance sets each (a fine grading of the first 0.4 m,
  where the choice between passing and colliding is made), seven goal distances, nine memory headings and 32
  headings: 7^8·7·9·32 ≈ 1.16·10^10 consequents, 93 GB as float64. The reasons for this choice, measured, are in
  docs/decisions/0020-dense-design.md.
* ``memory``: the default design with the episode's memory (:class:`~fuzzy_q_ros.navigation.state.StateDesign`
  ``progress`` and ``side``): the progress deficit δ = d − d_best and the follow side σ, the variables of the Bug
  family's leave condition, as two more modes: 3^8·4·5·3·3 state rules × 16 headings ≈ 18.9 M consequents, learned
  in the reduced form at full rank 3 on each new mode (944,988 parameters).
* ``progress``: the default design with the progress deficit alone, 3^8·4·5·3 × 16 ≈ 6.3 M consequents, rank 3 on it
  in the reduced form (315,123 parameters): the best of the measured variants.

The reasons for both, measured, are in docs/decisions/0025-memory-inputs.md: at rank 2 the new modes' polynomial
bases tie the value at deficit 0 or with no side to the others', and learning got worse.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from fuzzy_q_ros.core.ruspini import RuspiniPartition
from fuzzy_q_ros.errors import FuzzyQError, check_choice
from fuzzy_q_ros.navigation.defaults import DEFAULT_RANKS
from fuzzy_q_ros.navigation.state import StateDesign

DESIGNS: dict[str, StateDesign] = {
    "default": StateDesign(),
    "dense": StateDesign(
        clearance_centres=(0.0, 0.1, 0.2, 0.4, 0.7, 1.0, 1.5),
        distance_centres=(0.0, 0.3, 0.6, 1.0, 1.5, 2.2, 3.0),
        memory_centres=tuple(float(c) for c in np.linspace(-math.pi, math.pi, 9)),
        actions=32,
    ),
    "memory": StateDesign(progress=True, side=True),
    "progress": StateDesign(progress=True),
}
"""The named designs; ``default`` first."""
DESIGN_NAMES = tuple(DESIGNS)


def design_named(name: str, **overrides: object) -> StateDesign:
    """The design called ``name`` with ``overrides`` (StateDesign fields, e.g. the robot's radius and speed);
    FuzzyQError naming the choices for an unknown name."""
    check_choice("design", name, DESIGN_NAMES)
    try:
        return dataclasses.replace(DESIGNS[name], **overrides)
    except TypeError as error:
        raise FuzzyQError(f"design {name!r}: {error}") from None


def full_consequents(design: StateDesign) -> int:
    """∏ I_n · U: the consequents a full rule base of ``design`` would store (never allocated here)."""
    return math.prod(partition.size for partition in design.partitions()) * design.actions


@dataclass(frozen=True)
class ScratchRecipe:
    """How a design is learned in the reduced form from the first step (Q̃ = 0, polynomial bases,
    :meth:`~fuzzy_q_ros.reduced_learning.learning.ReducedValueFunction.from_scratch`); the values are measured choices
    (docs/decisions/0020-dense-design.md)."""

    ranks: tuple[int, ...]
    """Initial ranks, one per state mode and the action mode."""
    growth_threshold: float | None
    """Estimated ‖R_n‖_F that grows a mode (None: fixed ranks, no residual statistics)."""
    max_parameters: int | None
    """Stored-size budget of the growth."""
    residual_sketch: int
    """Width p of the residual sketches (0 with fixed ranks)."""
    step_size: float
    """α of eq. 7 at the first step."""
    step_size_schedule: str
    """``constant``, ``steps`` or ``visits`` (in the reduced form the rank-one visit model,
    :mod:`fuzzy_q_ros.reduced_learning.visits`; :class:`~fuzzy_q_ros.core.fuzzy_q_learning.FQLConfig`)."""
    step_size_exponent: float
    """Decay exponent of the ``steps`` and ``visits`` schedules."""
    step_size_horizon: int
    """Horizon of the ``steps`` schedule (learning steps)."""
    steps: int
    """The training budget of the learning bench for this design."""
    coarse: str | None = None
    """A coarser named design whose function class the bases start from
    (:func:`~fuzzy_q_ros.reduced_learning.scratch.embedded_basis`), or None for polynomials on this design's
    centres."""

    def step_size_parameters(self) -> dict[str, object]:
        """The step-size fields of :class:`~fuzzy_q_ros.core.fuzzy_q_learning.FQLConfig` this recipe sets."""
        return {"step_size": self.step_size, "step_size_schedule": self.step_size_schedule,
                "step_size_exponent": self.step_size_exponent, "step_size_horizon": self.step_size_horizon}


RECIPES: dict[str, ScratchRecipe] = {
    "default": ScratchRecipe(ranks=DEFAULT_RANKS, growth_threshold=None, max_parameters=None, residual_sketch=0,
                             step_size=0.3, step_size_schedule="visits", step_size_exponent=0.4,
                             step_size_horizon=50_000, steps=300_000),
    "dense": ScratchRecipe(ranks=DEFAULT_RANKS, growth_threshold=None, max_parameters=None, residual_sketch=0,
                           step_size=0.3, step_size_schedule="visits", step_size_exponent=0.4,
                           step_size_horizon=50_000, steps=600_000, coarse="default"),
    "memory": ScratchRecipe(ranks=(*DEFAULT_RANKS[:-1], 3, 3, DEFAULT_RANKS[-1]), growth_threshold=None,
                            max_parameters=None, residual_sketch=0, step_size=0.3, step_size_schedule="visits",
                            step_size_exponent=0.4, step_size_horizon=50_000, steps=300_000),
    "progress": ScratchRecipe(ranks=(*DEFAULT_RANKS[:-1], 3, DEFAULT_RANKS[-1]), growth_threshold=None,
                              max_parameters=None, residual_sketch=0, step_size=0.3, step_size_schedule="visits",
                              step_size_exponent=0.4, step_size_horizon=50_000, steps=300_000),
}
"""The recipe of each named design."""


def coarse_partitions(recipe: ScratchRecipe) -> list[RuspiniPartition] | None:
    """The partitions (state modes, then the action) of the design whose function class ``recipe`` starts in, or
    None when it starts on polynomials of its own design's centres."""
    if recipe.coarse is None:
        return None
    within = DESIGNS[recipe.coarse]
    return [*within.partitions(), RuspiniPartition(within.action_angles)]

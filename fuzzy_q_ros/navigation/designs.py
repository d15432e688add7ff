"""Named state designs (``--design NAME``): the default of the paper's task, and a dense one whose full rule base
would not fit in memory (paper §4), learned only in the reduced form (:mod:`fuzzy_q_ros.reduced.learning`).

* ``default``: :class:`~fuzzy_q_ros.navigation.state.StateDesign` as it is, 3^8·4·5 state rules × 16 headings,
  2.1 M consequents (16.8 MB as float64).
* ``dense``: the same eight goal-aligned sectors with seven clearance sets each (a fine grading of the first 0.4 m,
  where the choice between passing and colliding is made), seven goal distances, nine memory headings and 32
  headings: 7^8·7·9·32 ≈ 1.16·10^10 consequents, 93 GB as float64. The reasons for this choice, measured, are in
  docs/decisions/0020-dense-design.md.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError, check_choice
from fuzzy_q_ros.navigation.state import StateDesign

DESIGNS: dict[str, StateDesign] = {
    "default": StateDesign(),
    "dense": StateDesign(
        clearance_centres=(0.0, 0.1, 0.2, 0.4, 0.7, 1.1, 1.6),
        distance_centres=(0.0, 0.3, 0.6, 1.0, 1.5, 2.2, 3.0),
        memory_centres=tuple(float(c) for c in np.linspace(-math.pi, math.pi, 9)),
        actions=32,
    ),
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

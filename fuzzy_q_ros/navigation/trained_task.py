"""What a trained value function and its checkpoint say of the task: the state design its partitions describe
and the robot it was trained for. No simulator: the learner and policy nodes check a checkpoint with these.

A checkpoint's ``task`` labels (``robot``, ``design``) are checked on read (:func:`read_labels`) and against the
arrays they describe (:func:`check_labels`), so no reader believes and no writer copies a label its arrays deny.
"""

from __future__ import annotations

import math
import os
from typing import Any, NamedTuple

import numpy as np

from fuzzy_q_ros.core.checkpoint import read_task
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import ROBOT_DESIGNS, RobotWorld, robot_design
from fuzzy_q_ros.navigation.designs import DESIGN_NAMES, DESIGNS
from fuzzy_q_ros.navigation.state import PARTITION_FIELDS, StateDesign
from fuzzy_q_ros.task import MAX_SPEED, ROBOT_RADIUS, ROBOTS


def design_of(value_function: object, robot_radius: float = ROBOT_RADIUS,
              max_speed: float = MAX_SPEED, *, world: RobotWorld | None = None) -> StateDesign:
    """The :class:`StateDesign` a value function's partitions describe; FuzzyQError when they fit none.

    ``world``, when given, supplies the robot, its radius, speed, yaw rate and control period (else the omni robot
    with ``robot_radius`` and ``max_speed``). Partitions that are those of a named design
    (:data:`~fuzzy_q_ros.navigation.designs.DESIGNS`, the episode-memory modes of ``memory`` included), or that
    refine one by inserted sets (:meth:`StateDesign.refined_by`), are that design's. Otherwise the last partition
    is the memory dimension when its centres span [-π, π]; the one before it (or the last) is the goal distance;
    the others are the sectors (identical partitions).
    """
    partitions = list(getattr(value_function, "partitions", ()))
    action = getattr(value_function, "action_partition", None)
    if len(partitions) < 2 or action is None:
        raise FuzzyQError("the value function has no state/action partitions to infer the state design from")
    named = next((design for design in DESIGNS.values() if design.matches(value_function)), None) or next(
        (design for design in DESIGNS.values() if design.refined_by(value_function)), None)
    if named is not None:
        values = {name: getattr(named, name) for name in PARTITION_FIELDS}
        if world is None:
            return StateDesign(**values, robot_radius=robot_radius, max_speed=max_speed)
        return robot_design(world, **values)
    memory = bool(np.isclose(partitions[-1].centres[0], -math.pi) and np.isclose(partitions[-1].centres[-1], math.pi))
    sectors = len(partitions) - 1 - int(memory)
    values = {"sectors": sectors, "clearance_centres": tuple(partitions[0].centres),
              "distance_centres": tuple(partitions[sectors].centres), "memory": memory, "actions": action.size}
    if memory:
        values["memory_centres"] = tuple(partitions[-1].centres)
    if world is None:
        design = StateDesign(**values, robot_radius=robot_radius, max_speed=max_speed)
    else:
        design = robot_design(world, **values)
    if not design.matches(value_function):
        raise FuzzyQError("the value function's partitions do not describe a navigation state design "
                          f"({[p.size for p in partitions]} sets, {action.size} actions)")
    return design


class TaskLabels(NamedTuple):
    """The ``task`` labels of a learner checkpoint, checked: the robot its actions command and the named design
    (:data:`~fuzzy_q_ros.navigation.designs.DESIGNS`) of its partitions, None when it records none."""

    robot: str = ROBOTS[0]
    design: str | None = None

    def to_task(self) -> dict[str, Any]:
        """The ``task`` metadata a checkpoint stores of these labels."""
        return {"robot": self.robot, **({"design": self.design} if self.design is not None else {})}


def read_labels(path: str | os.PathLike) -> TaskLabels:
    """The checked ``task`` labels of the checkpoint at ``path`` (reading only its metadata): no key but ``robot``
    (one of :data:`~fuzzy_q_ros.task.ROBOTS`, ``omni`` when absent) and ``design`` (one of
    :data:`~fuzzy_q_ros.navigation.designs.DESIGN_NAMES`); FuzzyQError naming the label otherwise."""
    task = read_task(path)
    unknown = sorted(set(task) - set(TaskLabels._fields))
    if unknown:
        raise FuzzyQError(f"checkpoint {path}: unknown task labels {unknown}; a task records "
                          f"{list(TaskLabels._fields)}")
    robot, design = task.get("robot", ROBOTS[0]), task.get("design")
    if robot not in ROBOTS:
        raise FuzzyQError(f"checkpoint {path}: task robot {robot!r} is not one of {ROBOTS}")
    if design is not None and design not in DESIGN_NAMES:
        raise FuzzyQError(f"checkpoint {path}: task design {design!r} is not one of {DESIGN_NAMES}")
    return TaskLabels(robot, design)


def check_labels(path: str | os.PathLike, value_function: object) -> TaskLabels:
    """The labels of :func:`read_labels`, checked against ``value_function``, the checkpoint's value function:
    a ``design`` label needs the partitions and actions of that named design; without one, partitions that are
    exactly another robot's own design (:data:`~fuzzy_q_ros.navigation.defaults.ROBOT_DESIGNS`) deny the
    ``robot`` label. Partitions of no robot's design (custom state-design parameters) say nothing of the robot."""
    labels = read_labels(path)
    if labels.design is not None:
        if not DESIGNS[labels.design].matches(value_function):
            raise FuzzyQError(f"checkpoint {path}: labelled design {labels.design!r}, but its partitions are not "
                              f"those of the {labels.design!r} design")
        return labels
    own = {robot: StateDesign(**ROBOT_DESIGNS[robot]).matches(value_function) for robot in ROBOTS}
    other = next((robot for robot, matched in own.items() if matched), None)
    if other is not None and not own[labels.robot]:
        raise FuzzyQError(f"checkpoint {path}: labelled for the {labels.robot} robot, but its partitions are the "
                          f"{other} robot's design")
    return labels


def checkpoint_robot(path: str | os.PathLike) -> str:
    """The robot (:data:`~fuzzy_q_ros.task.ROBOTS`) a learner checkpoint was trained for: its
    ``task.robot``, ``omni`` for a checkpoint that names none."""
    return read_labels(path).robot


def require_robot(path: str | os.PathLike, robot: str) -> None:
    """FuzzyQError unless the checkpoint at ``path`` was trained for ``robot`` (its actions would command another
    robot's motion)."""
    trained = checkpoint_robot(path)
    if trained != robot:
        raise FuzzyQError(f"checkpoint {path} was trained for the {trained} robot, not {robot}: use robot "
                          f"{trained} (or a checkpoint trained for {robot})")

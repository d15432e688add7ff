"""What a trained value function and its checkpoint say of the task: the state design its partitions describe
and the robot it was trained for. No simulator: the learner and policy nodes check a checkpoint with these."""

from __future__ import annotations

import math
import os

import numpy as np

from fuzzy_q_ros.core.checkpoint import read_task
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import RobotWorld, robot_design
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.task import MAX_SPEED, ROBOT_RADIUS, ROBOTS


def design_of(value_function: object, robot_radius: float = ROBOT_RADIUS,
              max_speed: float = MAX_SPEED, *, world: RobotWorld | None = None) -> StateDesign:
    """The :class:`StateDesign` a value function's partitions describe; FuzzyQError when they fit none.

    ``world``, when given, supplies the robot, its radius, speed, yaw rate and control period (else the omni robot
    with ``robot_radius`` and ``max_speed``). The last partition is the memory dimension when its centres span
    [-π, π]; the one before it (or the last) is the goal distance; the others are the sectors (identical
    partitions).
    """
    partitions = list(getattr(value_function, "partitions", ()))
    action = getattr(value_function, "action_partition", None)
    if len(partitions) < 2 or action is None:
        raise FuzzyQError("the value function has no state/action partitions to infer the state design from")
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


def checkpoint_robot(path: str | os.PathLike) -> str:
    """The robot (:data:`~fuzzy_q_ros.task.ROBOTS`) a learner checkpoint was trained for: its
    ``task.robot``, ``omni`` for a checkpoint that names none."""
    robot = read_task(path).get("robot", ROBOTS[0])
    if robot not in ROBOTS:
        raise FuzzyQError(f"checkpoint {path}: task robot {robot!r} is not one of {ROBOTS}")
    return robot


def require_robot(path: str | os.PathLike, robot: str) -> None:
    """FuzzyQError unless the checkpoint at ``path`` was trained for ``robot`` (its actions would command another
    robot's motion)."""
    trained = checkpoint_robot(path)
    if trained != robot:
        raise FuzzyQError(f"checkpoint {path} was trained for the {trained} robot, not {robot}: use robot "
                          f"{trained} (or a checkpoint trained for {robot})")

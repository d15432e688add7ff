"""The planar pose, the one pose type of every package: the world's robot, the simulator's odometry, the decoded
pose topics and the driving policy all speak of a pose in the plane as :class:`PlanarPose`.

REP 103 axes: ``x`` forward / east, ``y`` left / north (m), ``yaw`` counter-clockwise about +z (rad). A pose read
from a message keeps the stamp and frame it came with in :class:`StampedPose`, so the pose itself stays the same
type wherever it came from. It lives here, below every layer, because the simulator, the message conversions and
the learner process (which never imports the simulator) all use it. Plain values only: this module imports nothing
of the project.
"""

from __future__ import annotations

import math
from typing import NamedTuple

TWO_PI = 2.0 * math.pi
"""A full turn (rad)."""


class PlanarPose(NamedTuple):
    """A pose in the plane: ``x``, ``y`` (m) and ``yaw`` (rad, about +z; not wrapped unless the source wraps it)."""

    x: float
    y: float
    yaw: float


class StampedPose(NamedTuple):
    """A :class:`PlanarPose` as a message carried it: the ``pose`` in ``frame_id``, at ``stamp_ns`` (ns)."""

    pose: PlanarPose
    stamp_ns: int
    frame_id: str

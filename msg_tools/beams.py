"""The one reading of a range beam (REP 117), by which the one decoder of a ``sensor_msgs/LaserScan``
(:func:`msg_tools.conversions.scan.decode_laser_scan`) reads every scan.

A beam's value is one of three things:

* a **return**: finite and within ``[range_min, range_max]``, read as itself; ``-inf`` (an object too close to
  measure) is a return at ``range_min``, no clearance beyond the sensor's own;
* **no return**: ``+inf``, nothing within ``range_max``, read as ``range_max`` (a measurement of free space);
* **not a measurement**: ``NaN`` (an erroneous reading) and a finite value outside the limits. It is never read as
  a distance (docs/decisions/0022-scan-beam-policy.md): the driving policy leaves the beam out (a sector that only
  such beams cover is unseen), the recording draws it as no return, and the lockstep learner, whose simulator never
  sends one, refuses the whole scan as not the simulator's (its transition cannot be paired, so it is counted and
  skipped).

Pure numpy, no ROS: the unit tests and the decoder read beams through :func:`read_beams`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike


class BeamReadings(NamedTuple):
    """The K beams of one scan as read by :func:`read_beams`.

    ``ranges`` (K,) float64 m, finite, in ``[range_min, range_max]`` (a beam that is not a measurement reads
    ``range_max`` only so that a ring of fixed beams stays complete: ``measured`` says to leave it out);
    ``returned`` (K,) bool, True where the beam hit something; ``measured`` (K,) bool, True where the value is a
    measurement (a return or no return), False for ``NaN`` and finite values outside the limits.
    """

    ranges: np.ndarray
    returned: np.ndarray
    measured: np.ndarray


def read_beams(values: ArrayLike, range_min: float, range_max: float) -> BeamReadings:
    """The REP 117 reading (module docstring) of (K,) raw ``values`` (m, as sent) of a sensor whose limits are
    ``0 <= range_min < range_max`` (finite; the decoders check them)."""
    raw = np.asarray(values, dtype=np.float64)
    near = raw == -np.inf
    returned = ((raw >= range_min) & (raw <= range_max)) | near
    measured = returned | (raw == np.inf)
    ranges = np.where(near, range_min, np.where(returned, raw, range_max))
    return BeamReadings(ranges, returned, measured)

"""``/fuzzy_q/reset``: a request to the realtime sim to start the episode of one seed, as ``std_msgs/UInt64``.

An episode runner (:mod:`fuzzy_q_ros.nodes.episode_runner`) sends it to replay chosen episodes, as a Gazebo test
harness resets its world; ``data`` is the episode seed that :meth:`sim_node.world.World.reset` draws the layout,
start and goal from. A seed must be a non-negative int64 (``World.reset`` and numpy's generators take no more).
"""

from __future__ import annotations

from std_msgs.msg import UInt64

from fuzzy_q_ros.errors import FuzzyQError

MAX_SEED = 2**63 - 1
"""Largest episode seed (int64)."""


def encode_reset(seed: int) -> UInt64:
    """The request for the episode of ``seed`` (an int in [0, :data:`MAX_SEED`], else FuzzyQError)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise FuzzyQError(f"an episode seed must be an int in [0, {MAX_SEED}], got {seed!r}")
    return UInt64(data=seed)


def decode_reset(msg: UInt64) -> int:
    """The seed of a reset request; a message of another type or a seed beyond :data:`MAX_SEED` -> FuzzyQError."""
    if not isinstance(msg, UInt64):
        raise FuzzyQError(f"expected a std_msgs/UInt64, got {type(msg).__name__}")
    if msg.data > MAX_SEED:
        raise FuzzyQError(f"episode seed {msg.data} is beyond {MAX_SEED}")
    return int(msg.data)

"""The facts of the navigation task (paper §3.3) that the simulator and the learner share, below both.

``sim_node`` builds its world from them (:class:`sim_node.world_config.WorldConfig`'s defaults) and every
``fuzzy_q_ros`` layer reads them from here, so the learner process never imports the simulator: the robots, the
layouts, the beam count of the virtual sensor, the robot's size and speeds, the goal radius and the largest reward a
step may carry. Plain values only: this module imports nothing.
"""

import math

ROBOTS = ("omni", "diff_drive")
"""The robots: the paper's omnidirectional robot (its velocity is any planar vector) or a differential-drive robot
(unicycle: it moves only along its heading, at speed ``v``, turning at yaw rate ``ω``)."""
LAYOUTS = ("random", "empty", "corridor", "cluttered", "mixed")
"""The world layouts (:mod:`sim_node.layouts`); ``mixed`` draws one of :data:`MIXED_LAYOUTS` per episode."""
MIXED_LAYOUTS = ("random", "cluttered", "corridor")
"""The layouts ``mixed`` draws from, with equal chances, per episode from the episode seed."""
MIXED_OBSTACLES = (4, 10)
"""The obstacle counts (inclusive) a ``random`` episode of ``mixed`` draws from, uniformly."""
OBSTACLE_COUNT = 6
"""Obstacles of the random layout."""
NUM_RAYS = 16
"""Beams of the omni robot's virtual direction-distance sensor (``/scan``)."""
ROBOT_RADIUS = 0.2
"""The omni robot's radius (m)."""
MAX_SPEED = 2.5
"""The omni robot's speed (m/s)."""
MAX_YAW_RATE = math.pi
"""The largest yaw rate of a command (rad/s)."""
CONTROL_PERIOD = 0.1
"""The duration of one command (s)."""
GOAL_RADIUS = 0.3
"""The goal is reached within this distance of its centre (m)."""
REWARD_LIMIT = 10.0
"""Largest reward magnitude a world may give (``/fuzzy_q/step`` carries rewards in ``[-REWARD_LIMIT,
REWARD_LIMIT]``; the learner refuses others). A world configuration whose rewards can exceed it is refused."""

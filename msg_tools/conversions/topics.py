"""The topic names, frames, status names and QoS profiles of the fuzzy_q_ros contract (docs/topics.md).

Every node takes them from here, so publishers and subscribers of one topic always agree on name and QoS.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SCAN_TOPIC = "/scan"
GOAL_TOPIC = "/goal"
STEP_TOPIC = "/fuzzy_q/step"
POSE_TOPIC = "/fuzzy_q/pose"
SCAN_SAMPLED_TOPIC = "/fuzzy_q/scan_sampled"
ARENA_TOPIC = "/fuzzy_q/arena"
CMD_VEL_TOPIC = "/cmd_vel"
EPISODE_TOPIC = "/fuzzy_q/episode"
SINGULAR_VALUES_TOPIC = "/fuzzy_q/singular_values"
REDUCTION_TOPIC = "/fuzzy_q/reduction"
CLOCK_TOPIC = "/clock"
RESET_TOPIC = "/fuzzy_q/reset"
DIAGNOSTICS_TOPIC = "/diagnostics"

ROBOT_FRAME = "base_link"
WORLD_FRAME = "world"
STEP_STATUS_NAME = "sim_node/step"
EPISODE_STATUS_NAME = "learner_node/episode"
REDUCTION_STATUS_NAME = "learner_node/reduction"


def reliable_qos(depth: int, durability: DurabilityPolicy) -> QoSProfile:
    """A RELIABLE, KEEP_LAST ``depth`` profile with ``durability``: every topic of the contract is one."""
    return QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=depth,
                      durability=durability)


STATE_QOS = reliable_qos(10, DurabilityPolicy.TRANSIENT_LOCAL)
"""State topics (/scan, /goal, /fuzzy_q/step, /episode, /singular_values, /reduction, /pose): publishers, and
subscribers that want the latest samples on joining."""

STATE_SUBSCRIPTION_QOS = reliable_qos(10, DurabilityPolicy.VOLATILE)
"""State topics, subscribers that want only samples published after they joined."""

COMMAND_QOS = reliable_qos(10, DurabilityPolicy.VOLATILE)
"""/cmd_vel: compatible with teleop tools."""

LOCKSTEP_READER_DEPTH = 100
"""History depth of the lockstep readers (the learner's /scan, /goal, /fuzzy_q/step, the sim's /cmd_vel): a burst
of up to this many messages from others on the domain cannot push the step's own sample out before it is taken."""

STATE_READER_QOS = reliable_qos(LOCKSTEP_READER_DEPTH, DurabilityPolicy.TRANSIENT_LOCAL)
"""The learner's subscriptions to the step topics (compatible with :data:`STATE_QOS` writers)."""

COMMAND_READER_QOS = reliable_qos(LOCKSTEP_READER_DEPTH, DurabilityPolicy.VOLATILE)
"""The sim's /cmd_vel subscription (compatible with :data:`COMMAND_QOS` writers)."""

CLOCK_QOS = reliable_qos(1, DurabilityPolicy.VOLATILE)
"""/clock publisher: serves rclpy's BEST_EFFORT TimeSource and reliable subscribers alike."""

ARENA_QOS = reliable_qos(1, DurabilityPolicy.TRANSIENT_LOCAL)
"""/fuzzy_q/arena: the latest episode's scene, latched for late subscribers."""

DIAGNOSTICS_QOS = reliable_qos(10, DurabilityPolicy.VOLATILE)
"""/diagnostics: each node's counters at 1 Hz."""

RESET_QOS = reliable_qos(10, DurabilityPolicy.VOLATILE)
"""/fuzzy_q/reset: episode requests to the realtime sim; a request is for now, not for a sim that joins later."""

TRAINING_TOPICS: dict[str, tuple[str, QoSProfile]] = {
    SCAN_TOPIC: ("sensor_msgs/msg/LaserScan", STATE_QOS),
    GOAL_TOPIC: ("sensor_msgs/msg/LaserScan", STATE_QOS),
    STEP_TOPIC: ("diagnostic_msgs/msg/DiagnosticArray", STATE_QOS),
    CMD_VEL_TOPIC: ("geometry_msgs/msg/TwistStamped", COMMAND_QOS),
    POSE_TOPIC: ("geometry_msgs/msg/PoseStamped", STATE_QOS),
    SCAN_SAMPLED_TOPIC: ("sensor_msgs/msg/LaserScan", STATE_QOS),
    ARENA_TOPIC: ("visualization_msgs/msg/MarkerArray", ARENA_QOS),
    EPISODE_TOPIC: ("diagnostic_msgs/msg/DiagnosticArray", STATE_QOS),
    SINGULAR_VALUES_TOPIC: ("std_msgs/msg/Float64MultiArray", STATE_QOS),
    REDUCTION_TOPIC: ("diagnostic_msgs/msg/DiagnosticArray", STATE_QOS),
    DIAGNOSTICS_TOPIC: ("diagnostic_msgs/msg/DiagnosticArray", DIAGNOSTICS_QOS),
}
"""Every topic of the training graph with its type and the QoS its publishers offer: what ``fuzzy_q train --bag``
records. ``/clock`` is left out: the sim publishes it only while it has a subscriber (an extra message per step), and
its stamps are those of ``/scan``."""

"""ROS parameters of a node declared from one table of typed defaults, each with a ``ParameterDescriptor``, with
errors that name the parameter.

Every parameter of ``sim_node``, ``learner_node``, ``monitor_node`` and ``policy_node`` is declared with its
description (:data:`DESCRIPTIONS`), its type (the default's), for numbers the admissible range (:data:`RANGES`:
rclpy refuses an override outside it before the node reads it, so a value such as ``num_rays:=10000000``,
``control_period:=1e-12`` or the policy's ``max_linear_speed:=1.0e308`` stops the node at start-up, exit status 2,
instead of hanging or spinning it later) and ``read_only``: every parameter is read once at start-up, so changing
one on a running node is refused rather than silently ignored. An override of a name the node does not declare is
refused too. The ranges are wide, outer limits; the nodes' settings classes check the finer rules (e.g.
``obstacle_size_max >= obstacle_size_min``).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from typing import Any, NamedTuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools.conversions.scan import MAX_RING_BEAMS

INT64_MAX = 2**63 - 1
COUNT_MAX = 2**62
"""Upper limit of step and episode counts and budgets."""


class Range(NamedTuple):
    """The closed interval ``[low, high]`` a numeric parameter must lie in."""

    low: float
    high: float


DESCRIPTIONS: dict[str, dict[str, str]] = {
    "sim_node": {
        "mode": ("lockstep: one step per /cmd_vel; realtime: a timer every control_period steps with the last command "
                 "held"),
        "topics": ("fuzzy_q: the project's topics; standard (realtime only): a robot's /scan, /odom, /clock and "
                   "/cmd_vel, episodes started by /fuzzy_q/reset and /goal_pose"),
        "stamped": "topics standard: /cmd_vel is geometry_msgs/TwistStamped instead of Twist",
        "real_time_factor": "realtime: sim seconds per wall second (a tick every control_period / real_time_factor s)",
        "pose_every_n_steps": ("publish /fuzzy_q/pose and /fuzzy_q/scan_sampled every N steps of an episode and at "
                               "every episode end (1 = every step), ≥ 1"),
        "arena_size": "inner side of the square walled arena (m)",
        "layout": ("random (obstacle_count obstacles redrawn every episode), cluttered (14 smaller obstacles, 0.3–0.45 "
                   "m, redrawn every episode), corridor (two fixed walls forming a corridor), empty, or mixed (each "
                   "episode random with 4–10 obstacles, cluttered or corridor, drawn from its seed); start and goal "
                   "are drawn from the episode seed in every layout"),
        "obstacle_count": "obstacles of the random layout, ≥ 0",
        "obstacle_size_min": "smallest cylinder radius / box half side (m), > 0",
        "obstacle_size_max": "largest cylinder radius / box half side (m), ≥ obstacle_size_min",
        "box_fraction": "probability that a random obstacle is a box rather than a cylinder, in [0, 1]",
        "min_gap": ("least gap between obstacles' bounding circles and between an obstacle and a wall (m); must exceed "
                    "the robot's diameter, so start and goal stay connected"),
        "clearance": "least free distance around the robot's disc at the start and at the goal (m)",
        "min_start_goal_distance": "least distance between start and goal (m)",
        "random_start_yaw": "start heading uniform in [-π, π) (else 0)",
        "robot": ("omni (the commanded (vx, vy) is the velocity) or diff_drive (unicycle: vx along the heading, "
                  "clipped to ±max_speed, and wz; vy ignored, counted clamped)"),
        "robot_radius": "radius of the robot's cylinder (m)",
        "control_period": "duration of one step (s); stamps are step_counter × control_period",
        "max_speed": ("largest planar speed (m/s); faster commands are scaled down keeping their direction (counted "
                      "clamped)"),
        "max_yaw_rate": "largest yaw-rate magnitude (rad/s); larger ones are clipped (counted clamped)",
        "goal_radius": "the goal is reached when the step's path passes within this distance of the goal point (m)",
        "step_limit": "steps after which the episode is truncated (outcome timeout)",
        "num_rays": "number K of rays, at robot-frame angles -π + 2π·i/K",
        "ray_range": "largest distance a ray measures (m); /scan range_max",
        "ray_range_min": ("smallest distance a ray measures (m), < ray_range; /scan range_min, a nearer return is "
                          "-inf (REP 117)"),
        "ray_noise_std": ("standard deviation of Gaussian noise on returns (m), from the episode's seeded generator; 0 "
                          "for none"),
        "reward_goal": "reward of the step that reaches the goal",
        "reward_collision": "reward of the step that collides",
        "progress_weight": ("weight of the progress towards the goal (m) in the shaping reward of the other steps (0 "
                            "and step_cost 0: the paper's pure reinforcement signal)"),
        "step_cost": "constant subtracted from the shaping reward of every other step",
        "sweep_spacing": "largest distance between two collision tests along a step's path (m), ≤ robot_radius",
        "seed": "seed of the sequence of episode seeds",
    },
    "learner_node": {
        "mode": "train (eq. 7, ε-greedy or Boltzmann exploration) or eval (greedy, no learning)",
        "rule_base": ("full; reduced (the HOSVD of a full checkpoint to reduction_ranks, or a reduced checkpoint as it "
                      "is); reduced_adaptive (learning in the reduced form, ranks grow, §3.2)"),
        "checkpoint_in": ("checkpoint to resume from ('': a fresh, zero rule base); required in eval mode; its "
                          "partitions must match the state-design parameters"),
        "checkpoint_out": "written every checkpoint_every_episodes episodes and at shutdown (train mode; '': never)",
        "checkpoint_every_episodes": "episodes between checkpoints; 0 = only at shutdown",
        "checkpoint_every_seconds": ("also checkpoint at the first episode end this much wall time (s) after the last "
                                     "checkpoint, so a learner killed without warning loses at most that much "
                                     "learning; "
                                     "0 = by episodes only"),
        "reduce_every_episodes": ("publish the HOSVD singular values and the reduction report every N episodes; 0 = "
                                  "never"),
        "reduction_ranks": ("HOSVD ranks per mode: the 8 sectors (the rear three at rank 2), goal distance, memory, "
                            "then the action mode (decisions/0008-default-ranks.md)"),
        "reduce_after_steps": ("reduced_adaptive: learn on the full rule base for this many steps, then reduce to "
                               "reduction_ranks at the next episode end (0: reduce at once, or start from "
                               "checkpoint_in)"),
        "growth_threshold": ("reduced_adaptive: ‖R_n‖_F (Q̃ units) of a mode's accumulated unrepresented update that "
                             "grows its rank by one"),
        "max_ranks": "reduced_adaptive: rank cap per mode ([0]: the mode sizes)",
        "max_parameters": "reduced_adaptive: stored-parameter budget for rank growth (0 = none)",
        "residual_sketch": ("reduced_adaptive: width p of the random sketches of the unrepresented updates that "
                            "decide growth, O(Σ I_n p) per step (0: the exact accumulators)"),
        "refine_every_episodes": ("reduced_adaptive: every N episodes insert a new antecedent set where the measured "
                                  "residual is largest (Method 2 refine step; 0 = never). A refined rule base no "
                                  "longer "
                                  "matches the state design and cannot be resumed with checkpoint_in"),
        "num_rays": "expected /scan beam count; other lengths are rejected",
        "pairing_window": "incomplete steps kept while waiting for their other messages",
        "latency_window": "steps in the decision-latency percentiles on /diagnostics",
        "rolling_window": "episodes in the rolling rates on /fuzzy_q/episode",
        "episode_subscribers": ("hold the first command until /fuzzy_q/episode has this many matched subscriptions, so "
                                "they see every episode report (fuzzy_q train sets 2: its own and the monitor's)"),
        "max_steps": ("budget: at the first episode end at or after this many transitions stop commanding, checkpoint, "
                      "report budget_reached (0 = none)"),
        "max_episodes": "budget in episodes, same behaviour (0 = none)",
        "max_seconds": "budget in wall time since the first command, same behaviour (0.0 = none)",
        "sectors": "number S of goal-aligned clearance sectors (≥ 1)",
        "clearance_centres": "Ruspini centres of each sector clearance (m): touching, within two steps, free",
        "distance_centres": "Ruspini centres of the goal distance (m); the first two bracket the 0.3 m goal radius",
        "memory": "previous motion heading relative to the goal bearing as the last state dimension",
        "memory_centres": "Ruspini centres of the memory dimension (rad)",
        "progress": ("the progress deficit (goal distance minus the episode's smallest so far, m) as a state dimension "
                     "after the memory"),
        "progress_centres": "Ruspini centres of the progress deficit (m)",
        "side": ("the follow side (+1 left, -1 right, 0 while no ground is lost; held until the deficit is 0 again) as "
                 "the last state dimension"),
        "side_centres": "Ruspini centres of the follow side",
        "actions": "number U of goal-relative headings -π + 2π·u/U (≥ 2)",
        "robot_radius": "subtracted from the ranges to give clearances (m)",
        "max_speed": "speed of every action (m/s)",
        "robot": ("the robot the actions command: omni (translate along the heading) or diff_drive (turn-then-drive; "
                  "the memory dimension is the heading it still turns to, relative to the goal)"),
        "max_yaw_rate": "diff_drive: the largest yaw rate of a command (rad/s)",
        "control_period": "diff_drive: the duration of one command (s), over which it turns onto its heading",
        "discount": "γ of eq. 7, in [0, 1]",
        "step_size": "α of eq. 7 (its initial value under the visits schedule), in (0, 1]",
        "step_size_schedule": ("constant: α everywhere; visits: α / (1 + n)^exponent per rule-action, n its summed "
                               "firing strength; steps: α / (1 + t / step_size_horizon)^exponent at learning step "
                               "t. In the reduced forms visits counts in a rank-one model of the counts"),
        "step_size_exponent": "decay exponent of the visits and steps schedules, in (0, 1]",
        "step_size_horizon": "learning steps over which the steps schedule's α falls to α / 2^exponent, ≥ 1",
        "exploration": "epsilon (ε-greedy, linear ε schedule) or boltzmann (softmax of Q̃ / temperature)",
        "epsilon_start": "ε at global step 0",
        "epsilon_end": "ε after epsilon_decay_steps steps and from then on",
        "epsilon_decay_steps": ("steps over which ε falls linearly: half of the default 300,000-step run (fuzzy_q "
                                "train "
                                "sets it to half of its --steps)"),
        "temperature": "Boltzmann temperature τ (Q̃ units), > 0",
        "trace_decay": "λ of Watkins's Q(λ), in [0, 1); 0 switches eligibility traces off",
        "trace_cutoff": "trace entries whose weight (γλ)^age falls below this are dropped",
        "seed": "seed of the exploration generator",
        "replay_ratio": ("transitions replayed from the buffer after each learning step (eq. 7, current step sizes, no "
                         "visit counted; 0: no replay)"),
        "replay_capacity": "transitions the replay buffer holds (the newest)",
        "n_step": ("n of the multi-step target: the update of a step bootstraps from max Q̃ n steps later with the n "
                   "rewards between, truncated at the episode's end (1: eq. 7's one-step target)"),
    },
    "episode_runner": {
        "first_seed": "seed of the first episode; episode i runs on seed first_seed + i (the seeds of fuzzy_q eval)",
        "episodes": "episodes to run, ≥ 1",
        "goal_subscribers": ("matched subscriptions of /goal_pose to wait for before the first episode (the sim and "
                             "the driver)"),
        "stall_timeout": "wall time (s) without a status of the current episode after which the run is stalled",
        "odom_frame": "header.frame_id of the goals: the sim's odometry frame",
    },
    "monitor_node": {
        "bind_address": ("address the live gRPC server and web viewer listen on (127.0.0.1: this host only; 0.0.0.0: "
                         "every interface)"),
        "recording_path": ".rrd file written during the run ('': none, then serve_web_viewer must be true)",
        "serve_web_viewer": "also host a gRPC server and a web viewer, both bound to 127.0.0.1",
        "web_viewer_port": "port of the web viewer (http://127.0.0.1:9090)",
        "grpc_port": "the viewer's data connection (rerun+http://127.0.0.1:9876/proxy)",
        "arena_every_n_steps": ("draw robot, trail and rays every N received poses (with pose_every_n_steps 5: about "
                                "every 10 steps); the trail keeps every pose; ≥ 1"),
        "robot_radius": "drawn size of the robot (m)",
    },
}
"""Node name -> parameter name -> what it means (as in docs/nodes.md)."""

_PORT = Range(1, 65535)
_RATIO = Range(0.0, 1.0)
_LENGTH = Range(1e-3, 1e3)
"""Lengths in metres."""
RANGES: dict[str, dict[str, Range]] = {
    "sim_node": {
        "pose_every_n_steps": Range(1, COUNT_MAX), "real_time_factor": Range(1e-3, 1e3), "arena_size": _LENGTH,
        "obstacle_count": Range(0, 256),
        "obstacle_size_min": _LENGTH, "obstacle_size_max": _LENGTH, "box_fraction": _RATIO, "min_gap": _LENGTH,
        "clearance": Range(0.0, 1e3), "min_start_goal_distance": Range(0.0, 1e3), "robot_radius": _LENGTH,
        "control_period": Range(1e-4, 60.0), "max_speed": Range(1e-3, 1e3), "max_yaw_rate": Range(0.0, 1e3),
        "goal_radius": _LENGTH, "step_limit": Range(1, 10**7), "num_rays": Range(1, MAX_RING_BEAMS),
        "ray_range": _LENGTH, "ray_range_min": Range(0.0, 1e3),
        "ray_noise_std": Range(0.0, 1e3), "reward_goal": Range(-1e3, 1e3), "reward_collision": Range(-1e3, 1e3),
        "progress_weight": Range(-1e3, 1e3), "step_cost": Range(-1e3, 1e3), "sweep_spacing": Range(1e-3, 1e3),
        "seed": Range(0, INT64_MAX),
    },
    "learner_node": {
        "checkpoint_every_episodes": Range(0, COUNT_MAX), "checkpoint_every_seconds": Range(0.0, 1e9),
        "reduce_every_episodes": Range(0, COUNT_MAX), "num_rays": Range(1, MAX_RING_BEAMS),
        "pairing_window": Range(1, 4096),
        "latency_window": Range(1, 10**7), "rolling_window": Range(1, 10**7), "episode_subscribers": Range(0, 1024),
        "max_steps": Range(0, COUNT_MAX), "max_episodes": Range(0, COUNT_MAX), "max_seconds": Range(0.0, 1e12),
        "reduce_after_steps": Range(0, COUNT_MAX), "growth_threshold": Range(0.0, 1e12),
        "max_parameters": Range(0, COUNT_MAX), "residual_sketch": Range(0, 4096),
        "refine_every_episodes": Range(0, COUNT_MAX), "sectors": Range(1, 64),
        "actions": Range(1, 4096), "robot_radius": _LENGTH, "max_speed": Range(1e-3, 1e3), "discount": _RATIO,
        "max_yaw_rate": Range(1e-3, 1e3), "control_period": Range(1e-4, 60.0),
        "step_size": _RATIO, "step_size_exponent": Range(0.0, 10.0),
        "step_size_horizon": Range(1, COUNT_MAX), "epsilon_start": _RATIO, "epsilon_end": _RATIO,
        "epsilon_decay_steps": Range(0, COUNT_MAX), "temperature": Range(0.0, 1e12), "trace_decay": _RATIO,
        "trace_cutoff": _RATIO, "seed": Range(0, INT64_MAX), "replay_ratio": Range(0, 1024),
        "replay_capacity": Range(1, 10**7), "n_step": Range(1, 1000),
    },
    "episode_runner": {
        "first_seed": Range(0, INT64_MAX), "episodes": Range(1, COUNT_MAX), "goal_subscribers": Range(0, 1024),
        "stall_timeout": Range(1e-3, 1e6),
    },
    "monitor_node": {
        "web_viewer_port": _PORT, "grpc_port": _PORT, "arena_every_n_steps": Range(1, COUNT_MAX),
        "robot_radius": _LENGTH,
    },
    "policy_node": {
        "control_period": Range(1e-4, 60.0), "input_timeout": Range(1e-3, 1e6), "goal_tolerance": Range(0.0, 1e3),
        "max_linear_speed": Range(1e-3, 1e3), "max_angular_speed": Range(1e-3, 1e3),
        "unseen_clearance": Range(0.0, 1e3), "scan_yaw": Range(-math.tau, math.tau), "latency_window": Range(1, 10**7),
        "sectors": Range(1, 64), "actions": Range(1, 4096), "robot_radius": _LENGTH,
    },
}
"""Node name -> parameter name -> its admissible interval (numbers only)."""


def descriptor(node_name: str, name: str, default: Any) -> ParameterDescriptor:
    """The read-only descriptor of parameter ``name`` of node ``node_name``: its description and, for an int or
    float with an entry in :data:`RANGES`, its range."""
    described = ParameterDescriptor(name=name, description=DESCRIPTIONS.get(node_name, {}).get(name, ""),
                                    read_only=True)
    limits = RANGES.get(node_name, {}).get(name)
    if limits is not None and isinstance(default, bool):
        raise FuzzyQError(f"parameter {name}: a range is given for a bool")
    if limits is not None and isinstance(default, int):
        described.type = ParameterType.PARAMETER_INTEGER
        described.integer_range = [IntegerRange(from_value=int(limits.low), to_value=int(limits.high), step=1)]
    elif limits is not None and isinstance(default, float):
        described.type = ParameterType.PARAMETER_DOUBLE
        described.floating_point_range = [FloatingPointRange(from_value=float(limits.low),
                                                             to_value=float(limits.high), step=0.0)]
    return described


def declare(node: Node, name: str, default: Any, unset: bool = False) -> Any:
    """Declare ``name`` with its typed default and descriptor and return its value; a value of the wrong type or
    outside its range raises :class:`FuzzyQError` naming the parameter. With ``unset`` the parameter is declared
    with ``default``'s type but no value (rclpy's statically typed, uninitialised parameter): the value is None
    unless an override sets it, and the node derives it."""
    described = descriptor(node.get_name(), name, default)
    typed = Parameter.Type.from_parameter_value(default) if unset else default
    try:
        return node.declare_parameter(name, typed, described).value
    except InvalidParameterValueException:
        limits = RANGES[node.get_name()][name]
        value = node._parameter_overrides[name].value
        raise FuzzyQError(f"parameter {name}: {value!r} is outside its range [{_number(limits.low)}, "
                          f"{_number(limits.high)}]") from None
    except ParameterException as error:
        raise FuzzyQError(f"parameter {name}: {error}") from None


def _number(value: float) -> str:
    return str(value) if isinstance(value, int) else f"{value:g}"


def declare_all(node: Node, defaults: Mapping[str, Any], unset: Collection[str] = ()) -> dict[str, Any]:
    """Declare every parameter of ``defaults`` (name -> typed default; those named in ``unset`` with its type and
    no value, :func:`declare`), then refuse any override of a parameter that is not among them (rclpy would ignore
    it silently); returns name -> value (None for an ``unset`` one no override sets)."""
    values = {name: declare(node, name, default, name in unset) for name, default in defaults.items()}
    unknown = sorted(set(node._parameter_overrides) - set(node._parameters))
    if unknown:
        raise FuzzyQError(f"unknown parameter(s) {', '.join(unknown)} (see config/{node.get_name()}.yaml)")
    return values

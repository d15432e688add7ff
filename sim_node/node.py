"""`sim_node`: the navigation world (paper §3.3) as a ROS 2 node, a thin adapter over :class:`sim_node.world.World`.

Topics follow the contract of docs/topics.md (message building in :mod:`msg_tools.conversions`): every step
publishes ``/scan``, ``/goal``, ``/fuzzy_q/step`` and, while it has a subscriber, ``/clock`` with the same stamp
``step_counter * control_period`` (exact integer ns; ``step_counter`` counts every applied command, across
episodes, 0 for the first observation); every ``pose_every_n_steps`` steps and at every episode end also
``/fuzzy_q/pose`` and ``/fuzzy_q/scan_sampled``; every reset also ``/fuzzy_q/arena`` (before the reset
observation). The step's scan, goal and status are published, and ``/cmd_vel`` is taken, in serialized form
(:mod:`msg_tools.cdr`: no Python message objects on the lockstep path). The world is reset and the next arena
encoded as soon as an episode ends, so the command that starts the next episode only publishes them.
``/diagnostics`` carries the counters at 1 Hz (wall time). It subscribes ``/cmd_vel``.

Modes (parameter ``mode``):

- ``lockstep``: one step per command, and only for the command that answers the current observation: a
  ``/cmd_vel`` is a ``TwistStamped`` whose stamp names the observation it answers. A command stamped with the
  current observation's stamp is applied; any other is counted and ignored without stepping (``rejected_stale``:
  older than the current observation, ``rejected_duplicate``: a second answer to the observation just answered,
  ``rejected_future``: a stamp the sim has not published, ``rejected_malformed``: bytes that are not a
  TwistStamped), so extra commands from anyone on the domain cannot break one command = one step. The first
  observation is published once at start-up (state topics are TRANSIENT_LOCAL, so a learner that joins later still
  gets it). A command received after a terminal step starts the next episode: its velocity is ignored and the reset
  observation is published. A right-stamped command with a velocity the world refuses (non-finite, or a component
  beyond :data:`~sim_node.world_config.COMMAND_LIMIT`) still produces exactly one step, with zero velocity, so the
  learner is never deadlocked; it is logged (throttled) and counted (``rejected_non_finite``,
  ``rejected_out_of_range``).
- ``realtime``: a timer every ``control_period / real_time_factor`` wall seconds steps the world with the last
  command (zero until one arrives, zero after a rejected one), whatever its stamp; after a terminal step the next
  tick resets.

With ``topics: standard`` (realtime only) the sim is a robot on the standard topics of a TurtleBot3 simulation
instead (docs/deploy.md, decision 0019): every tick it publishes ``/clock`` (sim time), ``nav_msgs/Odometry`` on
``/odom`` (frame ``odom`` = the arena's world frame, child ``base_footprint``, pose and the twist of the step) and,
while the robot senses for a driver, the ring scan on ``/scan`` (sensor-data QoS, frame ``base_link``); it takes
``/cmd_vel`` as ``Twist``, or ``TwistStamped`` with ``stamped`` (the header is ignored). Episodes are run by an
episode runner: ``/fuzzy_q/reset`` (``std_msgs/UInt64``) resets the world to an episode seed at the next tick
(arena and ``reset`` status published, the robot still); the first ``/goal_pose`` after it starts the episode: the
held command is zeroed, the second tick after the goal publishes the first scan (a whole tick for the driver to
take the goal, which reaches it and the sim at about the same time), and from the tick after that every tick steps
the world with the latest command, so a driver that answers each scan within a tick drives exactly the lockstep
episode. After a terminal step the robot stands still (scans and odometry go on) until the next reset. A tick at
which no command came since the last scan is counted ``late_commands``; the time from a scan to the first command
after it is on ``/diagnostics`` (``command_latency_us_p50`` / ``_p99``). A timer callback sooner than
:data:`MIN_ANSWER_FRACTION` of a tick after the last scan (a late tick followed by an early one) is skipped
(``ticks_deferred``): a loaded machine slows sim time rather than rush the driver. ``/goal`` is not published: a
robot does not sense its goal.

If the command of the current observation has not come for :data:`REPUBLISH_AFTER_S`, the observation's
``/scan``, ``/goal`` and ``/fuzzy_q/step`` are published again (up to :data:`REPUBLISH_LIMIT` times, counted
``republished``), so a sample lost on the way (pushed out of a KEEP_LAST history by a flood) never deadlocks the
lockstep; the learner answers a repeated observation it has answered by sending its command again.

Counters: ``samples`` counts the published pairs of ``/fuzzy_q/pose`` and ``/fuzzy_q/scan_sampled``; ``commands`` =
``accepted`` + every ``rejected_*``; in lockstep ``steps`` + ``episodes`` - 1 (the first
reset needs no command) = ``accepted`` + ``rejected_non_finite`` + ``rejected_out_of_range``.

Parameters: every :class:`sim_node.world.WorldConfig` field under the same name and type, plus ``mode``,
``topics``, ``stamped``, ``real_time_factor`` and ``pose_every_n_steps``. An invalid value stops the node at
start-up with a message naming the parameter (exit status 2).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import asdict

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import UInt64
from visualization_msgs.msg import MarkerArray

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose
from msg_tools import conversions as cv
from msg_tools import hot_path
from msg_tools import standard as st
from msg_tools.parameters import declare_all
from sim_node.layouts import Layout
from sim_node.odometry import ZERO_TWIST, BodyTwist, body_twist
from sim_node.world import OBSTACLE_HEIGHT, CommandRejectedError, World, WorldConfig, WorldObservation, checked_velocity

MODES = ("lockstep", "realtime")
TOPIC_SETS = ("fuzzy_q", "standard")
"""``fuzzy_q``: the project's topics (/scan, /goal, /fuzzy_q/step, ...); ``standard``: a robot's (/scan, /odom,
/clock, /cmd_vel), realtime only."""
DEFAULT_REAL_TIME_FACTOR = 1.0
ODOM_FRAME = "odom"
"""``header.frame_id`` of /odom: the arena's world frame (its origin the arena centre, the same for every episode)."""
BASE_FRAME = "base_footprint"
"""``child_frame_id`` of /odom, as a TurtleBot3 names its base on the ground."""
LATENCY_WINDOW = 1000
"""Scans of the command-latency percentiles on /diagnostics."""
NODE_NAME = "sim_node"
DEFAULT_POSE_EVERY_N_STEPS = 5
REPUBLISH_AFTER_S = 1.0
"""Lockstep: wall time without the command of the current observation after which its ``/scan``, ``/goal`` and
``/fuzzy_q/step`` are published again (checked at the diagnostics rate), for a learner that lost one of them or
whose command was lost (a flood on the topic can push a sample out of a KEEP_LAST history)."""
REPUBLISH_LIMIT = 3
"""Times one observation is published again; after that the sim waits, and a stalled graph shows as such."""
COUNTERS = ("commands", "accepted", "rejected_stale", "rejected_duplicate", "rejected_future", "rejected_malformed",
            "rejected_non_finite", "rejected_out_of_range", "clamped", "steps", "episodes", "goal", "collision",
            "timeout", "republished", "samples")
STANDARD_COUNTERS = ("ticks", "ticks_deferred", "resets", "rejected_reset", "goal_poses", "rejected_goal_pose",
                     "late_commands")
"""The counters of ``topics: standard`` besides :data:`COUNTERS`."""
PHASES = ("waiting", "ready", "running", "ended")
"""``topics: standard``: reset, waiting for a goal; goal received, the second tick after it publishes the first
scan; stepping on every tick; terminal step done, standing still until the next reset."""
MIN_ANSWER_FRACTION = 0.5
"""``topics: standard``: the least share of a tick's wall time a driver has between a scan and the tick that applies
its answer. Under load a timer callback can come late and the next one early; one that comes sooner than this after
the last scan is skipped (counted ``ticks_deferred``), so sim time runs slower than ``real_time_factor`` rather than
the driver be given less time."""
FIRST_SCAN_AFTER_GOAL_TICKS = 2
"""``topics: standard``: the tick after a goal that publishes the episode's first scan: the second, so that a driver
has taken the goal before the scan it decides on (the goal reaches the sim and the driver at about the same time)."""


def node_parameters() -> dict[str, object]:
    """Every parameter of the node with its default: ``mode``, ``topics``, ``stamped``, ``real_time_factor``,
    ``pose_every_n_steps`` and every :class:`WorldConfig` field under the same name and type."""
    return {"mode": MODES[0], "topics": TOPIC_SETS[0], "stamped": False, "real_time_factor": DEFAULT_REAL_TIME_FACTOR,
            "pose_every_n_steps": DEFAULT_POSE_EVERY_N_STEPS, **asdict(WorldConfig())}


def arena_of(layout: Layout, walls: tuple, goal_radius: float) -> cv.Arena:
    """The episode's scene as a :class:`msg_tools.conversions.Arena` for ``/fuzzy_q/arena``."""
    cylinders = [(o.x, o.y, o.half_extents[0]) for o in layout.obstacles if o.kind == "cylinder"]
    boxes = [(o.x, o.y, *o.half_extents, o.yaw) for o in layout.obstacles if o.kind == "box"]
    return cv.Arena(cylinders, boxes, walls, layout.goal, goal_radius, OBSTACLE_HEIGHT, layout.name)


class SimNode(Node):
    """Steps a :class:`World` on ``/cmd_vel`` (lockstep) or on a timer (realtime) and publishes what it senses."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_all(self, node_parameters())
        self.mode, self.pose_every = values.pop("mode"), values.pop("pose_every_n_steps")
        self.topics, self.stamped = values.pop("topics"), values.pop("stamped")
        self.real_time_factor = values.pop("real_time_factor")
        if self.mode not in MODES:
            raise FuzzyQError(f"parameter mode must be one of {MODES}, got {self.mode!r}")
        if self.topics not in TOPIC_SETS:
            raise FuzzyQError(f"parameter topics must be one of {TOPIC_SETS}, got {self.topics!r}")
        if self.topics == "standard" and self.mode != "realtime":
            raise FuzzyQError("parameter topics: standard needs mode realtime (a robot does not wait for commands)")
        if self.pose_every < 1:
            raise FuzzyQError(f"parameter pose_every_n_steps must be >= 1, got {self.pose_every}")
        try:
            self.config = WorldConfig(**values)
        except FuzzyQError as error:
            raise FuzzyQError(f"parameter {error}") from None
        self.world = World(self.config)
        self._period_ns = round(self.config.control_period * 1e9)
        self._angle_min, self._angle_increment = cv.ring_angles(self.config.num_rays)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.step_counter = 0
        self._command = (0.0, 0.0, 0.0)
        self._observation: tuple[bytes, bytes, bytes] = (b"", b"", b"")
        """The serialized scan, goal and status of the current observation (what :meth:`republish` sends)."""
        self._published_at = time.monotonic()
        self._republished = 0
        standard = self.topics == "standard"
        self._scan_pub = self.create_publisher(LaserScan, cv.SCAN_TOPIC, st.SENSOR_QOS if standard else cv.STATE_QOS)
        if not standard:
            self._goal_pub = self.create_publisher(LaserScan, cv.GOAL_TOPIC, cv.STATE_QOS)
        self._step_pub = self.create_publisher(DiagnosticArray, cv.STEP_TOPIC, cv.STATE_QOS)
        self._pose_pub = self.create_publisher(PoseStamped, cv.POSE_TOPIC, cv.STATE_QOS)
        self._scan_sampled_pub = self.create_publisher(LaserScan, cv.SCAN_SAMPLED_TOPIC, cv.STATE_QOS)
        self._arena_pub = self.create_publisher(MarkerArray, cv.ARENA_TOPIC, cv.ARENA_QOS)
        self._clock_pub = self.create_publisher(Clock, cv.CLOCK_TOPIC, cv.CLOCK_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, cv.DIAGNOSTICS_QOS)
        self.hot = hot_path.HotCallbackGroup()
        self.create_timer(cv.DIAGNOSTICS_PERIOD_S, self.on_second)
        if standard:
            self._start_standard()
        else:
            self.create_subscription(TwistStamped, cv.CMD_VEL_TOPIC, self.on_command, cv.COMMAND_READER_QOS,
                                     callback_group=self.hot, raw=True)
            self._next_episode: tuple[object, MarkerArray] | None = self._prepare_episode(0)
            """The reset observation and arena of the next episode, prepared when the previous one ended."""
            self._start_episode()
            if self.mode == "realtime":
                self.create_timer(self.config.control_period / self.real_time_factor, self.on_tick)
        self.get_logger().info(
            f"{self.mode} world on the {self.topics} topics: layout {self.config.layout}, {self.config.num_rays} "
            f"rays, seed {self.config.seed}"
            + (f", real-time factor {self.real_time_factor:g}" if self.mode == "realtime" else "")
        )

    def _start_standard(self) -> None:
        """``topics: standard``: the robot's publishers and subscriptions, the first episode of the seed sequence
        (waiting for a goal) and the tick timer."""
        self.counters.update(dict.fromkeys(STANDARD_COUNTERS, 0))
        self._odom_pub = self.create_publisher(Odometry, st.ODOM_TOPIC, st.ODOM_QOS)
        self.create_subscription(TwistStamped if self.stamped else Twist, st.CMD_VEL_TOPIC, self.on_twist,
                                 st.GOAL_QOS)
        self.create_subscription(UInt64, cv.RESET_TOPIC, self.on_reset, cv.RESET_QOS)
        self.create_subscription(PoseStamped, st.GOAL_POSE_TOPIC, self.on_goal_pose, st.GOAL_QOS)
        self.phase = PHASES[0]
        self._pending_seed: int | None = None
        self._held: WorldObservation = self.world.reset()
        """The observation the robot stands at (republished while it does not move)."""
        self._twist: BodyTwist = ZERO_TWIST
        self._first_scan_tick = 0
        self._wall_period = self.config.control_period / self.real_time_factor
        self._not_before = 0.0
        """time.monotonic() before which a tick is deferred (:data:`MIN_ANSWER_FRACTION`)."""
        self._scan_sent_at: float | None = None
        """perf_counter of the last scan published for a decision, until a command comes after it."""
        self.latencies: deque[float] = deque(maxlen=LATENCY_WINDOW)
        self._begin_standard_episode()
        self.create_timer(self._wall_period, self.on_standard_tick)

    def on_command(self, msg: TwistStamped | bytes) -> None:
        """A ``/cmd_vel`` command (serialized as the subscription takes it, or a message): in lockstep mode the next
        step if it answers the current observation (else counted and ignored), in realtime mode the held command."""
        self.counters["commands"] += 1
        try:
            command = cv.decode_command(msg)
        except FuzzyQError as error:
            self._refuse("malformed", error)
            if self.mode == "realtime":
                self._command = (0.0, 0.0, 0.0)
            return
        if self.mode == "lockstep":
            current = self.step_counter * self._period_ns
            if command.stamp_ns != current:
                if command.stamp_ns > current:
                    reason = "future"
                else:
                    reason = "duplicate" if command.stamp_ns == current - self._period_ns else "stale"
                self._refuse(reason, f"stamped {command.stamp_ns} ns, the current observation is {current} ns")
                return
        try:
            velocity = checked_velocity(command.velocity)
            self.counters["accepted"] += 1
        except CommandRejectedError as error:
            self._refuse(error.reason, error)
            velocity = (0.0, 0.0, 0.0)
        if self.mode == "lockstep":
            self.advance(velocity)
        else:
            self._command = velocity

    def _refuse(self, reason: str, error: object) -> None:
        """Count and log (throttled) a refused command."""
        self.counters[f"rejected_{reason}"] += 1
        self.get_logger().warning(f"rejected /cmd_vel ({reason}): {error}", throttle_duration_sec=1.0)

    def on_tick(self) -> None:
        """Realtime mode: one step with the held command."""
        self.advance(self._command)

    def on_twist(self, msg: Twist | TwistStamped) -> None:
        """``topics: standard``: a /cmd_vel becomes the held command (zero if the world refuses its velocity)."""
        self.counters["commands"] += 1
        if self._scan_sent_at is not None:
            self.latencies.append(time.perf_counter() - self._scan_sent_at)
            self._scan_sent_at = None
        try:
            self._command = checked_velocity(st.decode_twist(msg))
            self.counters["accepted"] += 1
        except CommandRejectedError as error:
            self._refuse(error.reason, error)
            self._command = (0.0, 0.0, 0.0)

    def on_reset(self, msg: UInt64) -> None:
        """``topics: standard``: the episode of the requested seed starts at the next tick."""
        try:
            self._pending_seed = cv.decode_reset(msg)
        except FuzzyQError as error:
            self.counters["rejected_reset"] += 1
            self.get_logger().warning(f"rejected {cv.RESET_TOPIC}: {error}", throttle_duration_sec=1.0)
            return
        self.counters["resets"] += 1

    def on_goal_pose(self, msg: PoseStamped) -> None:
        """``topics: standard``: a goal in the odometry frame starts the episode that waits for one."""
        try:
            goal = st.decode_pose_stamped(msg)
            if goal.frame_id != ODOM_FRAME:
                raise FuzzyQError(f"frame {goal.frame_id!r}, expected {ODOM_FRAME!r}")
        except FuzzyQError as error:
            self.counters["rejected_goal_pose"] += 1
            self.get_logger().warning(f"rejected {st.GOAL_POSE_TOPIC}: {error}", throttle_duration_sec=1.0)
            return
        self.counters["goal_poses"] += 1
        if self.phase == "waiting":
            self.phase = "ready"
            self._first_scan_tick = self.step_counter + FIRST_SCAN_AFTER_GOAL_TICKS
            self._command = (0.0, 0.0, 0.0)

    def on_standard_tick(self) -> None:
        """``topics: standard``: one tick of sim time (module docstring): a requested reset, the first scan of an
        episode, a world step with the held command, or a robot standing still."""
        if time.monotonic() < self._not_before:
            self.counters["ticks_deferred"] += 1
            return
        self.step_counter += 1
        self.counters["ticks"] += 1
        if self._pending_seed is not None:
            seed, self._pending_seed = self._pending_seed, None
            self._held = self.world.reset(seed)
            self._begin_standard_episode()
            return
        if self.phase == "running":
            self._standard_step()
            return
        first_scan = self.phase == "ready" and self.step_counter >= self._first_scan_tick
        self._twist = ZERO_TWIST
        self._publish_robot(self._held, scan=self.phase == "ended" or first_scan)
        if first_scan:
            self.phase = "running"

    def _begin_standard_episode(self) -> None:
        """Publish the new episode's arena, its reset status and the robot's odometry (no scan yet); wait for a goal."""
        self.counters["episodes"] += 1
        self.phase = "waiting"
        self._twist = ZERO_TWIST
        self._scan_sent_at = None
        stamp_ns = self.step_counter * self._period_ns
        self._arena_pub.publish(cv.encode_arena(arena_of(self.world.layout, self.world.walls,
                                                         self.config.goal_radius), stamp_ns))
        self._publish_robot(self._held, scan=False)
        self._step_pub.publish(cv.serialize_step(cv.StepStatus("reset", self.world.episode, 0, 0.0, False, False,
                                                               stamp_ns)))
        self._publish_samples(self._held, stamp_ns, None)

    def _standard_step(self) -> None:
        """One world step with the held command; its odometry, scan and status."""
        if self._scan_sent_at is not None:
            self.counters["late_commands"] += 1
        before = PlanarPose(*self._held.pose.tolist())
        obs, reward, terminated, truncated, info = self.world.step(self._command)
        self.counters["steps"] += 1
        self.counters["clamped"] += info["clamped"]
        self._twist = body_twist(before, PlanarPose(*obs.pose.tolist()), self.config.control_period)
        self._held = obs
        scan = self._publish_robot(obs, scan=True)
        stamp_ns = self.step_counter * self._period_ns
        self._step_pub.publish(cv.serialize_step(cv.StepStatus(info["outcome"], self.world.episode, info["step"],
                                                               reward, terminated, truncated, stamp_ns)))
        if terminated or truncated:
            self.counters[info["outcome"]] += 1
            self.phase = "ended"
        if info["step"] % self.pose_every == 0 or terminated or truncated:
            self._publish_samples(obs, stamp_ns, scan)

    def _publish_robot(self, obs: WorldObservation, *, scan: bool) -> bytes | None:
        """What the robot's drivers publish at this tick: /clock, /odom and (``scan``) /scan; returns the scan."""
        stamp_ns = self.step_counter * self._period_ns
        self._clock_pub.publish(Clock(clock=cv.ns_to_stamp(stamp_ns)))
        x, y, yaw = obs.pose.tolist()
        self._odom_pub.publish(st.encode_odometry(x, y, yaw, stamp_ns=stamp_ns, frame_id=ODOM_FRAME,
                                                  child_frame_id=BASE_FRAME, twist=self._twist))
        if not scan:
            return None
        data = self._serialize_scan(obs, stamp_ns)
        self._scan_pub.publish(data)
        self._scan_sent_at = time.perf_counter()
        self._not_before = time.monotonic() + MIN_ANSWER_FRACTION * self._wall_period
        return data

    def _serialize_scan(self, obs: WorldObservation, stamp_ns: int) -> bytes:
        """The serialized ring scan of ``obs`` (frame ``base_link``: the rays start at the robot centre)."""
        cfg = self.config
        return cv.serialize_scan(obs.scan_ranges, angle_min=self._angle_min, angle_increment=self._angle_increment,
                                 range_min=cfg.ray_range_min, range_max=cfg.ray_range, stamp_ns=stamp_ns,
                                 scan_time=cfg.control_period)

    def _publish_samples(self, obs: WorldObservation, stamp_ns: int, scan: bytes | None) -> None:
        """/fuzzy_q/pose and /fuzzy_q/scan_sampled for the monitor (the scan serialized here if not given)."""
        x, y, yaw = obs.pose
        self._pose_pub.publish(cv.encode_pose(x, y, yaw, stamp_ns))
        self._scan_sampled_pub.publish(scan if scan is not None else self._serialize_scan(obs, stamp_ns))
        self.counters["samples"] += 1

    def advance(self, command: tuple[float, float, float]) -> None:
        """Apply one command: the next episode's reset after a terminal step, else one world step."""
        self.step_counter += 1
        if self._next_episode is not None:
            self._start_episode()
            return
        obs, reward, terminated, truncated, info = self.world.step(command)
        self.counters["steps"] += 1
        self.counters["clamped"] += info["clamped"]
        terminal = terminated or truncated
        if terminal:
            self.counters[info["outcome"]] += 1
        self._publish(obs, info["outcome"], info["step"], reward, terminated=terminated, truncated=truncated)
        if terminal:
            self._next_episode = self._prepare_episode((self.step_counter + 1) * self._period_ns)

    def _prepare_episode(self, stamp_ns: int) -> tuple[object, MarkerArray]:
        """Reset the world for the next episode and build its arena message with the stamp of the step that will
        start it. Called right after a terminal step is published, so that the reset's pybullet work and the arena
        encoding are off the path from the next command to the reset observation; nothing is published yet."""
        obs = self.world.reset()
        return obs, cv.encode_arena(arena_of(self.world.layout, self.world.walls, self.config.goal_radius), stamp_ns)

    def _start_episode(self) -> None:
        """Publish the prepared episode: its arena, then its reset observation."""
        (obs, arena), self._next_episode = self._next_episode, None
        self.counters["episodes"] += 1
        self._arena_pub.publish(arena)
        self._publish(obs, "reset")

    def _publish(
        self, obs: object, outcome: str, step: int = 0, reward: float = 0.0, *, terminated: bool = False,
        truncated: bool = False,
    ) -> None:
        stamp_ns = self.step_counter * self._period_ns
        scan = self._serialize_scan(obs, stamp_ns)
        goal = cv.serialize_goal(obs.goal_bearing, obs.goal_distance, range_max=self.config.arena_diagonal,
                                 stamp_ns=stamp_ns)
        status = cv.serialize_step(cv.StepStatus(outcome, self.world.episode, step, reward, terminated, truncated,
                                                 stamp_ns))
        self._scan_pub.publish(scan)
        self._goal_pub.publish(goal)
        self._step_pub.publish(status)
        self._observation = scan, goal, status
        self._published_at = time.monotonic()
        self._republished = 0
        if self._clock_pub.get_subscription_count():
            self._clock_pub.publish(Clock(clock=cv.ns_to_stamp(stamp_ns)))
        if step % self.pose_every == 0 or terminated or truncated:
            self._publish_samples(obs, stamp_ns, scan)

    def on_second(self) -> None:
        """1 Hz: :meth:`republish` if due, publish the counters."""
        self.republish()
        self.publish_diagnostics()

    def republish(self) -> None:
        """Lockstep: publish the current observation's scan, goal and status again when its command has not come for
        :data:`REPUBLISH_AFTER_S` (at most :data:`REPUBLISH_LIMIT` times; counted ``republished``), once a learner has
        answered an observation (not while the graph starts)."""
        if (self.mode != "lockstep" or not self.counters["accepted"] or self._republished >= REPUBLISH_LIMIT
                or time.monotonic() - self._published_at < REPUBLISH_AFTER_S):
            return
        scan, goal, status = self._observation
        self._scan_pub.publish(scan)
        self._goal_pub.publish(goal)
        self._step_pub.publish(status)
        self._published_at = time.monotonic()
        self._republished += 1
        self.counters["republished"] += 1

    def publish_diagnostics(self) -> None:
        """The counters on ``/diagnostics`` (status ``sim_node``, message = mode), with ``topics: standard`` also
        the command-latency percentiles (µs) once a command has answered a scan."""
        stamp_ns = self.step_counter * self._period_ns
        counters = dict(self.counters)
        if self.topics == "standard" and self.latencies:
            p50, p99 = np.percentile(np.fromiter(self.latencies, float), [50, 99])
            counters["command_latency_us_p50"], counters["command_latency_us_p99"] = round(p50 * 1e6), round(p99 * 1e6)
        self._diagnostics_pub.publish(cv.encode_counters(NODE_NAME, counters, stamp_ns, self.mode))

    def destroy_node(self) -> None:
        self.world.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Console script ``sim_node``: spin a :class:`SimNode` (lean path in lockstep); an invalid parameter exits 2."""
    hot_path.run_node(SimNode, NODE_NAME, args, lean=lambda node: node.mode == "lockstep")


if __name__ == "__main__":
    main()

"""`episode_runner`: chosen episodes of the realtime sim on the standard topics, driven by whatever drives the robot,
counted as success, collision or timeout; the stand-in for the person or test harness that gives a robot its goals.

For each seed ``first_seed, first_seed + 1, …`` (``episodes`` of them) the runner asks the sim for that episode on
``/fuzzy_q/reset`` (``std_msgs/UInt64``), reads its goal from the episode's ``/fuzzy_q/arena`` (the sim's world frame
is its odometry frame), places it on ``/goal_pose`` (``geometry_msgs/PoseStamped`` in ``odom_frame``) and watches
the sim's ``/fuzzy_q/step`` statuses until the episode's terminal one: ``goal`` (success), ``collision`` or
``timeout``. The episode of a request is the first ``reset`` status after it that is stamped later than every status
seen before (the sim's stamps only grow), and its arena is the one with the same stamp; statuses of other episodes
are counted and ignored. These are
the episodes :func:`fuzzy_q_ros.navigation.evaluation.evaluate` plays in process on the same seeds, so the two
success rates compare the driver on DDS with the lockstep evaluation of the same checkpoint.

The runner starts once ``/fuzzy_q/reset`` has a subscriber, ``/goal_pose`` has ``goal_subscribers`` (the sim and the
driver) and the sim's status and arena topics have a publisher. A status or arena it cannot decode is rejected with a
logged reason and a counter (``rejected <topic>: malformed``), never fatal. When no status of the current episode
comes for ``stall_timeout`` seconds of wall time, the run is ``stalled`` (a sim or driver that died or froze) and
stops, reported as such. ``/diagnostics`` carries the counters at 1 Hz (status ``episode_runner``, message: the
phase). The console script prints the result as one JSON object on stdout and exits 0 when every episode ended, 1
when the run stalled, 2 on an invalid parameter.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any, NamedTuple

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import UInt64
from visualization_msgs.msg import MarkerArray

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import EVAL_SEED
from msg_tools import conversions as cv
from msg_tools import hot_path, rejections
from msg_tools import standard as st
from msg_tools.parameters import declare_all

NODE_NAME = "episode_runner"
POLL_PERIOD_S = 0.05
"""Wall-time period of the runner's own checks (connections, stalls)."""
TERMINAL = ("goal", "collision", "timeout")
PHASES = ("connecting", "resetting", "driving", "done", "stalled")
"""Waiting for the sim and the driver; waiting for the requested episode's reset and arena; waiting for its end;
every episode ended; no status for ``stall_timeout``."""


@dataclass(frozen=True)
class RunnerSettings:
    """The runner's parameters; validated on construction."""

    first_seed: int = EVAL_SEED
    """Seed of the first episode; episode i runs on seed ``first_seed + i`` (the seeds of ``fuzzy_q eval``)."""
    episodes: int = 50
    """Episodes to run, >= 1."""
    goal_subscribers: int = 2
    """Matched subscriptions of ``/goal_pose`` to wait for before the first episode (the sim and the driver)."""
    stall_timeout: float = 30.0
    """Wall time (s) without a status of the current episode after which the run is stalled, > 0."""
    odom_frame: str = "odom"
    """``header.frame_id`` of the goals: the sim's odometry frame."""

    def __post_init__(self) -> None:
        if self.first_seed < 0 or self.first_seed + self.episodes - 1 > cv.MAX_SEED:
            raise FuzzyQError(f"first_seed must be >= 0 with every seed within {cv.MAX_SEED}, got {self.first_seed}")
        if self.episodes < 1:
            raise FuzzyQError(f"episodes must be >= 1, got {self.episodes}")
        if self.goal_subscribers < 0:
            raise FuzzyQError(f"goal_subscribers must be >= 0, got {self.goal_subscribers}")
        if not (math.isfinite(self.stall_timeout) and self.stall_timeout > 0.0):
            raise FuzzyQError(f"stall_timeout must be a finite number > 0, got {self.stall_timeout!r}")
        if not self.odom_frame:
            raise FuzzyQError("odom_frame must not be empty")


def runner_parameters() -> dict[str, Any]:
    """Every parameter of the runner with its default: the fields of :class:`RunnerSettings`."""
    return {field.name: field.default for field in dataclasses.fields(RunnerSettings)}


class EpisodeOutcome(NamedTuple):
    """One finished episode: its ``seed``, the sim's episode index, its ``outcome`` (:data:`TERMINAL`) and its
    length in ``steps``."""

    seed: int
    episode: int
    outcome: str
    steps: int


def tally(outcomes: list[EpisodeOutcome]) -> dict[str, Any]:
    """The rates of ``outcomes`` (``success_rate``, ``collision_rate``, ``timeout_rate``), their count, seeds and
    mean length, as JSON-able values."""
    counts = Counter(o.outcome for o in outcomes)
    n = len(outcomes)
    share = {outcome: counts[outcome] / n if n else 0.0 for outcome in TERMINAL}
    return {"episodes": n, "success_rate": share["goal"], "collision_rate": share["collision"],
            "timeout_rate": share["timeout"], "mean_steps": sum(o.steps for o in outcomes) / n if n else 0.0,
            "seeds": [outcomes[0].seed, outcomes[-1].seed] if n else [],
            "outcomes": [o.outcome for o in outcomes], "steps": [o.steps for o in outcomes]}


class EpisodeRunner(Node):
    """Requests each episode of the sim, places its goal and counts its outcome (module docstring)."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        try:
            self.settings = RunnerSettings(**declare_all(self, runner_parameters()))
        except FuzzyQError as error:
            raise FuzzyQError(f"parameter {error}") from None
        self.counters: Counter[str] = Counter()
        self.outcomes: list[EpisodeOutcome] = []
        self.phase = PHASES[0]
        self._newest_ns = -1
        """Newest stamp among the statuses received: the requested episode's reset is stamped later."""
        self._episode: int | None = None
        self._reset_ns: int | None = None
        self._goals: dict[int, tuple[float, float]] = {}
        """Arena stamp -> goal (x, y), the latest few."""
        self._progress = time.monotonic()
        self._reset_pub = self.create_publisher(UInt64, cv.RESET_TOPIC, cv.RESET_QOS)
        self._goal_pub = self.create_publisher(PoseStamped, st.GOAL_POSE_TOPIC, st.GOAL_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, cv.DIAGNOSTICS_QOS)
        self._step_sub = self.create_subscription(DiagnosticArray, cv.STEP_TOPIC, self.on_step,
                                                  cv.STATE_SUBSCRIPTION_QOS)
        self._arena_sub = self.create_subscription(MarkerArray, cv.ARENA_TOPIC, self.on_arena, cv.ARENA_QOS)
        self.create_timer(POLL_PERIOD_S, self.on_poll)
        self.create_timer(cv.DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)
        s = self.settings
        self.get_logger().info(f"{s.episodes} episodes on seeds {s.first_seed}..{s.first_seed + s.episodes - 1}")

    @property
    def finished(self) -> bool:
        """Every episode ended, or the run stalled."""
        return self.phase in ("done", "stalled")

    def reject(self, topic: str, error: FuzzyQError) -> None:
        rejections.reject(self, self.counters, topic, "malformed", error)

    def on_poll(self) -> None:
        """Start once connected; declare a stall when the current episode has been silent too long."""
        if self.phase == "connecting":
            if (self._reset_pub.get_subscription_count() >= 1
                    and self._goal_pub.get_subscription_count() >= self.settings.goal_subscribers
                    and self._step_sub.get_publisher_count() >= 1 and self._arena_sub.get_publisher_count() >= 1):
                self.request()
        elif not self.finished and time.monotonic() - self._progress > self.settings.stall_timeout:
            self.phase = "stalled"
            self.get_logger().error(f"no status of episode {len(self.outcomes)} (seed {self.seed}) for "
                                    f"{self.settings.stall_timeout:g} s: the sim or the driver is not running")

    @property
    def seed(self) -> int:
        """The seed of the current episode."""
        return self.settings.first_seed + len(self.outcomes)

    def request(self) -> None:
        """Ask the sim for the episode of the current seed."""
        self._episode, self._reset_ns = None, None
        self.phase = "resetting"
        self._progress = time.monotonic()
        self._reset_pub.publish(cv.encode_reset(self.seed))
        self.counters["requested"] += 1

    def on_arena(self, msg: MarkerArray) -> None:
        try:
            arena = cv.decode_arena(msg)
            stamp_ns = cv.stamp_to_ns(msg.markers[0].header.stamp)
        except FuzzyQError as error:
            self.reject(cv.ARENA_TOPIC, error)
            return
        self._goals[stamp_ns] = (float(arena.goal[0]), float(arena.goal[1]))
        for old in sorted(self._goals)[:-4]:
            del self._goals[old]
        self.place_goal()

    def on_step(self, msg: DiagnosticArray) -> None:
        try:
            status = cv.decode_step(msg)
        except FuzzyQError as error:
            self.reject(cv.STEP_TOPIC, error)
            return
        newest = status.stamp_ns > self._newest_ns
        self._newest_ns = max(self._newest_ns, status.stamp_ns)
        if self.phase == "resetting" and self._episode is None:
            if status.outcome == "reset" and newest:
                self._episode, self._reset_ns = status.episode, status.stamp_ns
                self._progress = time.monotonic()
                self.place_goal()
            return
        if self.phase != "driving" or status.episode != self._episode or status.stamp_ns <= self._reset_ns:
            self.counters["ignored /fuzzy_q/step: other episode"] += 1
            return
        self._progress = time.monotonic()
        if status.outcome in TERMINAL:
            self.finish(EpisodeOutcome(self.seed, status.episode, status.outcome, status.step))

    def place_goal(self) -> None:
        """Once the requested episode's reset and arena are both in: its goal on ``/goal_pose``."""
        if self.phase != "resetting" or self._reset_ns is None or self._reset_ns not in self._goals:
            return
        x, y = self._goals[self._reset_ns]
        self._goal_pub.publish(st.encode_pose_stamped(x, y, stamp_ns=self._reset_ns,
                                                      frame_id=self.settings.odom_frame))
        self.phase = "driving"

    def finish(self, outcome: EpisodeOutcome) -> None:
        """Count an ended episode; request the next one, or end the run."""
        self.outcomes.append(outcome)
        self.counters[outcome.outcome] += 1
        self.counters["episodes"] += 1
        if len(self.outcomes) == self.settings.episodes:
            self.phase = "done"
            self.get_logger().info(f"{len(self.outcomes)} episodes: goal {self.counters['goal']}, collision "
                                   f"{self.counters['collision']}, timeout {self.counters['timeout']}")
        else:
            self.request()

    def publish_diagnostics(self) -> None:
        self._diagnostics_pub.publish(cv.encode_counters(NODE_NAME, dict(sorted(self.counters.items())),
                                                         self.get_clock().now().nanoseconds, self.phase))

    def result(self) -> dict[str, Any]:
        """The run as JSON-able values: its phase, :func:`tally` of the outcomes and the counters."""
        return {"phase": self.phase, **tally(self.outcomes), "counters": dict(sorted(self.counters.items()))}


def main(args: list[str] | None = None) -> None:
    """Console script ``episode_runner``: run the episodes, print :meth:`EpisodeRunner.result` as JSON; exit 0 when
    every episode ended, 1 when the run stalled, 2 on an invalid parameter; Ctrl-C ends it (exit 130)."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = EpisodeRunner()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not node.finished:
            executor.spin_once(timeout_sec=POLL_PERIOD_S)
        node.publish_diagnostics()
        print(json.dumps(node.result()))
        code = 0 if node.phase == "done" else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    except hot_path.RCLError:
        if not hot_path.shut_down(node):
            raise
        code = 130
    except FuzzyQError as error:
        print(f"{NODE_NAME}: error: {error}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == "__main__":
    main()

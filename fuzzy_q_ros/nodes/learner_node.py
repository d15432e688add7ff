"""`learner_node`: fuzzy Q-learning (paper eq. 4-7) on the sim's topics, an adapter over
:class:`fuzzy_q_ros.navigation.lifecycle.RuleBaseLifecycle` (the rule base's forms, reduction, rank growth,
refinement, checkpoints, budget) and its :class:`~fuzzy_q_ros.navigation.agent.NavigationAgent` (one step).

Pairing. ``/scan``, ``/goal`` and ``/fuzzy_q/step`` of one step carry the same stamp; messages are kept in a
:class:`PendingStep` per ``stamp_ns`` and a step is processed when all three have arrived and it is the step due: the
one right after the last processed step (its stamp plus the ``scan_time`` of its scan, the sim's control period, within
half a period), or any step while none has been processed yet. As soon as its scan and goal are in, the agent observes
it (:meth:`~fuzzy_q_ros.navigation.agent.NavigationAgent.observe`: the state, its firing and Q̃), so that only eq. 7,
the action choice and the command wait for the step status (the same results as observing afterwards). A message whose
stamp is not newer than the last processed step is *stale*, one more than ``pairing_window`` periods ahead of it
*future*: counted and dropped. When a step is processed, the incomplete entries older than it can never be used (their
step is over): they are counted as *unpaired* and dropped; when ``pairing_window`` steps are pending, the one furthest
ahead is dropped to make room (counted as unpaired), or the new message if it is further still, never the step due. So
messages with stamps of steps the sim has not reached (a forgery, or a sim of another run) can neither evict the real
step nor be answered before it. Only when no step has been processed for :data:`RESYNC_AFTER_S` while a complete later
step waits (a sim that ran on without the learner, as in realtime mode) does the learner resynchronise on the oldest
complete one (counted). Nothing is guessed.

Per step: ``reset`` starts an episode (state, first action); any other outcome is the transition from the previous
step, provided its ``episode`` and ``step`` values follow the previous step's (otherwise a step went missing: the
transition is not learned, the episode continues from this observation, counted as a resynchronisation). In
``train`` mode eq. 7 learns the transition (``terminated`` not bootstrapped, ``truncated`` bootstrapped), in
``eval`` mode nothing is learned and actions are greedy. The command goes out on ``/cmd_vel`` as a ``TwistStamped``
stamped with the step it answers (the sim applies only the command of its current observation); after a terminal
step a zero command is sent, which in lockstep asks the sim for the next episode. The first command waits until
``/cmd_vel`` has a matched subscription (and ``/fuzzy_q/episode`` ``episode_subscribers`` of them). Episodes are
reported on ``/fuzzy_q/episode``; every ``reduce_every_episodes`` episodes, and at every change of the rank-adaptive
ranks or sets per mode (rank growth, the refine step), the singular values of every mode go to
``/fuzzy_q/singular_values`` and the ranks, the sets per mode, the Remark 2 bound and the stored sizes to
``/fuzzy_q/reduction``. Counters (steps, episodes, stale, unpaired, rejected messages by topic
and reason) and the decision latency (from the message that completes a step to the published Twist, p50/p99 in µs
over the last ``latency_window`` steps) go to ``/diagnostics`` at 1 Hz.

Bad input (wrong beam count, a beam that is not a measurement: NaN or outside the scan's limits, malformed scans, a
goal with no beam, malformed or inconsistent step statuses, a reward beyond :data:`~fuzzy_q_ros.task.REWARD_LIMIT`
in magnitude) is rejected with a logged (throttled) reason and a counter; the node keeps running. Every message
taken is counted once: as ``received <topic>``, and then as ``rejected <topic>: <reason>``, ``stale``, ``repeated``
(the last processed step again: the sim publishes an observation again when its command has not come; the command
is then sent again, counted ``commands resent``),
``future``, ``duplicate``, ``window full`` (a new stamp further ahead than
every pending one when ``pairing_window`` steps are pending) or ``filed``. A parameter of the wrong type or value, or an
undeclared one, stops the node at start-up with a message naming it (exit status 2).
"""

from __future__ import annotations

import time
from collections import Counter, deque
from collections.abc import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray

from fuzzy_q_ros.core.threads import one_blas_thread
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.agent import TaskObservation
from fuzzy_q_ros.navigation.lifecycle import (
    RECIPE_PARAMETERS,
    RuleBaseLifecycle,
    learner_node_parameters,
    learner_options,
)
from fuzzy_q_ros.nodes.step_inputs import PendingStep, ScanDecoder, UnusableMessageError, decode_goal, decode_status
from msg_tools import conversions as cv
from msg_tools import hot_path, rejections
from msg_tools.parameters import declare_all

NODE_NAME = "learner_node"
MATCH_POLL_S = 0.01
ZERO = (0.0, 0.0, 0.0)
_RECEIVED = {topic: f"received {topic}" for topic in (cv.SCAN_TOPIC, cv.GOAL_TOPIC, cv.STEP_TOPIC)}
"""The counter of each step topic's messages taken (its key built once, not per message)."""
RESYNC_AFTER_S = 1.0
"""Wall time without a processed step after which the learner resynchronises on a complete later step (checked at
the diagnostics rate); long against a lockstep step, so a forged later step is never answered while the sim runs."""


class LearnerNode(Node):
    """Pairs the step topics, drives the :class:`RuleBaseLifecycle`, publishes commands, episodes, reductions and
    diagnostics."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_all(self, learner_node_parameters(), unset=RECIPE_PARAMETERS)
        try:
            settings, design, fql = learner_options(values)
            self.lifecycle = RuleBaseLifecycle(settings, design, fql)
        except FuzzyQError as error:
            raise FuzzyQError(f"parameter {str(error).removeprefix('StateDesign.').removeprefix('FQLConfig.')}") \
                from None
        self.settings = settings
        self._decode_scan = ScanDecoder(settings.num_rays)
        self.agent = self.lifecycle.agent
        self.pending: dict[int, PendingStep] = {}
        self.last_stamp = -1
        self.expected: tuple[int, int] | None = None
        self.counters: Counter[str] = Counter()
        self.latencies: deque[float] = deque(maxlen=settings.latency_window)
        self.matched = False
        self.held: tuple[tuple[float, float, float], int] | None = None
        self.period_ns = 0
        self.last_command: tuple[tuple[float, float, float], int] | None = None
        """The last command published and the stamp it answers (sent again if the sim repeats that observation)."""
        """The sim's control period (ns) as the last processed scan declares it (0: unknown, every step is due)."""
        self.last_progress = time.monotonic()
        self._cmd_pub = self.create_publisher(TwistStamped, cv.CMD_VEL_TOPIC, cv.COMMAND_QOS)
        self._episode_pub = self.create_publisher(DiagnosticArray, cv.EPISODE_TOPIC, cv.STATE_QOS)
        self._sv_pub = self.create_publisher(Float64MultiArray, cv.SINGULAR_VALUES_TOPIC, cv.STATE_QOS)
        self._reduction_pub = self.create_publisher(DiagnosticArray, cv.REDUCTION_TOPIC, cv.STATE_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, cv.DIAGNOSTICS_QOS)
        self.hot = hot_path.HotCallbackGroup()
        for msg_type, topic, callback in ((LaserScan, cv.SCAN_TOPIC, self.on_scan),
                                          (LaserScan, cv.GOAL_TOPIC, self.on_goal),
                                          (DiagnosticArray, cv.STEP_TOPIC, self.on_step)):
            self.create_subscription(msg_type, topic, callback, cv.STATE_READER_QOS, callback_group=self.hot,
                                     raw=True)
        self.create_timer(cv.DIAGNOSTICS_PERIOD_S, self.on_second)
        self._match_timer = self.create_timer(MATCH_POLL_S, self.flush_held)
        vf = self.lifecycle.learner.value_function
        self.get_logger().info(
            f"{settings.mode} mode on a {vf.checkpoint_kind} rule base ({type(vf).__name__}), state N = "
            f"{design.n_dimensions}, U = {design.actions}, global step {self.lifecycle.learner.global_step}"
        )
        config = self.lifecycle.learner.config
        self.get_logger().info(
            f"step size {config.step_size:g} ({config.step_size_schedule}, exponent {config.step_size_exponent:g}, "
            f"horizon {config.step_size_horizon}), ranks {list(settings.reduction_ranks)}, growth threshold "
            f"{settings.growth_threshold:g}; from the {settings.rule_base} recipe: "
            f"{', '.join(name for name in RECIPE_PARAMETERS if values[name] is None) or 'none'}"
        )

    def reject(self, topic: str, reason: str, error: FuzzyQError | str) -> None:
        """Count and log a rejected message (:func:`msg_tools.rejections.reject`); the node keeps running."""
        rejections.reject(self, self.counters, topic, reason, error)

    def on_scan(self, msg: LaserScan | bytes) -> None:
        """A ``/scan`` (serialized as the subscription takes it, or a message)."""
        self.receive(cv.SCAN_TOPIC, "scan", self._decode_scan, msg)

    def on_goal(self, msg: LaserScan | bytes) -> None:
        """A ``/goal`` (serialized or a message)."""
        self.receive(cv.GOAL_TOPIC, "goal", decode_goal, msg)

    def on_step(self, msg: DiagnosticArray | bytes) -> None:
        """A ``/fuzzy_q/step`` (serialized or a message)."""
        self.receive(cv.STEP_TOPIC, "status", decode_status, msg)

    def receive(self, topic: str, slot: str, decode: Callable[[object], object], msg: object) -> None:
        """Decode one message and file it (:meth:`arrive`), or reject it: ``malformed`` for a message that does not
        decode, the :class:`UnusableMessageError` reason for one that decodes but is unusable."""
        began = time.perf_counter()
        self.counters[_RECEIVED[topic]] += 1
        try:
            item = decode(msg)
        except UnusableMessageError as rejected:
            self.reject(topic, rejected.reason, rejected)
            return
        except FuzzyQError as error:
            self.reject(topic, "malformed", error)
            return
        self.arrive(item.stamp_ns, slot, item, began)

    def arrive(self, stamp: int, slot: str, item: object, began: float) -> None:
        """File one decoded message under its stamp (``slot``: a field of :class:`PendingStep`); observe the step
        once its scan and goal are in (while its status may still be on the way), process it when its three
        messages are in and it is due (module docstring)."""
        if stamp <= self.last_stamp:
            if stamp != self.last_stamp:
                self.counters["stale"] += 1
                return
            self.counters["repeated"] += 1
            if slot == "status" and self.last_command is not None and self.last_command[1] == stamp:
                self.counters["commands resent"] += 1
                self._cmd_pub.publish(cv.serialize_command(*self.last_command))
            return
        if self.period_ns and stamp > self.last_stamp + self.period_ns * self.settings.pairing_window \
                + self.period_ns // 2:
            self.counters["future"] += 1
            return
        entry = self.pending.get(stamp)
        if entry is None:
            if len(self.pending) >= self.settings.pairing_window:
                furthest = max(self.pending)
                if stamp > furthest:
                    self.counters["window full"] += 1
                    return
                del self.pending[furthest]
                self.counters["unpaired"] += 1
            entry = self.pending[stamp] = PendingStep()
        elif getattr(entry, slot) is not None:
            self.counters["duplicate"] += 1
            return
        self.counters["filed"] += 1
        setattr(entry, slot, item)
        if entry.scan is None or entry.goal is None:
            return
        if entry.status is None:
            if self.agent.state is not None:
                entry.observed_from = self.agent.state
                entry.observation = self.agent.observe(entry.scan.ranges, entry.scan.angles, entry.goal.bearing,
                                                       entry.goal.distance)
            return
        if self.due(stamp):
            self.take(stamp, began)

    def due(self, stamp: int) -> bool:
        """Whether the step stamped ``stamp`` is the one to process next: right after the last processed step
        (within half a period), or any step while no period is known."""
        return self.period_ns == 0 or abs(stamp - self.last_stamp - self.period_ns) <= self.period_ns // 2

    def take(self, stamp: int, began: float) -> None:
        """Process the complete pending step of ``stamp``; older pending entries are dropped as unpaired."""
        entry = self.pending.pop(stamp)
        self.last_stamp = stamp
        self.period_ns = max(0, round(entry.scan.scan_time * 1e9))
        self.last_progress = time.monotonic()
        if self.pending:
            older = [key for key in self.pending if key < stamp]
            for key in older:
                del self.pending[key]
            self.counters["unpaired"] += len(older)
        fresh = entry.observation is not None and entry.observed_from is self.agent.state
        self.process(entry.scan, entry.goal, entry.status, entry.observation if fresh else None)
        self.latencies.append(time.perf_counter() - began)
        waiting = [key for key, entry in self.pending.items() if self.due(key) and entry.status is not None
                   and entry.scan is not None and entry.goal is not None]
        if waiting:
            self.take(waiting[0], time.perf_counter())

    def resynchronise(self) -> None:
        """No step processed for :data:`RESYNC_AFTER_S`: process the oldest complete pending step (counted), if
        any; nothing after the budget is reached."""
        if self.counters["budget_reached"] or time.monotonic() - self.last_progress < RESYNC_AFTER_S:
            return
        complete = [key for key, entry in self.pending.items()
                    if entry.scan is not None and entry.goal is not None and entry.status is not None]
        if complete:
            self.counters["resynchronised (stamp gap)"] += 1
            self.take(min(complete), time.perf_counter())

    def process(self, scan: cv.Scan, goal: cv.Goal, status: cv.StepStatus,
                observation: TaskObservation | None = None) -> None:
        """One paired step: start, learn/act or end an episode, and command the sim; ``observation`` is the
        agent's :meth:`~fuzzy_q_ros.navigation.agent.NavigationAgent.observe` of the step, made before the status
        arrived
        from the agent's current state (:meth:`arrive` drops one made before another step was processed)."""
        agent = self.agent
        angles = scan.angles
        follows = (status.episode, status.step) == self.expected
        self.expected = (status.episode, status.step + 1)
        if status.outcome == "reset" or agent.state is None or not follows:
            if status.outcome != "reset":
                self.counters["resynchronised (step gap)" if agent.state is not None else "joined mid-episode"] += 1
            elif agent.state is not None:
                self.counters["interrupted episodes"] += 1
            if status.terminated or status.truncated:
                agent.state = None
                self.send(ZERO, status.stamp_ns)
                return
            self.send(agent.start(scan.ranges, angles, goal.bearing, goal.distance), status.stamp_ns)
            return
        if observation is None:
            observation = agent.observe(scan.ranges, angles, goal.bearing, goal.distance)
        command = agent.step_observed(observation, reward=status.reward, terminated=status.terminated,
                                      truncated=status.truncated)
        self.counters["transitions"] += 1
        self.publish_form_changes(status.stamp_ns)
        if command is None:
            self.finish_episode(status)
            if self.lifecycle.budget_spent(self.counters["transitions"]):
                self.stop_at_budget()
            else:
                self.send(ZERO, status.stamp_ns)
        else:
            self.send(command, status.stamp_ns)

    def send(self, command: tuple[float, float, float], stamp_ns: int) -> None:
        """Publish a command answering the step stamped ``stamp_ns``, or hold the first one until its readers are
        there (:meth:`readers_matched`)."""
        if not self.matched:
            if not self.readers_matched():
                self.held = command, stamp_ns
                return
            self.matched = True
            self._match_timer.cancel()
            self.lifecycle.start_clock()
        self.last_command = command, stamp_ns
        self._cmd_pub.publish(cv.serialize_command(command, stamp_ns))

    def readers_matched(self) -> bool:
        """``/cmd_vel`` has a matched subscription and ``/fuzzy_q/episode`` at least ``episode_subscribers``."""
        return self._cmd_pub.get_subscription_count() > 0 and (
            self._episode_pub.get_subscription_count() >= self.settings.episode_subscribers)

    def flush_held(self) -> None:
        """Timer: send the held first command once its readers are there."""
        if self.held is not None and self.readers_matched():
            (command, stamp_ns), self.held = self.held, None
            self.send(command, stamp_ns)

    def stop_at_budget(self) -> None:
        """The budget is spent at this episode end: command nothing more (a lockstep graph goes idle), save the
        checkpoint, publish the final rule base's reduction (if reductions are on) and report ``budget_reached`` on
        /diagnostics at once."""
        self.lifecycle.save_checkpoint()
        if self.lifecycle.final_reduction_due():
            self.publish_reduction(self.last_stamp)
        self.counters["budget_reached"] = 1
        self.publish_diagnostics()
        self.get_logger().info(f"budget reached: {self.lifecycle.episodes_done} episodes, "
                               f"{self.counters['transitions']} transitions; idle until stopped")

    def publish_form_changes(self, stamp_ns: int) -> None:
        """Publish the reduction when the rank-adaptive rule base's ranks or sets per mode changed since the last
        publication of a change (:meth:`~fuzzy_q_ros.navigation.lifecycle.RuleBaseLifecycle.form_changed`)."""
        if self.lifecycle.form_changed():
            self.publish_reduction(stamp_ns)

    def finish_episode(self, status: cv.StepStatus) -> None:
        """An episode ended: the lifecycle's episode-end work, then the episode report, the due reduction and the
        due checkpoint."""
        lifecycle = self.lifecycle
        end = lifecycle.end_episode(status.outcome)
        learner = lifecycle.learner
        if end.switched:
            self.get_logger().info(f"reduced at global step {learner.global_step}: ranks "
                                   f"{learner.value_function.ranks}, rank-adaptive from here")
            self.publish_form_changes(status.stamp_ns)
        if end.refined is not None:
            refined = end.refined
            if refined.skipped:
                self.get_logger().info(f"refine step skipped: {refined.skipped}")
            else:
                self.get_logger().info(f"refined state dimension {refined.mode} at {refined.centre:.4g}: "
                                       f"{refined.sets} sets, {refined.stored_parameters} stored parameters")
                self.publish_form_changes(status.stamp_ns)
        rates = lifecycle.stats.rates()
        result = cv.EpisodeResult(status.episode, status.outcome, self.agent.episode_return, self.agent.episode_length,
                                  rates["success_rate"], rates["collision_rate"], rates["timeout_rate"],
                                  learner.epsilon if self.agent.learning else 0.0, learner.global_step)
        self._episode_pub.publish(cv.encode_episodes([result], status.stamp_ns))
        if end.report_reduction:
            self.publish_reduction(status.stamp_ns)
        if end.save_checkpoint:
            lifecycle.save_checkpoint()

    def publish_reduction(self, stamp_ns: int) -> None:
        """Method 1 on the current rule base: singular values of every mode and the Remark 2 bound."""
        reduction = self.lifecycle.reduction()
        self._sv_pub.publish(cv.encode_singular_values(reduction.singular_values))
        self._reduction_pub.publish(cv.encode_reduction(
            cv.ReductionInfo(reduction.ranks, reduction.error_bound, reduction.stored_full, reduction.stored_reduced,
                             reduction.sets),
            stamp_ns))

    def on_second(self) -> None:
        """1 Hz: resynchronise if the graph stopped answering (:meth:`resynchronise`), publish the counters."""
        self.resynchronise()
        self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        counters = dict(sorted((self.counters + self.lifecycle.counters).items()))
        counters["episodes"] = self.lifecycle.episodes_done
        counters["global_step"] = self.lifecycle.learner.global_step
        counters["pending"] = len(self.pending)
        if self.latencies:
            p50, p99 = np.percentile(np.fromiter(self.latencies, float), [50, 99])
            counters["decision_latency_us_p50"] = round(p50 * 1e6)
            counters["decision_latency_us_p99"] = round(p99 * 1e6)
        rejected = sum(v for k, v in self.counters.items() if k.startswith("rejected"))
        self._diagnostics_pub.publish(cv.encode_counters(
            NODE_NAME, counters, self.get_clock().now().nanoseconds, f"{rejected} messages rejected"))

    def destroy_node(self) -> None:
        self.lifecycle.save_checkpoint()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Console script ``learner_node`` (:func:`msg_tools.hot_path.run_node`), one BLAS thread."""
    one_blas_thread()
    hot_path.run_node(LearnerNode, NODE_NAME, args)


if __name__ == "__main__":
    main()

"""One run of the training graph over real DDS: start the nodes in order, follow their reports, stop them.

The nodes run as separate processes (:mod:`fuzzy_q_ros.orchestration.launcher`) on a private, loopback-only ROS 2
domain. This process joins the same domain with a small rclpy node that reads ``/fuzzy_q/episode`` (the learning
curve) and ``/diagnostics`` (the nodes' counters). The step budget is enforced by the learner itself
(``max_steps`` / ``max_episodes`` / ``max_seconds``): it stops commanding at the first episode end at or after the
budget, as the in-process :func:`fuzzy_q_ros.navigation.training.train` does, writes its checkpoint and reports
``budget_reached``. The graph is then idle in lockstep, so the sim's step counter and the learner's transition
counter are final; then every node is stopped with SIGINT. The nodes start one by one (:data:`START_ORDER`, each
once the previous reports on ``/diagnostics``), so a recording holds the run from its first steps;
``/fuzzy_q/episode`` is read TRANSIENT_LOCAL, so reports published before discovery completed arrive too.

Supervision (:class:`Supervisor`). The monitor is optional: when it dies the death is reported and it is started
again, recording into a new file (``fuzzy_q.1.rrd``, ``fuzzy_q.2.rrd``, ...), while training goes on, and the file
it was writing is repaired in the background (:mod:`fuzzy_q_ros.orchestration.recording_repair`); after
:data:`MONITOR_RESTARTS` deaths it is left down. A dead sim or learner ends the run unless ``restarts`` allows
another start: then the surviving one of the pair is stopped (a learner stopped by SIGINT writes its checkpoint),
and both start again, the learner from the run's checkpoint (or the run's starting point when none was written
yet) with what is left of the budget, the sim with the episode sequence of :func:`restart_seed` (the episode
sequence of an uninterrupted run cannot be continued, since the seeds the dead sim drew are not recorded). What the
dead pair learned after the checkpoint is lost: its episode reports are taken off the curve. Every such event is
kept in :attr:`RunRecord.events`. A node that exits with status 2 refused its parameters and would refuse them again:
it ends the run at once.

The graph owns its domain before it starts: the domain lock keeps other fuzzy_q runs away, and a ROS 2 process that
takes no lock is looked for (:func:`~fuzzy_q_ros.orchestration.private_node.owned_private_node`, the nodes
discovered within 3.5 s); when there is one, the run moves to another free domain, or with an asked
``domain`` refuses to start. Once the nodes run, nodes that join (``fuzzy_q topic echo``) are left alone and
whatever they publish is judged by the run token below.

This process reads only the statuses of its own nodes on ``/diagnostics``: each node it starts gets a secret run
token in its environment (:data:`msg_tools.conversions.reports.RUN_TOKEN_ENV`) and carries it in the
``hardware_id`` of its counters, so a status is taken only when it has one of the graph's names *and* the token. Any
other status on the domain (a battery status, another graph's ``sim_node``), a count that is not an integer in
``[0, 2**53]``, a counter lower than the same incarnation reported before (:func:`own_counters`) and an array of more
than :data:`MAX_STATUSES` statuses (refused from its count, before any status is decoded) are counted in
``RunRecord.ignored`` and skipped, never fatal.

With ``bag`` the run's topics are recorded into a rosbag2 bag (MCAP) by a recorder process
(:func:`fuzzy_q_ros.nodes.bag_recorder.main`, placed with the monitor, off the lockstep pair's CPU), which takes the
messages serialized, so the lockstep pair only has one more reader. It starts first and subscribes every topic of
:data:`msg_tools.conversions.topics.TRAINING_TOPICS` at once; the learner starts only once the recorder has matched
the sim's publishers, and its first command waits for the recorder's ``/fuzzy_q/episode`` subscription too, so the
bag holds every message from the first step.
"""

from __future__ import annotations

import hmac
import json
import secrets
import sys
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray

from fuzzy_q_ros.core.checkpoint import LearnerProgress as Progress
from fuzzy_q_ros.core.checkpoint import read_progress
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.orchestration.launcher import (
    LOCKSTEP_PAIR,
    Graph,
    NodeExitedError,
    NodeSpec,
    PairCpu,
    claim_pair_cpu,
    describe_exit,
    lockstep_placement,
)
from fuzzy_q_ros.orchestration.private_node import DomainMove, owned_private_node
from fuzzy_q_ros.orchestration.recording_repair import Repair
from msg_tools import cdr
from msg_tools import conversions as cv
from msg_tools.conversions.reports import RUN_TOKEN_ENV

PROGRESS_PERIOD_S = 1.0
STALL_TIMEOUT_S = 60.0
"""A graph whose counters and episodes do not change for this long is reported as stalled."""
START_ORDER = ("monitor_node", "sim_node", "learner_node")
"""Each node starts once the one before reports on /diagnostics, so the monitor and this process are subscribed
before the learner's first command (the learner starts the run)."""
MONITOR_RESTARTS = 5
"""Deaths of the monitor after which it is left down (a message that kills it on arrival would kill every restart)."""
CONFIGURATION_ERROR = 2
"""The exit status of a node that refused its parameters: it would refuse them again, so it is never restarted."""
BAG_RECORDER = "bag_recorder"
"""The recorder process of a run with ``bag`` (its status name on /diagnostics)."""
BAG_RECORDER_MODULE = "fuzzy_q_ros.nodes.bag_recorder"
SIM_TOPICS = (cv.SCAN_TOPIC, cv.GOAL_TOPIC, cv.STEP_TOPIC, cv.POSE_TOPIC, cv.SCAN_SAMPLED_TOPIC, cv.ARENA_TOPIC)
"""The sim's topics the recorder must have matched before the learner starts."""
MAX_STATUSES = 16
"""Statuses read from one ``/diagnostics`` array: every node of the graph publishes one per array."""
RESTART_SEED_STRIDE = 2**32
"""The seed of the sim's ``r``-th restart is ``seed + r * RESTART_SEED_STRIDE`` (:func:`restart_seed`)."""


def restart_seed(seed: int, restart: int) -> int:
    """The sim's episode-sequence seed after its pair's ``restart``-th restart (0: the run's own seed): a fresh,
    reproducible sequence per restart, disjoint in seed from any other run seed below 2**32."""
    return seed + restart * RESTART_SEED_STRIDE


@dataclass
class RunRecord:
    """What the training process saw of the graph: episode reports, the latest counters per node of the current
    incarnation of each, and the supervision events."""

    episodes: list[dict[str, Any]] = field(default_factory=list)
    counters: dict[str, dict[str, int]] = field(default_factory=dict)
    received: dict[str, int] = field(default_factory=dict)
    budget_at: int | None = None
    """Sim /diagnostics received when the learner first reported ``budget_reached``."""
    first_episode_time: float | None = None
    cpu_first: tuple[int, dict[str, float]] | None = None
    """(learner global step, CPU seconds per node) at the first episode report."""
    cpu_done: tuple[int, dict[str, float]] | None = None
    """The same when the counters settled."""
    last_change: float = field(default_factory=time.monotonic)
    placement: dict[str, frozenset[int]] = field(default_factory=dict)
    """The CPUs each node process was pinned to ({}: placed by the OS)."""
    status: str = "running"
    """``running``, then ``complete``, ``failed``, ``interrupted`` (SIGINT) or ``terminated`` (SIGTERM)."""
    error: str | None = None
    seconds: float = 0.0
    """Wall time of the run so far (s)."""
    events: list[dict[str, Any]] = field(default_factory=list)
    """Supervision events: a node that died, what was done about it."""
    segment: int = 0
    """Starts of the sim/learner pair so far, minus one."""
    start: Progress = field(default_factory=Progress)
    """Where the run began (the ``--resume`` checkpoint's progress, or zero)."""
    segment_start: Progress = field(default_factory=Progress)
    """Where the current learner incarnation began."""
    recordings: list[str] = field(default_factory=list)
    """The recording files of the monitor's incarnations, in order."""
    ignored: Counter[str] = field(default_factory=Counter)
    """Messages this process did not use, by reason (foreign statuses, malformed reports)."""
    domain_id: int | None = None
    """The ROS_DOMAIN_ID the graph runs on (None until it is reserved)."""
    domain_moves: list[dict[str, Any]] = field(default_factory=list)
    """Domains left before start because nodes this run did not start were on them (:meth:`on_domain_move`)."""

    def on_domain_move(self, move: DomainMove) -> None:
        """Report on stderr and keep a domain the graph left before starting, for the nodes found on it."""
        print(f"fuzzy_q train: ROS_DOMAIN_ID {move.domain_id} has nodes this run did not start ({move.listed()}); "
              "moving to another free domain", file=sys.stderr, flush=True)
        self.domain_moves.append(move.to_dict())

    def on_episode(self, result: Any, now: float) -> None:
        self.episodes.append({
            "episode": result.episode, "outcome": result.outcome, "return": result.episode_return,
            "length": result.length, "success_rate": result.success_rate,
            "collision_rate": result.collision_rate, "timeout_rate": result.timeout_rate,
            "epsilon": result.epsilon, "global_step": result.global_step, "wall_time_s": now,
            "segment": self.segment,
        })
        if self.first_episode_time is None:
            self.first_episode_time = now
        self.last_change = time.monotonic()

    def on_counters(self, name: str, counters: dict[str, int]) -> None:
        if self.counters.get(name) != counters:
            self.last_change = time.monotonic()
        self.counters[name] = counters
        self.received[name] = self.received.get(name, 0) + 1
        if name == "learner_node" and counters.get("budget_reached") and self.budget_at is None:
            self.budget_at = self.received.get("sim_node", 0)

    def forget(self, name: str) -> None:
        """A node starts again: its counters belong to the incarnation that ended."""
        self.counters.pop(name, None)
        self.received.pop(name, None)
        self.last_change = time.monotonic()

    def episodes_learned(self) -> int:
        """Episodes the learner has finished since the run began (the checkpoint's plus its current incarnation's)."""
        return self.segment_start.episode - self.start.episode + self.counters.get("learner_node", {}).get(
            "episodes", 0)

    def cpu_us_per_step(self) -> dict[str, float]:
        """CPU µs per learning step of each node between the first episode report and the end (user + system)."""
        if self.cpu_first is None or self.cpu_done is None or self.cpu_done[0] <= self.cpu_first[0]:
            return {}
        steps = self.cpu_done[0] - self.cpu_first[0]
        return {name: 1e6 * (self.cpu_done[1][name] - self.cpu_first[1][name]) / steps
                for name in self.cpu_done[1] if name in self.cpu_first[1]}

    def done(self) -> bool:
        """The learner reached its budget and the sim has reported (twice) since: every counter is final."""
        return self.budget_at is not None and self.received.get("sim_node", 0) >= self.budget_at + cv.SETTLE_DIAGNOSTICS


def is_gauge(key: str) -> bool:
    """Whether counter ``key`` is a level that may go down (a queue length, a latency percentile, matched
    publishers) rather than a count that only grows within one incarnation of a node."""
    return key == "pending" or key.startswith("publishers ") or key.endswith(("_p50", "_p99"))


def own_counters(data: bytes, names: frozenset[str], token: str | None, ignored: Counter[str],
                 latest: Mapping[str, Mapping[str, int]]) -> dict[str, dict[str, int]]:
    """The counters of the statuses of the serialized DiagnosticArray ``data`` that one of this run's nodes sent:
    named after one of ``names`` and carrying the run's ``token`` as ``hardware_id`` (``None``: a graph whose nodes
    do not all carry it, the deploy run's policy_node naming its drive there), every value a count in ``[0, 2**53]``,
    no count (:func:`is_gauge` aside) below the node's ``latest`` one. Everything else (an array of more than
    :data:`MAX_STATUSES` statuses, another publisher's status whatever its name, a malformed or regressing one of
    ours) is counted in ``ignored`` and skipped."""
    try:
        fields = cdr.read_diagnostic_array(data, MAX_STATUSES)
    except FuzzyQError:
        ignored["/diagnostics: malformed or oversized array"] += 1
        return {}
    expected = None if token is None else token.encode()
    found = {}
    for status in fields.status:
        if status.name not in names or (
                expected is not None and not hmac.compare_digest(status.hardware_id.encode(), expected)):
            ignored["/diagnostics: foreign status"] += 1
            continue
        try:
            counters = {key: cv.parse_count(key, value) for key, value in status.values}
        except FuzzyQError:
            ignored["/diagnostics: malformed counters"] += 1
            continue
        before = latest.get(status.name, {})
        if any(counters.get(key, 0) < count for key, count in before.items() if not is_gauge(key)):
            ignored["/diagnostics: regressing counters"] += 1
            continue
        found[status.name] = counters
    return found


class Supervisor:
    """Runs a :class:`Graph` for :func:`run_graph`: starts the nodes in order, restarts the ones that die
    (module docstring) and keeps :class:`RunRecord` up to date."""

    def __init__(self, graph: Graph, record: RunRecord, executor: Any, out: Path, *,
                 parameters: Mapping[str, Mapping[str, Any]], restarts: int, recorders: int = 0) -> None:
        self.graph, self.record, self.executor, self.out = graph, record, executor, out
        self.parameters = parameters
        self.recorders = recorders
        """Bag recorders in the graph (0 or 1): readers of /fuzzy_q/episode besides this process and the monitor."""
        self.restarts_left = restarts
        self.monitor_deaths = 0
        self.abandoned: set[str] = set()
        """Nodes left down for good (the monitor after too many deaths)."""
        self.down: set[str] = set()
        """Nodes stopped on purpose until they are started again."""
        self.repairs: list[Repair] = []
        self.began = time.monotonic()
        learner = parameters.get("learner_node", {})
        self.checkpoint = Path(str(learner.get("checkpoint_out", ""))) if learner.get("checkpoint_out") else None
        resume = str(learner.get("checkpoint_in", ""))
        if resume:
            record.start = record.segment_start = read_progress(Path(resume))
        if "monitor_node" in parameters:
            record.recordings.append(str(parameters["monitor_node"].get("recording_path", "")))

    def spin(self) -> None:
        """One round: take the messages that arrived, then deal with any node that ended."""
        self.executor.spin_once(timeout_sec=0.05)
        self.record.seconds = time.monotonic() - self.began
        for child, code in self.graph.exited():
            name = child.spec.name
            if name in self.abandoned or name in self.down:
                continue
            if code == CONFIGURATION_ERROR:
                self.graph.stop()
                raise NodeExitedError(self.graph.exit_report(child, code, "refused its configuration"))
            if name == "monitor_node":
                self.monitor_died(code)
            elif name in LOCKSTEP_PAIR and self.restarts_left > 0:
                self.restart_pair(name, code)
            else:
                self.graph.stop()
                raise NodeExitedError(self.graph.exit_report(child, code, "ended while the graph was running"))

    def start(self, name: str, **overrides: Any) -> None:
        """Start (or restart, with ``overrides``) node ``name`` and wait until it reports on /diagnostics."""
        self.record.forget(name)
        if overrides or name in {child.spec.name for child in self.graph.children}:
            self.graph.restart(name, **overrides)
        else:
            self.graph.start([name])
        self.down.discard(name)
        began = time.monotonic()
        while name not in self.record.received:
            self.spin()
            if time.monotonic() - began > STALL_TIMEOUT_S:
                raise FuzzyQError(f"{name} did not report on /diagnostics within {STALL_TIMEOUT_S:.0f} s; see "
                                  f"{self.out / (name + '.log')}")

    def wait_for_recorder(self) -> None:
        """Spin until the bag recorder reports a matched publisher on every topic of :data:`SIM_TOPICS`."""
        began = time.monotonic()
        while not all(self.record.counters.get(BAG_RECORDER, {}).get(f"publishers {topic}", 0) >= 1
                      for topic in SIM_TOPICS):
            self.spin()
            if time.monotonic() - began > STALL_TIMEOUT_S:
                raise FuzzyQError(f"the bag recorder did not match the sim's publishers within {STALL_TIMEOUT_S:.0f} "
                                  f"s; see {self.out / (BAG_RECORDER + '.log')}")

    def event(self, node: str, code: int, action: str) -> None:
        """Report a supervision event on stderr and keep it."""
        what = f"{node} died ({describe_exit(code)}) at {self.record.seconds:.1f} s; {action}"
        print(f"fuzzy_q train: {what}", file=sys.stderr)
        self.record.events.append({"node": node, "ended": describe_exit(code), "at_s": round(self.record.seconds, 3),
                                   "action": action})

    def monitor_died(self, code: int) -> None:
        """Report the monitor's death; restart it into a new recording file unless it died too often."""
        self.monitor_deaths += 1
        if self.monitor_deaths > MONITOR_RESTARTS:
            self.abandoned.add("monitor_node")
            self.event("monitor_node", code, f"not restarted after {MONITOR_RESTARTS} restarts; training goes on "
                                             "without it")
            return
        written = self.record.recordings[-1]
        if written and Path(written).is_file():
            self.repairs.append(Repair(Path(written)).start())
        base = Path(str(self.parameters["monitor_node"].get("recording_path", "")))
        recording = str(base.with_name(f"{base.stem}.{self.monitor_deaths}{base.suffix}")) if base.name else ""
        self.record.recordings.append(recording)
        self.event("monitor_node", code, f"restarted, recording into {recording or 'no file'}; training goes on")
        self.graph.restart("monitor_node", recording_path=recording)

    def restart_pair(self, died: str, code: int) -> None:
        """Stop the survivor of the lockstep pair and start both again from the run's checkpoint (module docstring)."""
        self.restarts_left -= 1
        record = self.record
        survivor = LOCKSTEP_PAIR[1 - LOCKSTEP_PAIR.index(died)]
        self.down.update(LOCKSTEP_PAIR)
        self.graph.stop_node(survivor)
        learner = dict(self.parameters["learner_node"])
        if self.checkpoint is not None and self.checkpoint.is_file():
            resume = str(self.checkpoint)
            progress = read_progress(self.checkpoint)
        else:
            resume, progress = str(learner.get("checkpoint_in", "")), record.start
        record.segment += 1
        record.segment_start = progress
        lost = [point for point in record.episodes if point["global_step"] > progress.global_step]
        record.episodes = [point for point in record.episodes if point["global_step"] <= progress.global_step]
        record.budget_at = None
        self.event(died, code, f"sim_node and learner_node restarted (restart {record.segment}, "
                               f"{self.restarts_left} left) from {'checkpoint ' + resume if resume else 'the start'} "
                               f"at global step {progress.global_step}, episode {progress.episode}; "
                               f"{len(lost)} episode reports after it dropped")
        record.events[-1].update(restart=record.segment, global_step=progress.global_step,
                                 episodes_dropped=len(lost))
        self.start("sim_node", seed=restart_seed(int(self.parameters["sim_node"].get("seed", 0)), record.segment))
        self.start("learner_node", **self.remaining_budget(learner, resume, progress))

    def remaining_budget(self, learner: Mapping[str, Any], resume: str, progress: Progress) -> dict[str, Any]:
        """The learner's overrides for a restart at ``progress``: its checkpoint and what is left of each budget
        (at least one step, one episode, one millisecond: a spent budget stops it at its first episode end)."""
        overrides: dict[str, Any] = {"checkpoint_in": resume}
        steps_done = progress.global_step - self.record.start.global_step
        episodes_done = progress.episode - self.record.start.episode
        if learner.get("max_steps"):
            overrides["max_steps"] = max(1, int(learner["max_steps"]) - steps_done)
        if learner.get("max_episodes"):
            overrides["max_episodes"] = max(1, int(learner["max_episodes"]) - episodes_done)
        if learner.get("max_seconds"):
            overrides["max_seconds"] = max(1e-3, float(learner["max_seconds"]) - self.record.seconds)
        if "episode_subscribers" in learner:
            running = "monitor_node" in self.parameters and "monitor_node" not in self.abandoned
            overrides["episode_subscribers"] = min(int(learner["episode_subscribers"]),
                                                   1 + int(running) + self.recorders)
        return overrides

    def finish_repairs(self) -> None:
        """Wait for the recording repairs still running and report each."""
        for repair in self.repairs:
            outcome = repair.finish()
            print(f"fuzzy_q train: {outcome}", file=sys.stderr)
            self.record.events.append({"node": "monitor_node", "recording": repair.path.name, "action": outcome})
        self.repairs.clear()

    def stop(self) -> None:
        """Stop every node; a node that did not exit with code 0 (other than an abandoned one) raises."""
        codes = self.graph.stop()
        for child in self.graph.children:
            code = codes[child.spec.name]
            if code != 0 and child.spec.name not in self.abandoned:
                raise NodeExitedError(self.graph.exit_report(child, code, "did not stop cleanly"))


def run_graph(out: Path, parameters: Mapping[str, Mapping[str, Any]],
              progress: Callable[[RunRecord], None] | None = None, *, pin: bool = True, restarts: int = 0,
              record: RunRecord | None = None, bag: Path | None = None, domain: int | None = None,
              on_start: Callable[[RunRecord], None] | None = None) -> tuple[RunRecord, float]:
    """Run the graph until the learner reports its budget and the counters settle; returns the record and the
    wall time (s). ``pin``: the node processes are placed by
    :func:`fuzzy_q_ros.orchestration.launcher.lockstep_placement`
    (sim and learner on one CPU, all under SCHED_BATCH: :class:`fuzzy_q_ros.orchestration.launcher.Graph`), else by
    the OS. ``restarts``: how many times a dead sim or learner may be restarted (:class:`Supervisor`; the monitor is
    always restarted). ``record``: filled in as the run goes (pass one to keep what was seen when this raises).
    ``bag``: record the run's topics into this new bag directory (module docstring). ``domain``: run on this
    ROS_DOMAIN_ID (refused when another run holds it or a node this run did not start is on it), else a free one
    with no node on it (:func:`~fuzzy_q_ros.orchestration.private_node.owned_private_node`: an occupied one is left,
    reported and kept in ``record.domain_moves``); ``record.domain_id`` is set and ``on_start`` called with the
    record before any node starts. A node that dies beyond that, or a graph that makes no progress
    for :data:`STALL_TIMEOUT_S`, raises."""
    recorders = [BAG_RECORDER] if bag is not None else []
    parameters = _learner_waits_for_readers(parameters, len(recorders))
    specs = [NodeSpec.of(name, **overrides) for name, overrides in parameters.items()]
    if bag is not None:
        specs.append(NodeSpec(BAG_RECORDER, BAG_RECORDER_MODULE, arguments=("--output", str(bag))))
    record = record if record is not None else RunRecord()
    names = frozenset([*parameters, *recorders])
    with (claim_pair_cpu() if pin else PairCpu(None)) as pair_cpu, \
            owned_private_node("fuzzy_q_train", domain, record.on_domain_move) as (lease, node, executor):
        record.placement = lockstep_placement(names, pair_cpu=pair_cpu.cpu) if pin else {}
        record.domain_id = lease.domain_id
        if on_start is not None:
            on_start(record)
        began = time.monotonic()

        def on_episode(msg: DiagnosticArray) -> None:
            try:
                results = cv.decode_episodes(msg)
            except FuzzyQError:
                record.ignored[f"{cv.EPISODE_TOPIC}: malformed"] += 1
                return
            for result in results:
                record.on_episode(result, time.monotonic() - began)

        token = secrets.token_hex(16)

        def on_diagnostics(data: bytes) -> None:
            for name, counters in own_counters(data, names, token, record.ignored, record.counters).items():
                record.on_counters(name, counters)

        node.create_subscription(DiagnosticArray, cv.EPISODE_TOPIC, on_episode, cv.STATE_QOS)
        node.create_subscription(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, on_diagnostics, cv.DIAGNOSTICS_QOS, raw=True)
        graph = Graph(specs, out, {**lease.env(), RUN_TOKEN_ENV: token, "PYTHONUNBUFFERED": "1"}, record.placement)
        supervisor = Supervisor(graph, record, executor, out, parameters=parameters, restarts=restarts,
                                recorders=len(recorders))
        shown = began
        try:
            order = [*recorders, *(name for name in START_ORDER if name in parameters)]
            for name in order[:-1]:
                supervisor.start(name)
            if recorders:
                supervisor.wait_for_recorder()
            graph.start(order[-1:])
            while not record.done():
                supervisor.spin()
                if record.cpu_first is None and record.episodes:
                    record.cpu_first = (record.episodes[0]["global_step"], graph.cpu_seconds())
                now = time.monotonic()
                if now - record.last_change > STALL_TIMEOUT_S:
                    raise FuzzyQError(f"the graph made no progress for {STALL_TIMEOUT_S:.0f} s (counters: "
                                      f"{json.dumps(record.counters)}); see the node logs in {out}")
                if progress is not None and now - shown >= PROGRESS_PERIOD_S:
                    shown = now
                    progress(record)
            seconds = record.seconds = time.monotonic() - began
            record.cpu_done = (record.counters["learner_node"].get("global_step", 0), graph.cpu_seconds())
            supervisor.stop()
        finally:
            graph.stop()
            supervisor.finish_repairs()
        return record, seconds


def _learner_waits_for_readers(parameters: Mapping[str, Mapping[str, Any]],
                               recorders: int = 0) -> dict[str, dict[str, Any]]:
    """The nodes' overrides with the learner's ``episode_subscribers`` set to this process, the monitor (when it
    runs) and the ``recorders``, unless the caller set it: the first command waits until all of them read
    ``/fuzzy_q/episode``, so none misses the first episodes while discovery completes."""
    readers = 1 + int("monitor_node" in parameters) + recorders
    return {name: ({"episode_subscribers": readers, **overrides} if name == "learner_node" else dict(overrides))
            for name, overrides in parameters.items()}

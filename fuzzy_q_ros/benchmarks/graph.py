"""`fuzzy_q bench graph`: lockstep training through the three-process graph beside two bare rclpy limits.

Graph: ``fuzzy_q train``'s machinery (:func:`fuzzy_q_ros.orchestration.graph_run.run_graph`): sim_node, learner_node and
monitor_node as three processes on a private loopback domain, default configs, a fresh learner, a budget of
``max_steps``; once for the full rule base and once for the default compressed learner (``reduced_adaptive``, the
``_reduced_adaptive`` metrics). ``train_steps_per_s`` is the learner's global step between its first and last
episode reports over the wall time between them (start-up and the final checkpoint excluded).
``decision_latency_ms_p50/p99`` are the learner's own percentiles over its last 1,000 steps (from the callback of the
message that completes a step to the published Twist, on ``/diagnostics``).

Limits, measured in the same run, alternating with the graphs (before the first and after each; medians reported),
placed by the OS:

* ping-pong: this process publishes a 16-beam LaserScan and waits for the Twist a peer process
  (:mod:`fuzzy_q_ros.benchmarks._pingpong_node`) sends back, with the graph's QoS, message objects and rclpy's
  SingleThreadedExecutor on both sides: a round trip as bare rclpy makes it (``steps_per_roundtrip_ratio``);
* lockstep limit: the same messages per step as the graph, three out (the sim's ``/scan``, ``/goal`` and
  ``/fuzzy_q/step`` serialized as the sim serializes them, STATE_QOS writers, the learner's reader QoS) and one
  TwistStamped back once the peer has all three (COMMAND_QOS / COMMAND_READER_QOS), moved as the graph's nodes move
  them: serialized on both sides, the peer on the lean spin loop (:mod:`msg_tools.hot_path`), this process waiting
  on a wait set of its one subscription. What rclpy allows a lockstep step that does nothing
  (``steps_per_lockstep_limit_ratio``); the ping-pong, with message objects and executors, is slower than that.

Once more, after the first limits, the ping-pong runs with both ends on the CPU of the graph's lockstep pair
(:func:`fuzzy_q_ros.orchestration.launcher.lockstep_placement`, under ``SCHED_BATCH`` like the graph's nodes; this
process only while it runs), reported in the data as ``pingpong_pinned_roundtrips_per_s``: a bare ping-pong is
slower so (every hand-off a context switch on one CPU), the graph faster (the monitor's work and threads kept off the
pair's CPU).

``learner_overhead_ratio``: the learner node's CPU per step in the graph (user + system, every thread, from the first
episode report to the end) over the CPU per step of the same learner in process (:func:`in_process_step_us`),
measured right after its graph: 1 would be a node that costs nothing beyond its learning.
"""

from __future__ import annotations

import math
import os
import statistics
import tempfile
import time
from pathlib import Path

NAME = "graph"
TARGETS = {"train_steps_per_s": ">= 1000", "decision_latency_ms_p50": "<= 1", "decision_latency_ms_p99": "<= 0.5",
           "steps_per_roundtrip_ratio": ">= 0.6", "steps_per_lockstep_limit_ratio": ">= 0.85",
           "learner_overhead_ratio": "<= 2", "learner_overhead_ratio_reduced_adaptive": "<= 2"}
RULE_BASES = ("full", "reduced_adaptive")
"""The learners trained through the graph: the full rule base and the default compressed one."""
PEER_MODULE = "fuzzy_q_ros.benchmarks._pingpong_node"
WARMUP_ROUNDTRIPS = 200
REPLY_TIMEOUT_S = 1.0


def pingpong(roundtrips: int, log_dir: Path, *, pin: bool = False, kind: str = "pingpong") -> float:
    """Round trips per second between this process and a peer process (:mod:`~fuzzy_q_ros.benchmarks._pingpong_node`):
    ``pingpong`` a LaserScan out and a Twist back, ``lockstep`` the graph's three step messages out and a
    TwistStamped back; ``pin``: both on the CPU of the graph's lockstep pair and under ``SCHED_BATCH``
    (:func:`fuzzy_q_ros.orchestration.launcher.place`), else placed by the OS."""
    from fuzzy_q_ros.orchestration.launcher import LOCKSTEP_PAIR, lockstep_placement, place

    pair = lockstep_placement(LOCKSTEP_PAIR).get(LOCKSTEP_PAIR[0]) if pin else None
    previous = os.sched_getaffinity(0), os.sched_getscheduler(0)
    if pair:
        place(0, "the ping-pong driver", pair)
    try:
        return _roundtrips(roundtrips, log_dir, kind, {f"{kind}_peer": pair} if pair else None)
    finally:
        os.sched_setaffinity(0, previous[0])
        os.sched_setscheduler(0, previous[1], os.sched_param(0))


def step_messages() -> tuple[bytes, bytes, bytes]:
    """The three messages of a lockstep step serialized as the sim sends them (:mod:`msg_tools.conversions`, the
    default 16-beam ring, a running step): ``/scan``, ``/goal`` and ``/fuzzy_q/step``."""
    import numpy as np

    from msg_tools import conversions as cv

    angle_min, increment = cv.ring_angles(16)
    stamp_ns = 123_400_000_000
    scan = cv.serialize_scan(np.full(16, 2.0), angle_min=angle_min, angle_increment=increment, range_min=0.0,
                             range_max=4.0, stamp_ns=stamp_ns, scan_time=0.1)
    goal = cv.serialize_goal(0.5, 1.5, range_max=5.66, stamp_ns=stamp_ns)
    step = cv.serialize_step(cv.StepStatus("running", 1234, 56, -0.012345678901234, False, False, stamp_ns))
    return scan, goal, step


def _roundtrips(roundtrips: int, log_dir: Path, kind: str, cpus: dict | None) -> float:
    """:func:`pingpong` with the peer on ``cpus`` (a :class:`~fuzzy_q_ros.orchestration.launcher.Graph` placement)."""
    import numpy as np
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist, TwistStamped
    from rclpy.impl.implementation_singleton import rclpy_implementation
    from sensor_msgs.msg import LaserScan

    from fuzzy_q_ros.benchmarks import _pingpong_node as peer
    from fuzzy_q_ros.orchestration.launcher import Graph, NodeSpec
    from fuzzy_q_ros.orchestration.private_node import private_node
    from msg_tools import conversions as cv

    with private_node(f"bench_{kind}_driver") as (lease, node, executor):
        replies = [0]

        def count(_msg: object) -> None:
            replies[0] += 1

        if kind == "pingpong":
            node.create_subscription(Twist, peer.CMD_TOPIC, count, cv.COMMAND_QOS)
            angle_min, increment = cv.ring_angles(16)
            scan = cv.encode_scan(np.full(16, 2.0), angle_min=angle_min, angle_increment=increment, range_min=0.0,
                                  range_max=4.0, stamp_ns=0)
            sends = [(node.create_publisher(LaserScan, peer.SCAN_TOPIC, cv.STATE_QOS), scan)]

            def wait(timeout_s: float) -> None:
                executor.spin_once(timeout_sec=timeout_s)
        else:
            reply = node.create_subscription(TwistStamped, peer.LOCKSTEP_CMD_TOPIC, count, cv.COMMAND_READER_QOS,
                                             raw=True)
            sends = [(node.create_publisher(msg_type, peer.LOCKSTEP_TOPICS[slot], cv.STATE_QOS), msg)
                     for (slot, msg_type), msg in zip((("scan", LaserScan), ("goal", LaserScan),
                                                       ("step", DiagnosticArray)), step_messages(), strict=True)]
            wait_set = rclpy_implementation.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)

            def wait(timeout_s: float) -> None:
                wait_set.clear_entities()
                wait_set.add_subscription(reply.handle)
                wait_set.wait(round(timeout_s * 1e9))
                if reply.handle.pointer in wait_set.get_ready_entities("subscription") and \
                        reply.handle.take_message(TwistStamped, True) is not None:
                    replies[0] += 1
        graph = Graph([NodeSpec(f"{kind}_peer", PEER_MODULE, arguments=(kind,))], log_dir, lease.env(), cpus)

        def roundtrip(deadline: float) -> bool:
            expected = replies[0] + 1
            for publisher, msg in sends:
                publisher.publish(msg)
            while replies[0] < expected:
                wait(REPLY_TIMEOUT_S)
                if time.monotonic() > deadline:
                    return False
            return True

        try:
            graph.start()
            warm = 0
            give_up = time.monotonic() + 60.0
            while warm < WARMUP_ROUNDTRIPS:
                graph.check()
                if time.monotonic() > give_up:
                    raise RuntimeError(f"the {kind} peer never answered within 60 s")
                warm += roundtrip(time.monotonic() + REPLY_TIMEOUT_S)
            start = time.perf_counter()
            for _ in range(roundtrips):
                if not roundtrip(time.monotonic() + 10.0):
                    raise RuntimeError(f"a {kind} reply was lost after the warm-up")
            seconds = time.perf_counter() - start
            graph.stop_checked()
        finally:
            graph.stop()
        return roundtrips / seconds


def in_process_step_us(rule_base: str, steps: int) -> float:
    """CPU µs per learning step of the learner the graph's learner node runs for ``rule_base`` (its default
    parameters, seed 0), in process: the agent's part of each step (state, firing, eq. 7, action choice, command)
    over ``steps`` transitions in the default world, timed with the thread's CPU clock around the agent's calls only
    (the world's step and the episode-end work are not counted)."""
    from fuzzy_q_ros.navigation.lifecycle import RuleBaseLifecycle, learner_options
    from sim_node.world import World, WorldConfig

    lifecycle = RuleBaseLifecycle(*learner_options({"checkpoint_out": "", "rule_base": rule_base, "seed": 0}))
    clock = time.thread_time_ns
    spent = transitions = 0
    with World(WorldConfig(seed=0)) as world:
        while transitions < steps:
            agent = lifecycle.agent
            obs = world.reset()
            began = clock()
            command = agent.start(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance)
            spent += clock() - began
            while command is not None:
                obs, reward, terminated, truncated, info = world.step(command)
                began = clock()
                command = agent.step(obs.ranges, obs.angles, obs.goal_bearing, obs.goal_distance, reward=reward,
                                     terminated=terminated, truncated=truncated)
                spent += clock() - began
                transitions += 1
            lifecycle.end_episode(info["outcome"])
    return spent / transitions / 1e3


def train_graph(steps: int, out: Path, rule_base: str = "full") -> dict[str, float]:
    """Lockstep training of the ``rule_base`` learner through the three node processes for ``steps`` learning
    steps."""
    from fuzzy_q_ros.navigation.defaults import RUN_CHECKPOINT, RUN_RECORDING
    from fuzzy_q_ros.orchestration.graph_run import run_graph

    parameters = {
        "sim_node": {"mode": "lockstep", "seed": 0},
        "learner_node": {"mode": "train", "seed": 0, "max_steps": steps, "rule_base": rule_base,
                         "checkpoint_out": str(out / RUN_CHECKPOINT)},
        "monitor_node": {"recording_path": str(out / RUN_RECORDING)},
    }
    record, seconds = run_graph(out, parameters)
    first, last = record.episodes[0], record.episodes[-1]
    learner = record.counters["learner_node"]
    sim = record.counters["sim_node"]
    if sim["steps"] != learner["transitions"]:
        raise RuntimeError(f"the sim stepped {sim['steps']} times but the learner learned {learner['transitions']}")
    return {
        "train_steps_per_s": (last["global_step"] - first["global_step"])
        / (last["wall_time_s"] - first["wall_time_s"]),
        "decision_latency_ms_p50": learner["decision_latency_us_p50"] / 1000.0,
        "decision_latency_ms_p99": learner["decision_latency_us_p99"] / 1000.0,
        "graph_wall_time_s": seconds,
        "cpu_us_per_step": record.cpu_us_per_step(),
        "graph_steps": learner["transitions"],
        "graph_episodes": learner["episodes"],
    }


def run(quick: bool) -> dict:
    steps, roundtrips, in_process_steps = (3_000, 1_000, 1_500) if quick else (30_000, 10_000, 10_000)
    limits: dict[str, list[float]] = {"pingpong": [], "lockstep": []}
    graphs: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="fuzzy_q_bench_graph_") as directory:
        out = Path(directory)

        def limits_once() -> None:
            for kind, rates in limits.items():
                rates.append(pingpong(roundtrips, out, kind=kind))

        limits_once()
        pinned = pingpong(roundtrips, out, pin=True)
        for rule_base in RULE_BASES:
            graphs[rule_base] = train_graph(steps, out, rule_base)
            graphs[rule_base]["in_process_step_us"] = in_process_step_us(rule_base, in_process_steps)
            limits_once()
    graph = graphs["full"]
    rate, lockstep = (statistics.median(limits[kind]) for kind in ("pingpong", "lockstep"))
    metrics = {
        "train_steps_per_s": graph["train_steps_per_s"],
        "pingpong_roundtrips_per_s": rate,
        "lockstep_limit_steps_per_s": lockstep,
        "steps_per_roundtrip_ratio": graph["train_steps_per_s"] / rate,
        "steps_per_lockstep_limit_ratio": graph["train_steps_per_s"] / lockstep,
        "decision_latency_ms_p50": graph["decision_latency_ms_p50"],
        "decision_latency_ms_p99": graph["decision_latency_ms_p99"],
    }
    for rule_base, result in graphs.items():
        suffix = "" if rule_base == "full" else f"_{rule_base}"
        result["learner_cpu_us_per_step"] = result["cpu_us_per_step"].get("learner_node", math.nan)
        metrics[f"learner_overhead_ratio{suffix}"] = result["learner_cpu_us_per_step"] / result["in_process_step_us"]
        if suffix:
            metrics[f"train_steps_per_s{suffix}"] = result["train_steps_per_s"]
            metrics[f"steps_per_lockstep_limit_ratio{suffix}"] = result["train_steps_per_s"] / lockstep
    data = {**graph, "graphs": graphs, "pingpong_runs": limits["pingpong"], "lockstep_limit_runs": limits["lockstep"],
            "pingpong_pinned_roundtrips_per_s": pinned, "roundtrips": roundtrips, "steps": steps,
            "in_process_steps": in_process_steps}
    return {"metrics": metrics, "data": data}

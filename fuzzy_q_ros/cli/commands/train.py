"""`fuzzy_q train`: learn through the three-process graph (sim_node, learner_node, monitor_node) over real DDS.

The run itself is :func:`fuzzy_q_ros.orchestration.graph_run.run_graph`; this command sets the nodes' parameters
from its options, shows a progress line, writes ``summary.json`` (the sim's step counter and the learner's
transition counter must agree exactly: ``transitions_match``; ``episodes_missed_by_cli`` counts the learner's episodes
this process did not receive) and evaluates the checkpoint greedily on unseen seeds.

``--out DIR`` receives ``checkpoint.npz``, ``fuzzy_q.rrd``, ``summary.json`` and one log per node; with ``--bag``
also ``bag/``, a rosbag2 bag (MCAP) of the run's topics (:func:`fuzzy_q_ros.orchestration.graph_run.run_graph`).

Every exit writes ``summary.json`` with a ``status``: ``complete`` (exit code 0), ``failed`` (a node died beyond
``--restarts``, the graph stalled, bad input: exit code 2), ``interrupted`` (SIGINT, 130) or ``terminated`` (SIGTERM,
143); the nodes are stopped first in every case. A dead monitor is restarted into a new recording file and a dead
sim or learner is restarted from the last checkpoint up to ``--restarts`` times
(:class:`fuzzy_q_ros.orchestration.graph_run.Supervisor`); ``restarts`` in the summary lists what happened.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import signal
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fuzzy_q_ros.cli.jsonout import print_json, stdout_to_stderr
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig
from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.defaults import (
    ADAPTIVE_MAX_PARAMETERS,
    CHECKPOINT_EVERY_SECONDS,
    DEFAULT_STEPS,
    EVAL_SEED,
    FINAL_EVAL_EPISODES,
    MAX_MINUTES,
    RULE_BASES,
    RUN_BAG,
    RUN_CHECKPOINT,
    RUN_RECORDING,
    RUN_SUMMARY,
    STABILITY_WINDOW,
    learner_config,
)
from fuzzy_q_ros.navigation.designs import DESIGN_NAMES, design_named, full_consequents
from fuzzy_q_ros.navigation.evaluation import robot_settings
from fuzzy_q_ros.navigation.state import PARTITION_FIELDS, StateDesign
from fuzzy_q_ros.orchestration.ros_domain import LAST_DOMAIN
from fuzzy_q_ros.task import LAYOUTS, OBSTACLE_COUNT, ROBOTS
from sim_node.world_config import ROBOT_PRESETS

if TYPE_CHECKING:
    from fuzzy_q_ros.orchestration.graph_run import RunRecord

NAME = "train"
HELP = "train a fuzzy Q-learner through the sim/learner/monitor node graph on a private ROS 2 domain"
EXIT_CODES = {"complete": 0, "failed": 2, "interrupted": 130, "terminated": 143}
"""summary.json's ``status`` -> the exit code (128 + the signal for a signal)."""
SIGNAL_STATUS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


class Stopped(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived while the run was going on."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signal.Signals(signum).name}")
        self.signum = signum


def _number(kind: type, low: float) -> Callable[[str], float]:
    """An argparse type: a finite ``kind`` (int or float) >= ``low``."""

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, "
                                             f"got {text!r}") from None
        if not (math.isfinite(value) and value >= low):
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {text}")
        return value

    return parse


_positive = _number(int, 1)
_non_negative = _number(int, 0)
_minutes = _number(float, 0.0)
DESIGN_PARAMETERS = PARTITION_FIELDS
"""The learner node's parameters that ``--design`` sets."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/latest"),
                        help="directory for the checkpoint, the .rrd recording, summary.json and the node logs "
                             "(default runs/latest)")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=_positive, help="train for this many episodes")
    budget.add_argument("--steps", type=_positive,
                        help="train until the first episode end at or after this many learning steps "
                             f"(default {DEFAULT_STEPS})")
    parser.add_argument("--max-minutes", type=_minutes, default=MAX_MINUTES,
                        help="also stop at the first episode end after this much training wall time "
                             f"(default {MAX_MINUTES:g}; 0 = no limit)")
    parser.add_argument("--seed", type=_non_negative, default=0,
                        help="seed of the world's episode sequence and of the learner's exploration (default 0)")
    parser.add_argument("--robot", choices=ROBOTS, default=ROBOTS[0],
                        help=f"the robot and its layout (default {ROBOTS[0]}; diff_drive: a TurtleBot3-Burger-"
                             "like unicycle in the default layout scaled to it, sim_node.world_config.ROBOT_PRESETS)")
    parser.add_argument("--layout", choices=LAYOUTS, default=LAYOUTS[0], help=f"world layout (default {LAYOUTS[0]})")
    parser.add_argument("--obstacles", type=_non_negative, default=OBSTACLE_COUNT,
                        help=f"obstacles of the random layout (default {OBSTACLE_COUNT})")
    parser.add_argument("--resume", type=Path, metavar="RUN_CHECKPOINT", help="continue training from this checkpoint")
    parser.add_argument("--restarts", type=_non_negative, default=0,
                        help="restart a dead sim_node or learner_node (both, the learner from the last checkpoint) up "
                             "to this many times (default 0: a dead sim or learner ends the run; a dead monitor is "
                             "always restarted)")
    parser.add_argument("--checkpoint-seconds", type=_minutes, default=CHECKPOINT_EVERY_SECONDS,
                        help="the learner also checkpoints at the first episode end this many seconds after its last "
                             f"checkpoint (default {CHECKPOINT_EVERY_SECONDS:g}; 0 = by episodes only)")
    parser.add_argument("--rule-base", choices=RULE_BASES, default=RULE_BASES[0],
                        help="learn on the full rule base, in the HOSVD-reduced form at fixed ranks, or in the "
                             "reduced form from the first step (reduced_adaptive: Q̃ = 0, fixed ranks unless "
                             "--growth-threshold); every form learns with its recipe on the design "
                             "(fuzzy_q_ros.navigation.lifecycle.form_recipe: ranks and step sizes; default full)")
    parser.add_argument("--design", choices=DESIGN_NAMES,
                        help="named state design (fuzzy_q_ros.navigation.designs; default: the robot's own); "
                             "dense holds 1.16e10 consequents in full and learns only with reduced_adaptive")
    parser.add_argument("--growth-threshold", type=_number(float, 0.0),
                        help="reduced_adaptive: grow a mode's rank when its accumulated unrepresented update exceeds "
                             "this (Q̃ units, > 0; default: the recipe's fixed ranks)")
    parser.add_argument("--max-parameters", type=_positive,
                        help="reduced_adaptive with --growth-threshold: stored-size budget of rank growth (default "
                             f"{ADAPTIVE_MAX_PARAMETERS:,})")
    parser.add_argument("--replay-ratio", type=_non_negative, metavar="K",
                        help="replay K transitions from the learner's buffer after each learning step (eq. 7, current "
                             f"step sizes, no visit counted; default {FQLConfig.replay_ratio}: no replay)")
    parser.add_argument("--replay-capacity", type=_positive, metavar="N",
                        help=f"transitions the replay buffer holds (default {FQLConfig.replay_capacity:,})")
    parser.add_argument("--n-step", type=_positive, metavar="N",
                        help="learn from N-step returns: each update bootstraps from max Q̃ N steps later with the N "
                             f"rewards between, truncated at the episode's end (default {FQLConfig.n_step}: eq. 7's "
                             "one-step target)")
    parser.add_argument("--live-viewer", action="store_true",
                        help="also serve a rerun web viewer on http://127.0.0.1:9090 during training")
    parser.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS",
                        help="address the live viewer (and its gRPC server) listen on (default 127.0.0.1: this host "
                             "only; 0.0.0.0: every interface)")
    parser.add_argument("--eval-episodes", type=_non_negative, default=FINAL_EVAL_EPISODES,
                        help="greedy evaluation episodes on unseen seeds after training, in-process (default "
                             f"{FINAL_EVAL_EPISODES}; 0 skips)")
    parser.add_argument("--no-pin", action="store_true",
                        help="let the OS place the node processes (default: sim_node and learner_node share one CPU, "
                             "the monitor gets the others, all under SCHED_BATCH; see "
                             "fuzzy_q_ros.orchestration.launcher.lockstep_placement)")
    parser.add_argument("--bag", action="store_true",
                        help="also record the run's topics into DIR/bag, a rosbag2 bag with MCAP storage (a recorder "
                             "process off the lockstep pair's CPU takes the messages serialized)")
    parser.add_argument("--domain", type=_number(int, 0), metavar="N",
                        help=f"run the graph on ROS_DOMAIN_ID N (0..{LAST_DOMAIN}; refused when another fuzzy_q run "
                             "holds it or a ROS 2 node is on it; default: a free one with no node on it, printed at "
                             "start and kept in summary.json)")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")


def design_parameters(name: str) -> dict[str, Any]:
    """The learner node's state-design parameters (:data:`DESIGN_PARAMETERS`, tuples as lists) of the design
    called ``name`` (:data:`~fuzzy_q_ros.navigation.designs.DESIGNS`)."""
    design = design_named(name)
    values = {field: getattr(design, field) for field in DESIGN_PARAMETERS}
    return {field: list(value) if isinstance(value, tuple) else value for field, value in values.items()}


def check_form(args: argparse.Namespace) -> None:
    """FuzzyQError before any node starts when the rule base cannot learn on the design: a design too large to
    hold in full with ``full`` or ``reduced`` (the learner would refuse it at start-up), a growth threshold of 0."""
    from fuzzy_q_ros.navigation.lifecycle import refuse_unholdable

    if args.design is not None and args.rule_base != "reduced_adaptive":
        refuse_unholdable(full_consequents(design_named(args.design)),
                          f"--design {args.design} --rule-base {args.rule_base}: the full rule base")
    if args.growth_threshold is not None and args.rule_base != "reduced_adaptive":
        raise FuzzyQError("--growth-threshold: ranks grow only with --rule-base reduced_adaptive")
    if args.growth_threshold is not None and not args.growth_threshold > 0:
        raise FuzzyQError(f"--growth-threshold must be > 0, got {args.growth_threshold:g}")
    replay = [f"--{name.replace('_', '-')}" for name in ("replay_ratio", "replay_capacity", "n_step")
              if getattr(args, name) is not None]
    if replay and args.resume is not None:
        raise FuzzyQError(f"{' and '.join(replay)}: a resumed run keeps its checkpoint's hyper-parameters; train anew "
                          "to change them")
    if args.max_parameters is not None and args.growth_threshold is None:
        raise FuzzyQError("--max-parameters: a budget of rank growth needs --growth-threshold")


def check_resume(args: argparse.Namespace) -> None:
    """FuzzyQError before any node starts when ``--resume``'s checkpoint is refused by its reader (labels its arrays
    deny included) or was trained for another robot or state design than ``--robot`` and ``--design`` ask for (the
    learner would refuse it only once the monitor and the sim run)."""
    if args.resume is None:
        return
    from fuzzy_q_ros.navigation.checkpoints import load_learner
    from fuzzy_q_ros.navigation.trained_task import read_labels

    value_function = load_learner(args.resume).value_function
    labels = read_labels(args.resume)
    if labels.robot != args.robot:
        raise FuzzyQError(f"--resume: {args.resume} was trained for the {labels.robot} robot, not --robot "
                          f"{args.robot}: use --robot {labels.robot}")
    _, design = robot_settings(args.robot)
    if args.design is not None:
        named = design_named(args.design)
        design = dataclasses.replace(design, **{field: getattr(named, field) for field in DESIGN_PARAMETERS})
    if not design.matches(value_function):
        asked = f"--design {args.design}" if args.design is not None else f"the {args.robot} robot's own design"
        hint = f": use --design {labels.design}" if labels.design is not None else ""
        raise FuzzyQError(f"--resume: {args.resume} was trained with another state design than {asked} (its "
                          f"partitions differ){hint}")


def check_bind(address: str) -> None:
    """FuzzyQError before any node starts when ``--bind`` is neither an IP address nor a host name that resolves
    (the monitor would die on it at every restart)."""
    from fuzzy_q_ros.recording import bind_ip

    try:
        bind_ip(address)
    except FuzzyQError as error:
        raise FuzzyQError(f"--bind: {error}") from None


def node_parameters(args: argparse.Namespace, out: Path, steps: int | None) -> dict[str, dict[str, Any]]:
    """The ``-p`` overrides of each node for this run (everything else comes from ``config/<node>.yaml``): the sim
    takes the ``--robot``'s :data:`~sim_node.world_config.ROBOT_PRESETS` entry, the learner its state design
    fields that differ from the defaults and its beam count."""
    learner: dict[str, Any] = {
        "mode": "train", "rule_base": args.rule_base, "seed": args.seed,
        "checkpoint_in": str(args.resume) if args.resume else "", "checkpoint_out": str(out / RUN_CHECKPOINT),
        "max_episodes": args.episodes or 0, "max_steps": steps or 0, "max_seconds": 60.0 * args.max_minutes,
        "checkpoint_every_seconds": float(args.checkpoint_seconds),
    }
    if steps is not None and args.resume is None:
        learner["epsilon_decay_steps"] = learner_config(steps, args.seed).epsilon_decay_steps
    world, design = robot_settings(args.robot)
    preset = ROBOT_PRESETS[args.robot]
    default = dataclasses.asdict(StateDesign())
    learner.update({name: list(value) if isinstance(value, tuple) else value
                    for name, value in dataclasses.asdict(design).items() if value != default[name]})
    if "num_rays" in preset:
        learner["num_rays"] = world.num_rays
    if args.design is not None:
        learner.update(design_parameters(args.design))
    if args.growth_threshold is not None:
        learner["growth_threshold"] = float(args.growth_threshold)
    if args.max_parameters is not None:
        learner["max_parameters"] = args.max_parameters
    for name in ("replay_ratio", "replay_capacity", "n_step"):
        if getattr(args, name) is not None:
            learner[name] = getattr(args, name)
    return {
        "sim_node": {"mode": "lockstep", **preset, "seed": args.seed, "layout": args.layout,
                     "obstacle_count": args.obstacles},
        "learner_node": learner,
        "monitor_node": {"recording_path": str(out / RUN_RECORDING), "serve_web_viewer": bool(args.live_viewer),
                         "bind_address": args.bind},
    }


class ProgressLine:
    """One progress line on stderr: episodes, learning steps, steps/s (last interval), rolling success, ε."""

    def __init__(self, steps: int | None, episodes: int | None) -> None:
        self.steps, self.episodes = steps, episodes
        self.tty = sys.stderr.isatty()
        self.last: tuple[float, int] | None = None

    def __call__(self, record: RunRecord) -> None:
        latest = record.episodes[-1] if record.episodes else None
        step = latest["global_step"] if latest else 0
        now = time.monotonic()
        rate = (step - self.last[1]) / (now - self.last[0]) if self.last and now > self.last[0] else 0.0
        self.last = (now, step)
        episodes = f"{len(record.episodes):,}" + (f"/{self.episodes:,}" if self.episodes else "")
        steps = f"{step:,}" + (f"/{self.steps:,}" if self.steps else "")
        text = f"fuzzy_q train: episodes {episodes}  steps {steps}  {rate:,.0f} steps/s"
        if latest is not None:
            text += f"  success {100 * latest['success_rate']:.1f}% (rolling)  ε {latest['epsilon']:.3f}"
        sys.stderr.write(("\r" + text + "\033[K") if self.tty else text + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.tty and self.last is not None:
            sys.stderr.write("\n")


def summarise(args: argparse.Namespace, parameters: Mapping[str, Any], record: RunRecord,
              seconds: float, steps: int | None) -> dict[str, Any]:
    """summary.json: parameters, seeds, the learning curve, totals, rates, the nodes' final counters."""
    from fuzzy_q_ros.navigation.metrics import OUTCOMES, stability, windowed_curve

    sim = record.counters.get("sim_node", {})
    learner = record.counters.get("learner_node", {})
    curve = record.episodes
    totals = {outcome: sum(point["outcome"] == outcome for point in curve) for outcome in OUTCOMES}
    missing = record.episodes_learned() - len(curve) if learner else 0
    training_s = (curve[-1]["wall_time_s"] - curve[0]["wall_time_s"]) if len(curve) > 1 else math.nan
    training_steps = (curve[-1]["global_step"] - curve[0]["global_step"]) if len(curve) > 1 else 0
    steps_done = learner.get("global_step", record.segment_start.global_step) - record.start.global_step
    unit, done = ("steps", steps_done) if steps else ("episodes", len(curve))
    settled = record.done()
    summary: dict[str, Any] = {
        "status": record.status,
        "error": record.error,
        "parameters": {
            "episodes": args.episodes, "steps": steps, "seed": args.seed, "robot": args.robot, "layout": args.layout,
            "obstacles": args.obstacles, "rule_base": args.rule_base, "design": args.design,
            "resume": str(args.resume) if args.resume else None, "live_viewer": bool(args.live_viewer),
            "restarts": args.restarts, "checkpoint_seconds": args.checkpoint_seconds, "bag": bool(args.bag),
            "node_overrides": parameters,
        },
        "seeds": {"train": args.seed, "eval_first": EVAL_SEED, "eval_episodes": args.eval_episodes},
        "totals": {
            "episodes": len(curve), "steps": steps_done, **totals,
            "success_rate": totals["goal"] / len(curve) if curve else 0.0,
            "final_global_step": learner.get("global_step", 0),
        },
        "stopped_by": stopped_by(record.status, record.error, steps or args.episodes, done, unit),
        "budget": {"unit": unit, "asked": steps or args.episodes, "done": done, "max_minutes": args.max_minutes},
        "domain_id": record.domain_id,
        "domain_moves": record.domain_moves,
        "inspect": inspect_line(record.domain_id) if record.domain_id is not None else None,
        "restarts": record.events,
        "segments": record.segment + 1,
        "wall_time_s": seconds,
        "steps_per_s": training_steps / training_s if training_s > 0 else None,
        "decision_latency_ms_p50": learner.get("decision_latency_us_p50", math.nan) / 1000.0,
        "decision_latency_ms_p99": learner.get("decision_latency_us_p99", math.nan) / 1000.0,
        "cpu_us_per_step": record.cpu_us_per_step(),
        "cpu_placement": {name: sorted(cpus) for name, cpus in record.placement.items()} or None,
        "transitions_match": (bool(sim) and sim.get("steps") == learner.get("transitions")) if settled else None,
        "transitions_match_unknown": None if settled else (
            f"the run ended {record.status} before the counters settled (the sim's and the learner's last reports "
            "are of different instants, with steps in flight between them)"),
        "episodes_missed_by_cli": missing,
        "counters": record.counters,
        "stability": stability(windowed) if (windowed := windowed_curve(curve, STABILITY_WINDOW)) else None,
        "stability_window_episodes": STABILITY_WINDOW,
        "curve": curve,
        "ignored_messages": dict(record.ignored),
        "files": {"checkpoint": RUN_CHECKPOINT, "recording": RUN_RECORDING,
                  "recordings": [Path(path).name for path in record.recordings if path],
                  "bag": RUN_BAG if args.bag else None,
                  "logs": sorted(f"{name}.log" for name in [*parameters, *(["bag_recorder"] if args.bag else [])])},
    }
    if not math.isfinite(summary["decision_latency_ms_p50"]):
        summary["decision_latency_ms_p50"] = summary["decision_latency_ms_p99"] = None
    return summary


def final_eval(args: argparse.Namespace, checkpoint: Path) -> dict[str, Any] | None:
    """Greedy evaluation of the checkpoint on ``--eval-episodes`` unseen seeded worlds (in-process, no learning)."""
    if args.eval_episodes == 0:
        return None
    from fuzzy_q_ros.navigation.checkpoints import load_learner
    from fuzzy_q_ros.navigation.evaluation import evaluate

    world, _ = robot_settings(args.robot)
    return evaluate(load_learner(checkpoint), args.eval_episodes, layout=args.layout, obstacles=args.obstacles,
                    world=world).to_dict()


def bag_summary(bag: Path | None) -> dict[str, Any] | None:
    """``fuzzy_q bag info --json`` of the run's bag, once the recorder has closed it (else ``None``)."""
    if bag is None or not (bag / "metadata.yaml").is_file():
        return None
    from fuzzy_q_ros.nodes.bag_recorder import summary

    return summary(bag).to_dict()


def _stop(signum: int, _frame: object) -> None:
    """SIGINT / SIGTERM: end the run (once; the nodes are then stopped in order, whatever arrives meanwhile)."""
    for handled in SIGNAL_STATUS:
        signal.signal(handled, signal.SIG_IGN)
    raise Stopped(signum)


def run(args: argparse.Namespace) -> int:
    out = args.out
    if args.resume is not None and not args.resume.is_file():
        raise FuzzyQError(f"--resume: no checkpoint at {args.resume}")
    if out.exists() and not out.is_dir():
        raise FuzzyQError(f"--out {out} exists and is not a directory")
    from fuzzy_q_ros.orchestration.private_node import discovery_wait

    discovery_wait()
    check_form(args)
    check_resume(args)
    check_bind(args.bind)
    out.mkdir(parents=True, exist_ok=True)
    out = out.resolve()
    if args.resume is not None:
        args.resume = args.resume.resolve()
    bag = out / RUN_BAG if args.bag else None
    if bag is not None and bag.exists():
        raise FuzzyQError(f"--bag: {bag} exists already; a bag is written into a new directory (another --out)")
    from fuzzy_q_ros.orchestration.graph_run import RunRecord, run_graph

    record = RunRecord()
    steps = None if args.episodes else (args.steps or DEFAULT_STEPS)
    parameters = node_parameters(args, out, steps)
    failure: FuzzyQError | None = None
    previous = {signum: signal.signal(signum, _stop) for signum in SIGNAL_STATUS}
    try:
        with stdout_to_stderr() if args.json else contextlib.nullcontext():
            progress = ProgressLine(steps, args.episodes)
            if args.live_viewer:
                print(f"fuzzy_q train: live viewer at http://{args.bind}:9090 (monitor_node's web_viewer_port)",
                      file=sys.stderr)
            try:
                run_graph(out, parameters, progress, pin=not args.no_pin, restarts=args.restarts, record=record,
                          bag=bag, domain=args.domain, on_start=_announce_domain)
                record.status = "complete"
            except Stopped as stopped:
                record.status, record.error = SIGNAL_STATUS[stopped.signum], str(stopped)
            except FuzzyQError as error:
                record.status, record.error, failure = "failed", str(error), error
            except BaseException as error:
                record.status, record.error = "failed", f"{type(error).__name__}: {error}"
                _write_summary(out, summarise(args, parameters, record, record.seconds, steps))
                raise
            finally:
                progress.close()
            summary = summarise(args, parameters, record, record.seconds, steps)
            summary["bag"] = bag_summary(bag)
            summary["eval"] = None
            _write_summary(out, summary)
            summary["eval"] = final_eval(args, out / RUN_CHECKPOINT) if record.status == "complete" else None
            _write_summary(out, summary)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if args.json:
        print_json({key: value for key, value in summary.items() if key != "curve"})
    elif record.status == "complete":
        print(report(summary, out))
    if failure is not None:
        raise failure
    if record.status != "complete":
        budget = summary["budget"]
        print(f"fuzzy_q train: {record.status} ({record.error}) after {budget['done']:,} of "
              f"{budget['asked']:,} {budget['unit']}; wrote {out / RUN_SUMMARY}", file=sys.stderr)
    return EXIT_CODES[record.status]


def inspect_line(domain_id: int) -> str:
    """The command that lists the topics of a graph on ``domain_id``."""
    return f"ROS_DOMAIN_ID={domain_id} fuzzy_q topic list"


def _announce_domain(record: RunRecord) -> None:
    print(f"fuzzy_q train: the graph runs on ROS_DOMAIN_ID {record.domain_id} (loopback only); inspect it with "
          f"`{inspect_line(record.domain_id)}`", file=sys.stderr, flush=True)


def stopped_by(status: str, error: str | None, asked: int | None, done: int, unit: str) -> str:
    """What ended the training: its budget (``steps`` or ``episodes``), ``max_minutes`` (the wall-clock cap came
    first: fewer than ``asked`` done), the signal, or ``failure``."""
    if status in SIGNAL_STATUS.values():
        return f"signal ({error})"
    if status != "complete":
        return "failure"
    return "max_minutes" if asked is not None and done < asked else unit


def _write_summary(out: Path, summary: Mapping[str, Any]) -> None:
    (out / RUN_SUMMARY).write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")


def report(summary: Mapping[str, Any], out: Path) -> str:
    """A few human-readable lines about a finished run."""
    totals = summary["totals"]
    lines = [
        f"trained {totals['episodes']:,} episodes, {totals['steps']:,} steps in {summary['wall_time_s']:.0f} s "
        f"({(summary['steps_per_s'] or 0):,.0f} steps/s); outcomes goal {totals['goal']}, collision "
        f"{totals['collision']}, timeout {totals['timeout']}",
        f"every simulated step became one learning transition: {summary['transitions_match']}",
    ]
    if summary.get("eval"):
        ev = summary["eval"]
        lines.append(f"greedy eval on {ev['episodes']} unseen worlds (seeds {ev['seeds'][0]}..{ev['seeds'][1]}): "
                     f"success {100 * ev['success_rate']:.1f}%, collision {100 * ev['collision_rate']:.1f}%, "
                     f"timeout {100 * ev['timeout_rate']:.1f}%")
    budget = summary["budget"]
    if summary["stopped_by"] == "max_minutes":
        lines.append(f"stopped by --max-minutes {budget['max_minutes']:g} after {budget['done']:,} of "
                     f"{budget['asked']:,} {budget['unit']} (the budget was cut; --max-minutes 0 lifts the cap)")
    lines.append(f"wrote {out / RUN_CHECKPOINT}, {out / RUN_RECORDING}, {out / RUN_SUMMARY} "
                 f"(play back: rerun {out / RUN_RECORDING})")
    return "\n".join(lines)

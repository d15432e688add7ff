"""`fuzzy_q bag record [-o DIR] [-a | TOPIC …] [--duration S]` and `fuzzy_q bag info DIR [--json]`: rosbag2 bags
with MCAP storage, like `ros2 bag record -s mcap` and `ros2 bag info`, without rosbag2
(:mod:`fuzzy_q_ros.nodes.bag_recorder`: rosbags writes the container and ``metadata.yaml``).

``record`` subscribes to the named topics (or all, ``-a``) as they appear on this ROS_DOMAIN_ID, takes the messages
serialized and writes them into the new directory DIR (default ``rosbag2_YYYY_MM_DD-HH_MM_SS``, as rosbag2 names
it) until Ctrl-C, SIGTERM or ``--duration`` seconds; it then closes the bag (``metadata.yaml`` written) and prints
the message count per topic. ``info`` prints the files, size, storage, duration, message count and per topic its
type and count; with ``--json`` exactly one JSON object (the keys of
:meth:`~fuzzy_q_ros.nodes.bag_recorder.BagSummary.to_dict`).
"""

from __future__ import annotations

import argparse
import signal
import threading
import time
from pathlib import Path

from fuzzy_q_ros.cli.jsonout import print_json

NAME = "bag"
HELP = "record topics into a rosbag2 bag with MCAP storage, or summarise a bag, like `ros2 bag record` / `info`"
SPIN_S = 0.1
"""Longest wait of one spin of the recorder, so that a stop is acted on within this time."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    verbs = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    record = verbs.add_parser("record", help="record topics until Ctrl-C (or --duration)")
    record.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record, e.g. /scan /cmd_vel")
    record.add_argument("-a", "--all", action="store_true", help="record every topic of the graph")
    record.add_argument("-o", "--output", type=Path, help="new bag directory (default rosbag2_<date>-<time>)")
    record.add_argument("--duration", type=float, help="stop after this many seconds")
    info = verbs.add_parser("info", help="files, duration and message counts of a bag")
    info.add_argument("bag", type=Path, help="bag directory (holding metadata.yaml)")
    info.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    return record(args) if args.verb == "record" else show_info(args)


def record(args: argparse.Namespace) -> int:
    from fuzzy_q_ros.errors import FuzzyQError

    if args.all == bool(args.topics):
        raise FuzzyQError("give either -a or the topics to record")
    if args.duration is not None and not args.duration > 0:
        raise FuzzyQError(f"--duration must be > 0, got {args.duration}")
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from fuzzy_q_ros.nodes.bag_recorder import BagRecorder, close_and_report, open_writer

    output = args.output or Path(time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    writer = open_writer(output)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = BagRecorder(writer, list(args.topics), record_all=args.all, start_parameter_services=False)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        end = None if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set() and (end is None or time.monotonic() < end):
            executor.spin_once(timeout_sec=SPIN_S)
    except ExternalShutdownException:
        pass
    finally:
        close_and_report(node, writer, output)
    return 0


def show_info(args: argparse.Namespace) -> int:
    from fuzzy_q_ros.nodes.bag_recorder import summary

    bag = summary(args.bag)
    if args.json:
        print_json(bag.to_dict())
        return 0
    width = max((len(t.name) for t in bag.topics), default=0)
    print(f"Files:             {', '.join(bag.files)}")
    print(f"Bag size:          {bag.size_bytes} B")
    print(f"Storage id:        {bag.storage}")
    print(f"Duration:          {(bag.end_ns - bag.start_ns) / 1e9:.9f} s")
    print(f"Start:             {bag.start_ns} ns")
    print(f"End:               {bag.end_ns} ns")
    print(f"Messages:          {bag.messages}")
    print("Topic information:")
    for t in bag.topics:
        print(f"  {t.name:<{width}}  {t.type}  {t.count} messages  ({t.serialization_format})")
    return 0

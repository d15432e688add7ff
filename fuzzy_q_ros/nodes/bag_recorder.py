"""A rosbag2 recorder without rosbag2: serialized messages from DDS into a bag with MCAP storage, written by the
``rosbags`` library (the container, its ``metadata.yaml`` and the message definitions are rosbags', as ``ros2 bag
info`` and ``ros2 bag play`` read them), and the summary of a bag read back with rosbags' reader.

:class:`BagRecorder` subscribes to the chosen topics (or every topic with ``record_all``) as they appear in the
graph, re-checking every :data:`DISCOVERY_PERIOD_S`, and takes each message serialized (``raw=True``): no message is
deserialized, so recording costs the recorder's process one copy per message and the publishers nothing but one
more reader. The subscription's QoS follows the publishers', as rosbag2's does: RELIABLE when every publisher offers
it, else BEST_EFFORT; TRANSIENT_LOCAL when every publisher offers it (a latched topic's last sample is recorded),
else VOLATILE; KEEP_LAST :data:`DEPTH`. Each message is stamped with its receipt time (ns since the epoch, system
clock), as rosbag2 does by default. A topic whose type the Jazzy type store of rosbags does not know is not recorded;
it is named in the log and in :attr:`BagRecorder.skipped`.

Topics whose type and publisher QoS are known beforehand (``known``) are subscribed at once, before any publisher
exists, so a recorder started before a graph misses none of their messages. Every subscription is in the node's
``hot`` group, which :func:`spin_in_batches` takes in batches: :func:`main`, the recorder process of
``fuzzy_q train --bag`` (``python -m fuzzy_q_ros.nodes.bag_recorder --output DIR``), records
:data:`msg_tools.conversions.topics.TRAINING_TOPICS` that way and reports on ``/diagnostics`` (status
:data:`STATUS_NAME`: ``recorded <topic>`` and ``publishers <topic>``, the publishers matched so far) until SIGINT.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from fuzzy_q_ros.errors import FuzzyQError
from msg_tools import conversions as cv
from msg_tools import hot_path
from msg_tools.conversions.topics import TRAINING_TOPICS

NODE_NAME = "fuzzy_q_bag_recorder"
"""The recorder's node name, followed by its process id (several recorders can share a domain)."""
DISCOVERY_PERIOD_S = 0.2
"""How often the graph is searched for the topics to record."""
DEPTH = 1000
"""Subscription history: a burst this long is kept while the recorder catches up."""
BAG_VERSION = 9
"""The rosbag2 metadata version Jazzy writes."""
BATCH_PERIOD_S = 0.005
"""How often :func:`spin_in_batches` takes the waiting messages: at a lockstep rate of 1,000+ steps/s a wake-up per
message cost the recorder process about as much as writing it."""
STATUS_NAME = "bag_recorder"
"""The recorder's status on ``/diagnostics`` (with ``report``)."""
REPORT_PERIOD_S = 1.0
_NEVER = QosTime(0, 0)


def typestore() -> object:
    """The rosbags type store of ROS 2 Jazzy's standard messages."""
    return get_typestore(Stores.ROS2_JAZZY)


def message_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Name`` (its package must be installed)."""
    package, kind, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError) as error:
        raise FuzzyQError(f"message type {type_name} is not installed: {error}") from None


def subscription_qos(offered: list[QoSProfile]) -> QoSProfile:
    """The recorder's QoS for a topic whose publishers offer ``offered`` (module docstring)."""
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def bag_qos(profile: QoSProfile) -> Qos:
    """An offered rclpy profile as the rosbags ``Qos`` the bag's metadata lists (``ros2 bag play`` offers it)."""
    return Qos(QosHistory(int(profile.history)), int(profile.depth), QosReliability(int(profile.reliability)),
               QosDurability(int(profile.durability)), _NEVER, _NEVER, QosLiveliness(int(profile.liveliness)),
               _NEVER, False)


class BagRecorder(Node):
    """Records ``topics`` (or every topic, ``record_all``) into an open rosbags ``Writer`` (module docstring)."""

    def __init__(self, writer: Writer, topics: list[str], *, record_all: bool,
                 known: Mapping[str, tuple[str, QoSProfile]] | None = None, report: bool = False,
                 **kwargs: object) -> None:
        super().__init__(f"{NODE_NAME}_{os.getpid()}", **kwargs)
        if not record_all and not topics:
            raise FuzzyQError("name the topics to record, or record all of them (-a)")
        self.writer, self.wanted, self.record_all = writer, set(topics), record_all
        self.types = typestore()
        self.counts: Counter[str] = Counter()
        self.skipped: dict[str, str] = {}
        self._recorded: dict[str, object] = {}
        self.hot = hot_path.HotCallbackGroup()
        for topic, (type_name, offered) in (known or {}).items():
            self._record(topic, type_name, [offered])
        self.discover()
        self.create_timer(DISCOVERY_PERIOD_S, self.discover)
        if report:
            self._report_pub = self.create_publisher(DiagnosticArray, cv.DIAGNOSTICS_TOPIC, cv.DIAGNOSTICS_QOS)
            self.create_timer(REPORT_PERIOD_S, self.report)

    def discover(self) -> None:
        """Subscribe to every wanted topic that has appeared since the last look."""
        own = {self.get_name()}
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self.skipped:
                continue
            if not (self.record_all or topic in self.wanted):
                continue
            publishers = [info for info in self.get_publishers_info_by_topic(topic) if info.node_name not in own]
            if not publishers:
                continue
            self._record(topic, types[0], [info.qos_profile for info in publishers])

    def _record(self, topic: str, type_name: str, offered: list[QoSProfile]) -> None:
        """Subscribe to ``topic`` of ``type_name`` whose publishers offer ``offered`` (or skip it, saying why)."""
        if type_name not in self.types.fielddefs:
            self.skipped[topic] = f"type {type_name} is not in the ROS 2 Jazzy type store"
            self.get_logger().warning(f"not recording {topic}: {self.skipped[topic]}")
            return
        try:
            msg_type = message_class(type_name)
        except FuzzyQError as error:
            self.skipped[topic] = str(error)
            self.get_logger().warning(f"not recording {topic}: {error}")
            return
        connection = self.writer.add_connection(topic, type_name, typestore=self.types,
                                                offered_qos_profiles=[bag_qos(p) for p in offered])
        self._recorded[topic] = self.create_subscription(
            msg_type, topic, self._writer_of(topic, connection), subscription_qos(offered), raw=True,
            callback_group=self.hot)
        self.get_logger().info(f"recording {topic} ({type_name})")

    def report(self) -> None:
        """``/diagnostics``: per recorded topic the messages written and the publishers matched."""
        counters = {f"recorded {topic}": self.counts[topic] for topic in self.recording}
        counters.update((f"publishers {topic}", subscription.get_publisher_count())
                        for topic, subscription in sorted(self._recorded.items()))
        self._report_pub.publish(cv.encode_counters(STATUS_NAME, counters, self.get_clock().now().nanoseconds,
                                                    f"{sum(self.counts.values())} messages"))

    def _writer_of(self, topic: str, connection: object) -> object:
        write, counts = self.writer.write, self.counts

        def on_message(data: bytes) -> None:
            write(connection, time.time_ns(), data)
            counts[topic] += 1

        return on_message

    @property
    def recording(self) -> list[str]:
        """The topics subscribed so far."""
        return sorted(self._recorded)


def open_writer(path: Path) -> Writer:
    """An open rosbags writer of a new bag directory ``path`` with MCAP storage (an existing path -> FuzzyQError)."""
    if path.exists():
        raise FuzzyQError(f"{path} exists already; a bag is written into a new directory")
    writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    return writer


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: its name, type, message count and serialization format."""

    name: str
    type: str
    count: int
    serialization_format: str


@dataclass(frozen=True)
class BagSummary:
    """What ``ros2 bag info`` shows of a bag, read with rosbags' reader."""

    path: str
    files: list[str]
    size_bytes: int
    storage: str
    start_ns: int
    end_ns: int
    messages: int
    topics: list[TopicSummary]

    def to_dict(self) -> dict:
        return {"path": self.path, "files": self.files, "size_bytes": self.size_bytes, "storage": self.storage,
                "start_ns": self.start_ns, "end_ns": self.end_ns, "duration_s": (self.end_ns - self.start_ns) / 1e9,
                "messages": self.messages,
                "topics": [{"name": t.name, "type": t.type, "count": t.count,
                            "serialization_format": t.serialization_format} for t in self.topics]}


def summary(path: Path) -> BagSummary:
    """The :class:`BagSummary` of the bag directory ``path`` (not a bag, or unreadable -> FuzzyQError)."""
    if not (path / "metadata.yaml").is_file():
        raise FuzzyQError(f"{path} is not a rosbag2 bag (no metadata.yaml)")
    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        files = list(info["relative_file_paths"])
        with Reader(path) as reader:
            topics = [TopicSummary(c.topic, c.msgtype, c.msgcount, c.ext.serialization_format)
                      for c in sorted(reader.connections, key=lambda c: c.topic)]
            empty = reader.message_count == 0
            return BagSummary(str(path), files, sum((path / name).stat().st_size for name in files),
                              info["storage_identifier"], 0 if empty else reader.start_time,
                              0 if empty else reader.end_time, reader.message_count, topics)
    except Exception as error:  # rosbags raises its own error classes; OSError, YAML and key errors for broken bags
        raise FuzzyQError(f"cannot read the bag {path}: {error}") from None


def spin_in_batches(node: BagRecorder, period: float = BATCH_PERIOD_S) -> None:
    """Spin ``node`` until its context shuts down (then raise ``ExternalShutdownException``): every ``period`` s take
    every message waiting on its subscriptions (up to :data:`DEPTH` per topic wait in the middleware), then run its
    timers that are due, instead of waking for each message."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    node.hot.claimed = True
    try:
        while node.context.ok():
            for subscription in list(node._recorded.values()):
                taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
                while taken is not None:
                    subscription.callback(taken[0])
                    taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
            hot_path.run_ready(executor)
            time.sleep(period)
        raise ExternalShutdownException()
    finally:
        node.hot.claimed = False
        executor.shutdown()


def close_and_report(node: BagRecorder | None, writer: Writer, output: Path) -> None:
    """Destroy ``node`` (None: it never started), shut rclpy down and close the bag, then print the messages
    written per topic and the topics not recorded, with the reason."""
    counts = dict(node.counts) if node is not None else {}
    skipped = dict(node.skipped) if node is not None else {}
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    writer.close()
    print(f"bag {output}: {sum(counts.values())} messages")
    for topic in sorted(counts):
        print(f"  {topic}: {counts[topic]}")
    for topic, reason in sorted(skipped.items()):
        print(f"  {topic}: not recorded ({reason})")


def main(args: list[str] | None = None) -> None:
    """The recorder process of ``fuzzy_q train --bag``: ``--output DIR`` (a new bag directory), then the ROS
    arguments; records :data:`~msg_tools.conversions.topics.TRAINING_TOPICS` until SIGINT or SIGTERM, then closes the
    bag and prints the message count per topic; a refused output directory exits 2."""
    argv = sys.argv[1:] if args is None else args
    ours = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    parser = argparse.ArgumentParser(prog="bag_recorder")
    parser.add_argument("--output", type=Path, required=True, help="new bag directory")
    output = parser.parse_args(ours).output
    try:
        writer = open_writer(output)
    except FuzzyQError as error:
        print(f"bag_recorder: error: {error}", file=sys.stderr)
        sys.exit(2)
    rclpy.init(args=[sys.argv[0], *argv[len(ours):]])
    node = None
    try:
        node = BagRecorder(writer, list(TRAINING_TOPICS), record_all=False, known=TRAINING_TOPICS, report=True)
        spin_in_batches(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        close_and_report(node, writer, output)


if __name__ == "__main__":
    main()

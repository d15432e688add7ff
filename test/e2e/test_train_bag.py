"""`fuzzy_q train --bag` over real DDS: a short training records its topics into DIR/bag (rosbag2, MCAP) from the first
step; rosbags' reader reads back exactly the messages each topic's subscribers received (the learner's step topics,
the sim's commands and its pose samples as it counted them, the monitor's reports, the episode and arena counts), the
bag's /cmd_vel answers its /scan stamp for stamp, summary.json lists the bag, and `rerun mcap convert` turns it into
a recording that `rerun rrd verify` accepts. An existing bag directory is refused before the run."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
pytest.importorskip("rosbags", reason="rosbags is not installed: install the `bag` extra")
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from msg_tools import conversions as cv

pytestmark = pytest.mark.slow
RERUN = str(Path(sys.executable).with_name("rerun"))
EPISODES = 6
RUN_TIMEOUT_S = 240
FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]


@pytest.mark.timeout(RUN_TIMEOUT_S + 120)
def test_a_training_bag_reads_back_with_the_published_counts(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    done = fuzzy_q("train", "--out", tmp_path, "--episodes", str(EPISODES), "--seed", "3", "--eval-episodes", "0",
                   "--bag", "--json", timeout=RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    sim, learner = summary["counters"]["sim_node"], summary["counters"]["learner_node"]
    monitor = summary["counters"]["monitor_node"]
    expected = {
        **{topic: learner[f"received {topic}"] for topic in (cv.SCAN_TOPIC, cv.GOAL_TOPIC, cv.STEP_TOPIC)},
        cv.CMD_VEL_TOPIC: sim["commands"], cv.ARENA_TOPIC: sim["episodes"], cv.EPISODE_TOPIC: learner["episodes"],
        cv.POSE_TOPIC: sim["samples"], cv.SCAN_SAMPLED_TOPIC: sim["samples"],
        **{topic: monitor[f"accepted {topic}"] for topic in (cv.SINGULAR_VALUES_TOPIC, cv.REDUCTION_TOPIC)},
    }
    assert sim["episodes"] == learner["episodes"] == EPISODES and sim["steps"] > 0
    bag = tmp_path / "bag"
    typestore = get_typestore(Stores.ROS2_JAZZY)
    read: Counter[str] = Counter()
    scans, commands = [], []
    with Reader(bag) as reader:
        listed = {c.topic: c.msgcount for c in reader.connections}
        for connection, _, data in reader.messages():
            read[connection.topic] += 1
            if connection.topic in (cv.SCAN_TOPIC, cv.CMD_VEL_TOPIC):
                msg = typestore.deserialize_cdr(data, connection.msgtype)
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                (scans if connection.topic == cv.SCAN_TOPIC else commands).append(stamp)
    assert {topic: read[topic] for topic in expected} == expected, "every published message, once"
    assert {topic: listed.get(topic) for topic in expected} == expected, "the bag's metadata counts them"
    assert set(commands) <= set(scans) and len(set(commands)) == sim["steps"] + EPISODES - 1, \
        "each command answers a recorded observation"
    assert summary["files"]["bag"] == "bag"
    assert {t["name"]: t["count"] for t in summary["bag"]["topics"]}.items() >= expected.items()
    assert summary["bag"]["storage"] == "mcap" and summary["transitions_match"] is True
    (mcap,) = bag.glob("*.mcap")
    converted = tmp_path / "bag.rrd"
    convert = subprocess.run([RERUN, "mcap", "convert", str(mcap), "-o", str(converted)], capture_output=True,
                             text=True, timeout=120)
    assert convert.returncode == 0, convert.stderr[-3000:]
    verify = subprocess.run([RERUN, "rrd", "verify", str(converted)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr[-3000:]


def test_an_existing_bag_directory_is_refused(tmp_path: Path, fuzzy_q: FuzzyQ) -> None:
    (tmp_path / "bag").mkdir()
    done = fuzzy_q("train", "--out", tmp_path, "--episodes", "1", "--bag", timeout=RUN_TIMEOUT_S)
    assert done.returncode == 2 and "--bag" in done.stderr and "exists already" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "summary.json").exists()

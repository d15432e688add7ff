"""Reliability: `fuzzy_q train` under kill -9 of each node, the sockets of a running graph, and a long soak.

* Kill trials: a short `fuzzy_q train --restarts 2` (a checkpoint every 0.5 s) in which one node, in turn the
  monitor, the sim and the learner, is sent SIGKILL once training is under way. A trial recovers when the run exits
  0 with status ``complete``, ``transitions_match`` true and every recording verifying (``rerun rrd verify``).
  ``kill_recoveries`` / ``kill_trials``.
* ``non_loopback_listeners``: sockets of the first trial's processes (CLI, nodes, viewer) bound to an address other
  than loopback, read from the socket table before the kill.
* Fuzz (:mod:`fuzzy_q_ros.benchmarks._fuzz`): every subscribed topic of the three nodes fed ``FUZZ_MESSAGES``
  random and absurd messages (a tenth with ``--quick``); ``fuzz_messages`` (per topic), ``fuzz_crashes``,
  ``fuzz_uncounted``.
* Soak (full form only): one uninterrupted run of ``SOAK_STEPS`` steps; ``soak_steps`` (the learner's transitions),
  ``soak_lost_or_doubled`` (the difference of the sim's steps and the learner's transitions plus the learner's
  duplicate and unpaired messages) and ``soak_rss_growth_mb_<node>`` (resident memory at the end minus at a tenth
  of the run).
* Hostile input (:mod:`fuzzy_q_ros.benchmarks._hostile`, the tables the tests read too), each run as a user would,
  with a timeout, a few at a time (a subset with ``--quick``): every node started with each bad parameter value of
  its table, ``param_tracebacks`` (a traceback in its output), ``param_hangs`` (no exit within ``HOSTILE_TIMEOUT_S``)
  and ``param_accepted_bad`` (any other end than exit 2 naming the parameter); ``sweep_hangs``, the hostile sweep
  specifications and a binary spec that did not end within the timeout; ``checkpoint_accepted_bad``, the forged
  checkpoints (``q`` of no real dtype, labels the arrays deny) that ``fuzzy_q eval`` did not refuse with exit 2;
  ``foreign_counted``, the counters of a training's summary that hold a value another graph forged under the
  graph's node names on ``/diagnostics`` during the whole run.
"""

from __future__ import annotations

import ipaddress
import json
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import psutil

from fuzzy_q_ros.benchmarks._fuzz import fuzz_metrics
from fuzzy_q_ros.benchmarks._hostile import (
    BAD_LABELS,
    BAD_PARAMETERS,
    BINARY_SPEC,
    HOSTILE_SWEEP_SPECS,
    NOT_REAL_DTYPES,
    ForgedStatuses,
    labelled_checkpoint,
    robot_design,
    with_q_as,
)
from fuzzy_q_ros.orchestration.launcher import NODE_MODULES
from fuzzy_q_ros.orchestration.recording_repair import rerun_command

NAME = "reliability"
TARGETS = {
    "kill_recoveries": "== kill_trials",
    "non_loopback_listeners": "== 0",
    "soak_steps": ">= 1000000",
    "soak_lost_or_doubled": "== 0",
    "fuzz_messages": ">= 10000",
    "fuzz_crashes": "== 0",
    "fuzz_uncounted": "== 0",
    "param_tracebacks": "<= 0",
    "param_hangs": "<= 0",
    "param_accepted_bad": "<= 0",
    "foreign_counted": "<= 0",
    "sweep_hangs": "<= 0",
    "checkpoint_accepted_bad": "<= 0",
}
VICTIMS = ("monitor_node", "sim_node", "learner_node")
TRIAL_STEPS = 4000
SOAK_STEPS = 1_000_000
FUZZ_MESSAGES = 10_000
START_TIMEOUT_S = 120.0
RUN_TIMEOUT_S = 3600.0
HOSTILE_TIMEOUT_S = 60.0
"""Seconds a hostile input may take to be refused (a node's or the CLI's start-up) before it counts as a hang."""
HOSTILE_WORKERS = 4
"""Hostile inputs tried at once."""
FOREIGN_STEPS = 3000
"""The budget of the training another graph forges statuses for (a third with ``--quick``)."""


def train_command(out: Path, steps: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "fuzzy_q_ros.cli", "train", "--out", str(out), "--steps", str(steps),
            "--eval-episodes", "0", "--json", *extra]


def wait_for_training(out: Path, train: subprocess.Popen) -> None:
    """Until the run's first checkpoint exists (training is under way)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while not (out / "checkpoint.npz").is_file():
        if train.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"training in {out} did not start")
        time.sleep(0.05)


def node_processes(train: subprocess.Popen) -> dict[str, psutil.Process]:
    """Node name -> its process, among the children of the run."""
    found = {}
    for child in psutil.Process(train.pid).children():
        for name, module in NODE_MODULES.items():
            if module in child.cmdline():
                found[name] = child
    return found


def non_loopback_listeners(root: psutil.Process) -> list[str]:
    """``process: address`` of every inet socket of ``root`` and its descendants bound beyond loopback."""
    outside = []
    for process in [root, *root.children(recursive=True)]:
        try:
            for connection in process.net_connections(kind="inet"):
                if connection.laddr and not ipaddress.ip_address(connection.laddr.ip).is_loopback:
                    outside.append(f"{' '.join(process.cmdline()[1:4])}: {connection.laddr.ip}:{connection.laddr.port}")
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            continue
    return outside


def verifies(path: Path) -> bool:
    done = subprocess.run(rerun_command("rrd", "verify", str(path)), capture_output=True, timeout=300, check=False)
    return done.returncode == 0


def kill_trial(victim: str, out: Path, sockets: list[str] | None) -> dict[str, Any]:
    """One run with ``victim`` killed once training is under way; appends the run's outside sockets to
    ``sockets`` when given."""
    train = subprocess.Popen(train_command(out, TRIAL_STEPS, "--restarts", "2", "--checkpoint-seconds", "0.5"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_training(out, train)
        if sockets is not None:
            sockets.extend(non_loopback_listeners(psutil.Process(train.pid)))
        node_processes(train)[victim].send_signal(signal.SIGKILL)
        stdout, _ = train.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        if train.poll() is None:
            train.kill()
            train.communicate()
    summary = json.loads(stdout) if stdout.strip() else {}
    recordings = summary.get("files", {}).get("recordings", [])
    recovered = (train.returncode == 0 and summary.get("status") == "complete"
                 and summary.get("transitions_match") is True and bool(recordings)
                 and all(verifies(out / name) for name in recordings))
    return {"victim": victim, "exit_code": train.returncode, "status": summary.get("status"),
            "transitions_match": summary.get("transitions_match"), "recordings": recordings,
            "restarts": summary.get("restarts", []), "recovered": recovered}


def soak(out: Path, steps: int) -> dict[str, float]:
    """One long uninterrupted run: steps, lost or doubled steps, resident memory growth per node."""
    train = subprocess.Popen(train_command(out, steps, "--max-minutes", "0"), stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL, text=True)
    early: dict[str, float] = {}
    late: dict[str, float] = {}
    began = time.monotonic()
    try:
        wait_for_training(out, train)
        processes = node_processes(train)
        while train.poll() is None:
            rss = {}
            for name, process in processes.items():
                try:
                    rss[name] = process.memory_info().rss / 2**20
                except psutil.NoSuchProcess:
                    continue
            if not early and time.monotonic() - began > 0.1 * steps / 1000.0:
                early = rss
            if rss:
                late = rss
            time.sleep(1.0)
        stdout, _ = train.communicate()
    finally:
        if train.poll() is None:
            train.kill()
            train.communicate()
    summary = json.loads(stdout)
    sim, learner = summary["counters"]["sim_node"], summary["counters"]["learner_node"]
    metrics = {
        "soak_steps": learner["transitions"],
        "soak_lost_or_doubled": abs(sim["steps"] - learner["transitions"]) + learner.get("duplicate", 0)
        + learner.get("unpaired", 0),
    }
    for name in sorted(late):
        metrics[f"soak_rss_growth_mb_{name}"] = round(late[name] - early.get(name, late[name]), 1)
    return metrics


@dataclass(frozen=True)
class Outcome:
    """How one hostile input ended: ``hung`` (killed at the timeout), ``traceback`` (one in its output),
    ``refused`` (exit 2 naming it), and what it printed last."""

    what: str
    hung: bool
    traceback: bool
    refused: bool
    tail: str

    def to_dict(self) -> dict[str, Any]:
        return {"input": self.what, "hung": self.hung, "traceback": self.traceback, "refused": self.refused,
                "tail": self.tail}


def attempt(what: str, argv: list[str], named: str, cwd: Path) -> Outcome:
    """Run ``argv`` in ``cwd`` with :data:`HOSTILE_TIMEOUT_S`; refused when it exits 2 with ``named`` in its
    output."""
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=HOSTILE_TIMEOUT_S, cwd=cwd,
                              check=False)
    except subprocess.TimeoutExpired as expired:
        output = (expired.stdout or b"").decode(errors="replace") + (expired.stderr or b"").decode(errors="replace")
        return Outcome(what, True, "Traceback" in output, False, output[-300:])
    output = done.stdout + done.stderr
    return Outcome(what, False, "Traceback" in output, done.returncode == 2 and named in output, output[-300:])


def attempt_all(attempts: list[tuple[str, list[str], str]], cwd: Path) -> list[Outcome]:
    """:func:`attempt` of each (what, argv, named), :data:`HOSTILE_WORKERS` at a time."""
    with ThreadPoolExecutor(HOSTILE_WORKERS) as pool:
        return list(pool.map(lambda args: attempt(*args, cwd), attempts))


def cli(*args: str | Path) -> list[str]:
    return [sys.executable, "-m", "fuzzy_q_ros.cli", *map(str, args)]


def parameter_metrics(quick: bool, tmp: Path) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """Every node started with each bad value of its table (``--quick``: the first two of each node)."""
    nodes = dict.fromkeys(bad.node for bad in BAD_PARAMETERS)
    table = [bad for node in nodes for bad in [b for b in BAD_PARAMETERS if b.node == node][:2 if quick else None]]
    outcomes = attempt_all([(f"{bad.node} -p {bad.override}", bad.command(), f"{bad.node}: error: {bad.named}")
                            for bad in table], tmp)
    return {"param_tracebacks": sum(o.traceback for o in outcomes), "param_hangs": sum(o.hung for o in outcomes),
            "param_accepted_bad": sum(not (o.refused or o.hung or o.traceback) for o in outcomes),
            "param_values": len(outcomes)}, [o.to_dict() for o in outcomes if not o.refused]


def sweep_metrics(quick: bool, tmp: Path) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """``fuzzy_q sweep`` on each hostile specification and on a binary file (``--quick``: the first two and the
    binary one)."""
    attempts = []
    for index, hostile in enumerate(HOSTILE_SWEEP_SPECS[:2] if quick else HOSTILE_SWEEP_SPECS):
        spec = tmp / f"spec_{index}.yaml"
        spec.write_text(json.dumps(hostile.spec))
        attempts.append((f"sweep spec {index}", cli("sweep", spec, "--out", tmp / f"sweep_{index}"), hostile.named))
    binary = tmp / "binary.yaml"
    binary.write_bytes(BINARY_SPEC)
    attempts.append(("sweep binary spec", cli("sweep", binary, "--out", tmp / "sweep_binary"), "is not a text file"))
    outcomes = attempt_all(attempts, tmp)
    return {"sweep_hangs": sum(o.hung for o in outcomes), "sweep_specs": len(outcomes)}, [
        o.to_dict() for o in outcomes if not o.refused]


def checkpoint_metrics(quick: bool, tmp: Path) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """``fuzzy_q eval`` of each forged checkpoint: ``q`` of each dtype that is no real number, each label its arrays
    deny (``--quick``: two of each)."""
    good = labelled_checkpoint(tmp / "good.npz", robot_design("omni"), {})
    attempts = []
    for dtype in NOT_REAL_DTYPES[:2] if quick else NOT_REAL_DTYPES:
        forged = with_q_as(good, dtype, tmp / f"q_{dtype.replace('<', '').replace('[', '_').rstrip(']')}.npz")
        attempts.append((f"q as {dtype}", cli("eval", "--checkpoint", forged, "--episodes", 1), "entry 'q.npy'"))
    for index, bad in enumerate(BAD_LABELS[:2] if quick else BAD_LABELS):
        forged = labelled_checkpoint(tmp / f"labels_{index}.npz", robot_design(bad.robot), bad.task)
        attempts.append((f"{bad.robot} arrays labelled {bad.task}",
                         cli("eval", "--checkpoint", forged, "--episodes", 1), str(forged)))
    outcomes = attempt_all(attempts, tmp)
    return {"checkpoint_accepted_bad": sum(not o.refused for o in outcomes), "checkpoints_forged": len(outcomes)}, [
        o.to_dict() for o in outcomes if not o.refused]


def monitor_domain(train: subprocess.Popen) -> int:
    """The ROS_DOMAIN_ID of the graph ``train`` started (its monitor's environment)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        for child in psutil.Process(train.pid).children():
            if NODE_MODULES["monitor_node"] in child.cmdline():
                return int(child.environ()["ROS_DOMAIN_ID"])
        if train.poll() is not None:
            break
        time.sleep(0.1)
    raise RuntimeError("the training's monitor did not start")


def foreign_metrics(quick: bool, tmp: Path) -> tuple[dict[str, float], dict[str, Any]]:
    """A training while another graph on its domain forges statuses under its node names (:class:`ForgedStatuses`):
    the summary's counters that hold a forged value."""
    steps = FOREIGN_STEPS // 3 if quick else FOREIGN_STEPS
    train = subprocess.Popen(train_command(tmp / "foreign", steps, "--seed", "3"), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        with ForgedStatuses(monitor_domain(train)) as forger:
            stdout, stderr = train.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        if train.poll() is None:
            train.kill()
            train.communicate()
    if train.returncode != 0 or not stdout.strip():
        raise RuntimeError(f"the training beside the forger failed: {stderr[-2000:]}")
    summary = json.loads(stdout.strip().splitlines()[-1])
    counted = ForgedStatuses.counted(summary["counters"])
    return {"foreign_counted": len(counted), "foreign_sent": forger.sent}, {
        "counted": counted, "ignored_messages": summary["ignored_messages"],
        "transitions_match": summary["transitions_match"]}


def hostile_metrics(quick: bool) -> tuple[dict[str, float], dict[str, Any]]:
    """The hostile-input metrics (module docstring) and what was not refused."""
    metrics: dict[str, float] = {}
    data: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="fuzzy_q_hostile_") as tmp:
        for name, measure in (("parameters", parameter_metrics), ("sweeps", sweep_metrics),
                              ("checkpoints", checkpoint_metrics), ("foreign", foreign_metrics)):
            part = Path(tmp) / name
            part.mkdir()
            found, data[name] = measure(quick, part)
            metrics.update(found)
    return metrics, data


def run(quick: bool) -> dict:
    rounds = 1 if quick else 3
    sockets: list[str] = []
    trials = []
    with tempfile.TemporaryDirectory(prefix="fuzzy_q_reliability_") as tmp:
        for round_ in range(rounds):
            for victim in VICTIMS:
                out = Path(tmp) / f"{victim}_{round_}"
                trials.append(kill_trial(victim, out, sockets if not trials else None))
        metrics: dict[str, float] = {
            "kill_trials": len(trials),
            "kill_recoveries": sum(trial["recovered"] for trial in trials),
            "non_loopback_listeners": len(sockets),
        }
        metrics.update(fuzz_metrics(FUZZ_MESSAGES // 10 if quick else FUZZ_MESSAGES))
        hostile, refusals = hostile_metrics(quick)
        metrics.update(hostile)
        if not quick:
            metrics.update(soak(Path(tmp) / "soak", SOAK_STEPS))
    return {"metrics": metrics, "data": {"trials": trials, "non_loopback": sockets, "hostile": refusals}}

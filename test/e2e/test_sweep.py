"""`fuzzy_q sweep` on a real Ray: a local Ray with 2 workers, a cluster started with `ray start --head`, a resumed
sweep that skips its finished trials, and a trial whose worker is killed, retried to the end."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the sweep tests need Ray (the sweep extra, part of the test extra)")

RAY = Path(sys.executable).with_name("ray")
SPEC = """
base: {steps: 200, eval_episodes: 2}
grid: {learner: [full, reduced], obstacles: [4, 6]}
seeds: [0, 1]
"""
FuzzyQ = Callable[..., subprocess.CompletedProcess[str]]
Sweep = Callable[..., dict]


@pytest.fixture
def sweep(fuzzy_q: FuzzyQ) -> Sweep:
    """``sweep(SPEC, OUT, EXTRA…)``: `fuzzy_q sweep SPEC --out OUT --json EXTRA` run to a successful end, giving the
    report it printed."""
    def run_sweep(spec: Path, out: Path, *extra: str) -> dict:
        done = fuzzy_q("sweep", spec, "--out", out, "--json", *extra, timeout=240)
        assert done.returncode == 0, done.stderr[-3000:]
        return json.loads(done.stdout)
    return run_sweep


def results(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]


@pytest.mark.timeout(300)
def test_local_sweep_runs_every_trial_once_and_resumes(tmp_path: Path, sweep: Sweep) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    report = sweep(spec, tmp_path / "out", "--workers", "2")
    assert report["trials"] == report["done"] == 8 and report["failed"] == 0 and report["address"] == "local"
    rows = results(tmp_path / "out")
    assert len(rows) == 8 == len({row["trial_id"] for row in rows}) and {row["status"] for row in rows} == {"done"}
    assert {(row["parameters"]["learner"], row["parameters"]["obstacles"], row["parameters"]["seed"])
            for row in rows} == {(learner, obstacles, seed) for learner in ("full", "reduced")
                                 for obstacles in (4, 6) for seed in (0, 1)}
    assert len({row["worker_pid"] for row in rows}) >= 2, "two workers shared the trials"
    table = (tmp_path / "out" / "trials.csv").read_text().splitlines()
    assert len(table) == 9 and table[0].startswith("trial_id,status,success_rate")
    assert all(Path(path).stat().st_size > 0 for path in report["plots"]) and len(report["plots"]) == 2
    again = sweep(spec, tmp_path / "out")
    assert again["skipped"] == 8 and again["done"] == 0, "finished trials are not rerun"
    assert results(tmp_path / "out") == rows


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture
def ray_cluster() -> Iterator[str]:
    """A one-node Ray cluster on loopback, started as a user would (`ray start --head`), stopped afterwards."""
    temp = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))
    port = _free_port()
    head = subprocess.Popen([str(RAY), "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
                             "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
                             f"--temp-dir={temp}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}, start_new_session=True)
    try:
        yield f"127.0.0.1:{port}"
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait(timeout=10)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.timeout(300)
def test_sweep_joins_a_ray_cluster(tmp_path: Path, ray_cluster: str, fuzzy_q: FuzzyQ) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    deadline = time.monotonic() + 60
    while True:
        done = fuzzy_q("sweep", spec, "--out", tmp_path / "out", "--json", "--address", ray_cluster, "--no-plots",
                       timeout=240)
        if done.returncode == 0 or time.monotonic() > deadline:
            break
        time.sleep(2)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout)
    assert report["address"] == ray_cluster and report["done"] == 8 and report["failed"] == 0
    assert all(row["status"] == "done" for row in results(tmp_path / "out"))


def _parent(pid: int) -> int:
    """The parent PID of ``pid`` (0 when it is gone)."""
    try:
        return int((Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return 0


def _trial_workers(ancestor: int) -> list[int]:
    """PIDs of the Ray workers below process ``ancestor`` running a trial (Ray titles a worker with its task)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                title = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
            except OSError:
                continue
            pid = int(entry.name)
            if title.startswith(b"ray::run_trial"):
                chain = pid
                while chain > 1 and chain != ancestor:
                    chain = _parent(chain)
                if chain == ancestor:
                    found.append(pid)
    return found


@pytest.mark.timeout(300)
def test_a_killed_workers_trial_is_retried_to_the_end(
        tmp_path: Path, fuzzy_q_background: Callable[..., subprocess.Popen[str]]) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text("base: {steps: 30000, eval_episodes: 5}\nseeds: [3]\n")
    sweeping = fuzzy_q_background("sweep", spec, "--out", tmp_path / "out", "--json", "--workers", "1", "--no-plots")
    try:
        deadline = time.monotonic() + 120
        while not (workers := _trial_workers(sweeping.pid)):
            assert time.monotonic() < deadline and sweeping.poll() is None, "no worker ran the trial"
            time.sleep(0.2)
        os.kill(workers[0], signal.SIGKILL)
        stdout, stderr = sweeping.communicate(timeout=240)
    finally:
        sweeping.kill()
    assert sweeping.returncode == 0, stderr[-3000:]
    report = json.loads(stdout)
    assert report["done"] == 1 and report["failed"] == 0
    (row,) = results(tmp_path / "out")
    assert row["status"] == "done" and row["worker_pid"] != workers[0], "the retry ran in another worker"
    assert row["learned_steps"] >= 30000

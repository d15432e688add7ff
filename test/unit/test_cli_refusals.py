"""Bad input to the CLI is refused up front with one line naming it and exit status 2: no traceback, no node or
Ray started, no hang."""

from __future__ import annotations

import json
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from fuzzy_q_ros.benchmarks._hostile import BINARY_SPEC, HOSTILE_SWEEP_SPECS, HostileSpec

Run = Callable[..., subprocess.CompletedProcess[str]]
REFUSAL_S = 20.0
"""Wall time within which a refusal comes (the CLI's start-up, no node, no Ray)."""


def refused(done: subprocess.CompletedProcess[str], named: str) -> None:
    """``done`` exited 2 with ``named`` on stderr and no traceback."""
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert named in done.stderr, done.stderr[-2000:]
    assert "Traceback" not in done.stderr + done.stdout


def test_train_refuses_a_bind_address_that_is_no_address_before_any_node_starts(fuzzy_q: Run,
                                                                               tmp_path: Path) -> None:
    began = time.monotonic()
    done = fuzzy_q("train", "--out", tmp_path / "run", "--steps", 10, "--live-viewer", "--bind", "not.an.address")
    refused(done, "--bind: bind address 'not.an.address' is neither an IPv4/IPv6 address nor a host name")
    assert time.monotonic() - began < REFUSAL_S
    assert not (tmp_path / "run").exists(), "nothing was started or written"


def test_sweep_refuses_a_binary_spec(fuzzy_q: Run, tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_bytes(BINARY_SPEC)
    refused(fuzzy_q("sweep", spec, "--out", tmp_path / "out"), "is not a text file")


@pytest.mark.parametrize("hostile", HOSTILE_SWEEP_SPECS, ids=lambda hostile: hostile.named[:40])
def test_sweep_refuses_a_spec_beyond_its_bounds_before_ray_starts(hostile: HostileSpec, fuzzy_q: Run,
                                                                 tmp_path: Path) -> None:
    path = tmp_path / "spec.yaml"
    path.write_text(json.dumps(hostile.spec))
    began = time.monotonic()
    refused(fuzzy_q("sweep", path, "--out", tmp_path / "out", timeout=REFUSAL_S * 3), hostile.named)
    assert time.monotonic() - began < REFUSAL_S
    assert not (tmp_path / "out").exists(), "no trial was started"

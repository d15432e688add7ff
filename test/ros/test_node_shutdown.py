"""A shutdown that lands inside a callback ends a node quietly: exit status 0 and no traceback, on both spin paths
of ``hot_path.run_node``, and 130 (as for Ctrl-C) from ``episode_runner``'s own loop (without that, a sim node
stopped mid-tick exits 1 with ``RCLError: publisher's context is invalid``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

RACER = Path(__file__).with_name("ros_shutdown_racer.py")


@pytest.mark.parametrize(("path", "status"), [("lean", 0), ("executor", 0), ("episode_runner", 130)])
def test_a_publish_after_the_context_shut_down_ends_the_node_quietly(path: str, status: int,
                                                                     ros_domain: dict[str, str]) -> None:
    done = subprocess.run([sys.executable, str(RACER), path], capture_output=True, text=True, timeout=60)
    assert done.returncode == status, done.stderr
    assert "Traceback" not in done.stderr and "RCLError" not in done.stderr

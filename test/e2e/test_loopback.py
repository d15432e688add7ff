"""Loopback only: while `fuzzy_q train --live-viewer` runs, no socket of any of its processes (the CLI, the three
nodes, the web viewer) is bound to an address other than loopback, read from the socket table (psutil); the live
viewer answers on 127.0.0.1. Nothing is sent to any other address."""

from __future__ import annotations

import ipaddress
import time
import urllib.request
from pathlib import Path

import psutil
import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

RUN_TIMEOUT_S = 180


def bound_addresses(root: psutil.Process) -> dict[str, set[str]]:
    """Process name/argv -> the local addresses its inet sockets are bound to."""
    found: dict[str, set[str]] = {}
    for process in [root, *root.children(recursive=True)]:
        try:
            label = " ".join(process.cmdline()[1:4])
            for connection in process.net_connections(kind="inet"):
                if connection.laddr:
                    found.setdefault(label, set()).add(connection.laddr.ip)
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            continue
    return found


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_no_socket_of_a_running_graph_listens_beyond_loopback(tmp_path: Path, background_training) -> None:
    with background_training(tmp_path, "--steps", "100000", "--live-viewer") as train:
        time.sleep(2.0)
        addresses = bound_addresses(psutil.Process(train.pid))
        assert len(addresses) >= 4, addresses
        outside = {label: sorted(ip for ip in ips if not ipaddress.ip_address(ip).is_loopback)
                   for label, ips in addresses.items()}
        assert not any(outside.values()), outside
        with urllib.request.urlopen("http://127.0.0.1:9090", timeout=10) as page:
            assert page.status == 200
    assert train.returncode == 130

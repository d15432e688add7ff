"""The unit tier imports no rclpy: a session that collected only unit tests and finds rclpy imported names the
offence (one of the modules collected needs the ros tier)."""

from __future__ import annotations

import sys

import pytest


def pytest_collection_finish(session: pytest.Session) -> None:
    if session.items and all(item.get_closest_marker("unit") for item in session.items) and "rclpy" in sys.modules:
        raise pytest.UsageError("rclpy was imported while collecting the unit tier: a test that needs rclpy belongs "
                                "in test/ros or test/e2e")

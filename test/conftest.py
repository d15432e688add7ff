"""Test isolation and tiers: every test session holds a private ROS 2 domain on loopback, a fresh rclpy context per
test, and every test carries the marker of its tier folder (``unit``, ``ros`` or ``e2e``), so ``-m`` selects a tier as
well as ``pytest test/<tier>`` does."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from fuzzy_q_ros.orchestration.ros_domain import reserve_domain

TIERS = ("unit", "ros", "e2e")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark each test with the tier of the folder under ``test/`` that holds it; a test outside the tiers is an
    error, so no test escapes ``make test-fast`` and the CI tiers by being misplaced."""
    here = Path(__file__).parent
    for item in items:
        tier = item.path.relative_to(here).parts[0]
        if tier not in TIERS:
            raise pytest.UsageError(f"{item.nodeid}: tests live in test/{{{','.join(TIERS)}}}/, not in {tier}")
        item.add_marker(tier)


@pytest.fixture(scope="session", autouse=True)
def ros_domain() -> Iterator[dict[str, str]]:
    """Reserve a ROS_DOMAIN_ID for this session and keep DDS discovery on localhost (children inherit it)."""
    lease = reserve_domain()
    saved = {key: os.environ.get(key) for key in lease.env()}
    os.environ.update(lease.env())
    yield lease.env()
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
    lease.release()


@pytest.fixture
def ros_context(ros_domain: dict[str, str]) -> Iterator[object]:
    """A fresh, initialised rclpy Context for one test, shut down in teardown."""
    rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
    context = rclpy.context.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)

"""Test isolation, tiers and the helpers of every tier: every test session holds a private ROS 2 domain on loopback,
a fresh rclpy context per test, and every test carries the marker of its tier folder (``unit``, ``ros`` or ``e2e``),
so ``-m`` selects a tier as well as ``pytest test/<tier>`` does. With ``FUZZY_Q_NO_SKIPS=1`` (CI) a skipped test
fails the session, so that a missing extra cannot hide a test. The fixtures below run the ``fuzzy_q`` CLI, compare
float32 fields and give a random checkpoint of the default design."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from fuzzy_q_ros.core.checkpoint import save_learner
from fuzzy_q_ros.core.fuzzy_q_learning import FQLConfig, FuzzyQLearner
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.orchestration.ros_domain import reserve_domain

TIERS = ("unit", "ros", "e2e")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "bench: needs the bench extra (SB3 and CPU torch); `make test` leaves it out, "
                                       "`make test-extras` runs it")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark each test with the tier of the folder under ``test/`` that holds it; a test outside the tiers is an
    error, so no test escapes ``make test-fast`` and the CI tiers by being misplaced."""
    here = Path(__file__).parent
    for item in items:
        tier = item.path.relative_to(here).parts[0]
        if tier not in TIERS:
            raise pytest.UsageError(f"{item.nodeid}: tests live in test/{{{','.join(TIERS)}}}/, not in {tier}")
        item.add_marker(tier)


NO_SKIPS = os.environ.get("FUZZY_Q_NO_SKIPS") == "1"
SKIPPED: list[pytest.TestReport | pytest.CollectReport] = []
"""The skips of this session (collected only with ``FUZZY_Q_NO_SKIPS=1``)."""


def _note_skip(report: pytest.TestReport | pytest.CollectReport) -> None:
    if NO_SKIPS and report.skipped and not hasattr(report, "wasxfail"):
        SKIPPED.append(report)


def pytest_collectreport(report: pytest.CollectReport) -> None:
    """A module skipped at import (``importorskip`` of a missing extra) is a skip too."""
    _note_skip(report)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    _note_skip(report)


def pytest_sessionfinish(session: pytest.Session) -> None:
    """Under ``FUZZY_Q_NO_SKIPS=1`` a session with a skipped test fails: CI must run every test there is."""
    if SKIPPED and session.exitstatus == pytest.ExitCode.OK:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    for report in SKIPPED:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        terminalreporter.write_line(f"FUZZY_Q_NO_SKIPS=1 and {report.nodeid} was skipped: {reason}", red=True)


def run_fuzzy_q(*args: str | Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``fuzzy_q ARGS`` run to its end in a child of this interpreter, its output captured as text."""
    return subprocess.run([sys.executable, "-m", "fuzzy_q_ros.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def start_fuzzy_q(*args: str | Path, stdout: int = subprocess.PIPE) -> subprocess.Popen[str]:
    """``fuzzy_q ARGS`` started in the background (stderr piped, stdout piped unless told), for a test that acts on
    the running command (signals, kills, a graph to look at)."""
    return subprocess.Popen([sys.executable, "-m", "fuzzy_q_ros.cli", *map(str, args)], stdout=stdout,
                            stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="session")
def fuzzy_q() -> Callable[..., subprocess.CompletedProcess[str]]:
    """:func:`run_fuzzy_q`: the CLI as a user runs it, in its own process."""
    return run_fuzzy_q


@pytest.fixture(scope="session")
def fuzzy_q_background() -> Callable[..., subprocess.Popen[str]]:
    """:func:`start_fuzzy_q`."""
    return start_fuzzy_q


def same_floats(a: object, b: object) -> bool:
    """Whether ``a`` and ``b`` hold the same float32 values (NaN equal to NaN), as a LaserScan's fields do."""
    return np.array_equal(np.asarray(a, dtype=np.float32), np.asarray(b, dtype=np.float32), equal_nan=True)


@pytest.fixture(scope="session", name="same_floats")
def same_floats_fixture() -> Callable[[object, object], bool]:
    """:func:`same_floats`."""
    return same_floats


@pytest.fixture(scope="session")
def random_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A full rule base of the default design with random consequents (its greedy heading varies from state to
    state, its episodes are short), saved at global step 1234 of episode 56."""
    learner = FuzzyQLearner(StateDesign().rule_base(), FQLConfig(seed=3))
    learner.value_function.q[...] = np.random.default_rng(3).normal(size=learner.value_function.q.shape)
    learner.global_step, learner.episode = 1234, 56
    return save_learner(tmp_path_factory.mktemp("random") / "random.npz", learner)


TEST_DISCOVERY_WAIT_S = "0.5"
"""How long the suite's trainings look for foreign nodes before they start (FUZZY_Q_DISCOVERY_WAIT_S): every domain
a test uses is locked by this session, so none can be on it; test_foreign_graph puts the real wait back."""


@pytest.fixture(scope="session", autouse=True)
def short_discovery_wait() -> Iterator[None]:
    """The suite's trainings start after :data:`TEST_DISCOVERY_WAIT_S` (children inherit the variable)."""
    from fuzzy_q_ros.orchestration.private_node import DISCOVERY_WAIT_VARIABLE

    saved = os.environ.get(DISCOVERY_WAIT_VARIABLE)
    os.environ[DISCOVERY_WAIT_VARIABLE] = TEST_DISCOVERY_WAIT_S
    yield
    if saved is None:
        os.environ.pop(DISCOVERY_WAIT_VARIABLE, None)
    else:
        os.environ[DISCOVERY_WAIT_VARIABLE] = saved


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

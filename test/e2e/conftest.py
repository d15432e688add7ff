"""Fixtures of the e2e tier: `fuzzy_q train` running in the background while a test looks at the live graph."""

from __future__ import annotations

import contextlib
import functools
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

START_TIMEOUT_S = 90
"""Seconds the graph may take to write its first checkpoint (it is then running)."""
STOP_TIMEOUT_S = 240
"""Seconds the run may take to stop after SIGINT."""


@contextlib.contextmanager
def training_in_background(start: Callable[..., subprocess.Popen[str]], out: Path,
                           *options: str) -> Iterator[subprocess.Popen[str]]:
    """`fuzzy_q train --out OUT --eval-episodes 0 --checkpoint-seconds 0.5 OPTIONS…` started by ``start`` (the
    ``fuzzy_q_background`` fixture), stdout discarded, yielded once its first checkpoint exists; interrupted with
    SIGINT (as Ctrl-C) when the block ends."""
    train = start("train", "--out", out, "--eval-episodes", "0", "--checkpoint-seconds", "0.5", *options,
                  stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not (out / "checkpoint.npz").is_file():
            assert train.poll() is None, train.communicate()[1][-3000:]
            assert time.monotonic() < deadline, "training did not start"
            time.sleep(0.1)
        yield train
    finally:
        train.send_signal(signal.SIGINT)
        train.communicate(timeout=STOP_TIMEOUT_S)


@pytest.fixture
def background_training(fuzzy_q_background: Callable[..., subprocess.Popen[str]]
                        ) -> Callable[..., contextlib.AbstractContextManager[subprocess.Popen[str]]]:
    """:func:`training_in_background` with the ``fuzzy_q_background`` fixture: ``background_training(OUT,
    OPTIONS…)``."""
    return functools.partial(training_in_background, fuzzy_q_background)

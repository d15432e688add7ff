"""A private ROS 2 domain per run: loopback discovery and a ``ROS_DOMAIN_ID`` no other run on this host holds.

A domain is held by an exclusive ``flock`` on ``$TMPDIR/fuzzy_q_ros_domain_<id>.lock`` for as long as the lease lives,
so two test sessions, launchers or CI jobs on one machine never discover each other. The free ids are tried in a
random order, so that another user of the host cannot tell in advance which domain a run will be on.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from dataclasses import dataclass
from pathlib import Path

from fuzzy_q_ros.errors import FuzzyQError

FIRST_DOMAIN = 1
LAST_DOMAIN = 101


@dataclass
class DomainLease:
    """A held domain id; ``env()`` gives the variables a process on it needs."""

    domain_id: int
    _fd: int

    def env(self) -> dict[str, str]:
        """Environment variables that put a ROS 2 process on this private, loopback-only domain."""
        return {"ROS_DOMAIN_ID": str(self.domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}

    def release(self) -> None:
        """Give the domain back (closing the lock file drops the lock)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def reserve_domain(first: int = FIRST_DOMAIN, last: int = LAST_DOMAIN, domain: int | None = None) -> DomainLease:
    """Lock a free domain id of ``[first, last]``, trying them in a random order, or exactly ``domain`` (any id of
    ``[0, LAST_DOMAIN]``); raise :class:`FuzzyQError` when all are taken, or when ``domain`` is held or out of range."""
    if domain is not None:
        if not 0 <= domain <= LAST_DOMAIN:
            raise FuzzyQError(f"ROS_DOMAIN_ID {domain} is outside 0..{LAST_DOMAIN}, the ids whose DDS ports every "
                              "platform maps")
        lease = _lock(domain)
        if lease is None:
            raise FuzzyQError(f"ROS_DOMAIN_ID {domain} is held by another fuzzy_q_ros run on this host (its lock "
                              f"{lock_path(domain)}); pick another or leave the choice to fuzzy_q")
        return lease
    candidates = list(range(first, last + 1))
    random.SystemRandom().shuffle(candidates)
    for domain_id in candidates:
        lease = _lock(domain_id)
        if lease is not None:
            return lease
    raise FuzzyQError(f"every ROS_DOMAIN_ID from {first} to {last} is held by another fuzzy_q_ros run on this host")


def lock_path(domain_id: int) -> Path:
    """The lock file whose ``flock`` holds ``domain_id`` for one run of this host."""
    return Path(tempfile.gettempdir()) / f"fuzzy_q_ros_domain_{domain_id}.lock"


def _lock(domain_id: int) -> DomainLease | None:
    """The lease of ``domain_id`` if no other process holds its lock, else None."""
    fd = os.open(lock_path(domain_id), os.O_CREAT | os.O_RDWR, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return DomainLease(domain_id, fd)

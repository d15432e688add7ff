"""An rclpy node of this process on a private ROS 2 domain, for launchers and benchmarks that drive a node graph.

The domain lock (:mod:`fuzzy_q_ros.orchestration.ros_domain`) keeps other fuzzy_q runs off a domain, but not a
ROS 2 process that takes no lock. :func:`owned_private_node` therefore looks at the domain before it is used: a
node it did not create there makes it leave that domain for another free one (or refuse, when the domain was
asked for), so that a graph starts only on a domain nobody else is on.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.orchestration.launcher import NODE_UMASK, middleware_env
from fuzzy_q_ros.orchestration.ros_domain import DomainLease, reserve_domain

DISCOVERY_WAIT_S = 3.5
"""How long a fresh participant waits for the nodes already on its domain. A plain rclpy node on loopback (default
Fast DDS settings) was listed 0.7-3.2 s after the graph's participant joined, on a loaded 2-vCPU machine: its
endpoints are discovered on its own schedule, not the graph profile's 0.5 s announcements."""
DISCOVERY_WAIT_VARIABLE = "FUZZY_Q_DISCOVERY_WAIT_S"
"""The environment variable that replaces :data:`DISCOVERY_WAIT_S` (seconds, in [0, 60]): shorter starts where no
graph this process did not start can be on the domains (the test suite sets it; its foreign-graph tests do not)."""
MAX_DOMAIN_MOVES = 5
"""Occupied domains :func:`owned_private_node` leaves before it gives up (each costs :data:`DISCOVERY_WAIT_S`)."""
MAX_LISTED = 8
"""Foreign nodes named in a report (a hostile graph may run thousands); the others are counted."""


@dataclass(frozen=True)
class DomainMove:
    """A domain left before the graph started because nodes this process did not start were on it."""

    domain_id: int
    foreign: tuple[str, ...]
    """The fully qualified names of those nodes (``/namespace/name``), sorted."""

    def listed(self) -> str:
        """The first :data:`MAX_LISTED` names, and how many more there are."""
        more = len(self.foreign) - MAX_LISTED
        return ", ".join(self.foreign[:MAX_LISTED]) + (f" and {more} more" if more > 0 else "")

    def to_dict(self) -> dict[str, object]:
        return {"domain_id": self.domain_id, "foreign_nodes": len(self.foreign),
                "named": list(self.foreign[:MAX_LISTED])}


@contextlib.contextmanager
def private_node(name: str,
                 domain: int | None = None) -> Iterator[tuple[DomainLease, Node, SingleThreadedExecutor]]:
    """Reserve a private domain (``domain``, else a free one:
    :func:`~fuzzy_q_ros.orchestration.ros_domain.reserve_domain`), open a fresh rclpy context on it and yield
    (lease, node, executor).

    Child processes join the same domain with ``lease.env()``. The graph's Fast DDS profile
    (:func:`fuzzy_q_ros.orchestration.launcher.middleware_env`) is put in ``os.environ`` first, so that a process
    whose first DDS participant this is (``fuzzy_q train``, ``fuzzy_q bench``) runs on the same middleware settings
    as the children it drives; the participant is created under
    :data:`~fuzzy_q_ros.orchestration.launcher.NODE_UMASK`, so its shared-memory segments are readable by this user
    only. rclpy installs no signal handlers: SIGINT and SIGTERM stay with the calling program (``fuzzy_q train``
    writes its summary and exits 130 or 143). On exit the executor, the node and the context are
    shut down and the domain is released, whatever happened inside the block.
    """
    os.environ.update(middleware_env())
    lease = reserve_domain(domain=domain)
    try:
        with _node_on(lease, name) as (node, executor):
            yield lease, node, executor
    finally:
        lease.release()


@contextlib.contextmanager
def owned_private_node(name: str, domain: int | None = None,
                       on_move: Callable[[DomainMove], None] | None = None,
                       ) -> Iterator[tuple[DomainLease, Node, SingleThreadedExecutor]]:
    """:func:`private_node` on a domain no other node is on when the block begins.

    After reserving a domain, the node waits up to :func:`discovery_wait` seconds for the nodes already there
    (:func:`foreign_nodes`). Any it finds was started by a process that holds no domain lock: with ``domain`` given
    that is refused (:class:`FuzzyQError` naming them), else the domain is left, ``on_move`` told, and another free
    one tried, at most :data:`MAX_DOMAIN_MOVES` times. An occupied domain stays locked by this process until a free
    one is found, so the random choice cannot fall on it again. Nodes that join once the block has begun (a
    ``fuzzy_q topic echo`` on a running graph) are not looked for.
    """
    os.environ.update(middleware_env())
    occupied: list[DomainLease] = []
    try:
        while True:
            lease = reserve_domain(domain=domain)
            occupied.append(lease)
            with _node_on(lease, name) as (node, executor):
                foreign = foreign_nodes(node, discovery_wait())
                if not foreign:
                    for held in occupied[:-1]:
                        held.release()
                    del occupied[:-1]
                    yield lease, node, executor
                    return
            move = DomainMove(lease.domain_id, foreign)
            if domain is not None:
                raise FuzzyQError(f"ROS_DOMAIN_ID {domain} has nodes this run did not start ({move.listed()}): another "
                                  "ROS 2 graph is on it; stop it, pick another --domain or leave the choice to "
                                  "fuzzy_q")
            if len(occupied) > MAX_DOMAIN_MOVES:
                raise FuzzyQError(f"every ROS_DOMAIN_ID tried ({', '.join(str(held.domain_id) for held in occupied)})"
                                  " has nodes this run did not start; stop the other ROS 2 graphs of this host")
            if on_move is not None:
                on_move(move)
    finally:
        for held in occupied:
            held.release()


def discovery_wait(environ: Mapping[str, str] = os.environ) -> float:
    """:data:`DISCOVERY_WAIT_S`, or the value of :data:`DISCOVERY_WAIT_VARIABLE` in ``environ``; FuzzyQError
    naming the variable when it is not a number in [0, 60]."""
    text = environ.get(DISCOVERY_WAIT_VARIABLE)
    if text is None:
        return DISCOVERY_WAIT_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= 60.0:
        raise FuzzyQError(f"{DISCOVERY_WAIT_VARIABLE} must be a number of seconds in [0, 60], got {text!r}")
    return value


def foreign_nodes(node: Node, wait_s: float) -> tuple[str, ...]:
    """The nodes on ``node``'s domain other than ``node`` itself, as soon as one is seen or after ``wait_s``
    (discovery needs that long to report the participants that were there first)."""
    own = (node.get_name(), node.get_namespace())
    deadline = time.monotonic() + wait_s
    while True:
        seen = list(node.get_node_names_and_namespaces())
        if own in seen:
            seen.remove(own)
        if seen or time.monotonic() >= deadline:
            return tuple(sorted(f"{namespace.rstrip('/')}/{name}" for name, namespace in seen))
        time.sleep(0.05)


@contextlib.contextmanager
def _node_on(lease: DomainLease, name: str) -> Iterator[tuple[Node, SingleThreadedExecutor]]:
    """A fresh rclpy context on ``lease``'s domain with one node ``name`` and its executor, shut down on exit."""
    context = rclpy.context.Context()
    try:
        umask = os.umask(NODE_UMASK)
        try:
            rclpy.init(context=context, domain_id=lease.domain_id, signal_handler_options=SignalHandlerOptions.NO)
            node = rclpy.create_node(name, context=context)
        finally:
            os.umask(umask)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            yield node, executor
        finally:
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)

"""An rclpy node of this process on a private ROS 2 domain, for launchers and benchmarks that drive a node graph."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from fuzzy_q_ros.orchestration.launcher import NODE_UMASK, middleware_env
from fuzzy_q_ros.orchestration.ros_domain import DomainLease, reserve_domain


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
            yield lease, node, executor
        finally:
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        lease.release()

"""An rclpy node of this process on a private ROS 2 domain, for launchers and benchmarks that drive a node graph."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from fuzzy_q_ros.ros_domain import DomainLease, reserve_domain


@contextlib.contextmanager
def private_node(name: str) -> Iterator[tuple[DomainLease, Node, SingleThreadedExecutor]]:
    """Reserve a private domain, open a fresh rclpy context on it and yield (lease, node, executor).

    Child processes join the same domain with ``lease.env()``. On exit the executor, the node and the context are
    shut down and the domain is released, whatever happened inside the block.
    """
    lease = reserve_domain()
    context = rclpy.context.Context()
    try:
        rclpy.init(context=context, domain_id=lease.domain_id)
        node = rclpy.create_node(name, context=context)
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

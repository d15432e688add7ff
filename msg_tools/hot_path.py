"""A lean spin loop for a lockstep node: its hot subscriptions on a persistent wait set, the rest through rclpy.

rclpy's :class:`~rclpy.executors.SingleThreadedExecutor` rebuilds a wait set of every entity of the node (each
subscription, timer, parameter service and QoS event handler) for every callback it runs, wraps each callback in a
task and wakes itself once more per callback through its guard condition: most of the CPU of a node that handles
three small messages per step. :func:`spin` instead waits on the hot subscriptions alone, on one wait set made once,
and takes and dispatches every ready message of all of them in one wake-up. Everything else (timers, the parameter
services that keep ``ros2 param`` working, any other subscription) is serviced by a ``SingleThreadedExecutor`` with
``spin_once(timeout_sec=0)`` at least every ``housekeeping_period`` seconds, so a timer fires at most that much late.

A node marks its hot subscriptions by creating them in a :class:`HotCallbackGroup`. Under any ordinary executor the
group behaves like a reentrant one and the node works as usual (in-process tests spin nodes that way); :func:`spin`
claims the group, which hides those subscriptions from its housekeeping executor.
"""

from __future__ import annotations

import time

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerGuardCondition

HOUSEKEEPING_PERIOD_S = 0.005


class HotCallbackGroup(ReentrantCallbackGroup):
    """The callback group of a node's hot subscriptions: reentrant, or invisible to executors once claimed."""

    def __init__(self) -> None:
        super().__init__()
        self.claimed = False

    def can_execute(self, entity: object) -> bool:
        return not self.claimed and super().can_execute(entity)

    def beginning_execution(self, entity: object) -> bool:
        return not self.claimed and super().beginning_execution(entity)


def hot_subscriptions(node: Node, group: HotCallbackGroup) -> list:
    """The subscriptions of ``node`` created in ``group``."""
    return [sub for sub in node.subscriptions if sub.callback_group is group]


def spin(node: Node, group: HotCallbackGroup, housekeeping_period: float = HOUSEKEEPING_PERIOD_S) -> None:
    """Spin ``node`` until its context shuts down (then raise :class:`ExternalShutdownException`); the
    subscriptions of ``group`` on the lean path, everything else by a housekeeping executor (module docstring)."""
    context = node.context
    subscriptions = hot_subscriptions(node, group)
    group.claimed = True
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sigint = SignalHandlerGuardCondition(context=context)
    wait_set = _rclpy.WaitSet(len(subscriptions), 1, 0, 0, 0, 0, context.handle)
    entries = [(sub.handle, sub.handle.pointer, sub.msg_type, sub.raw, sub.callback) for sub in subscriptions]
    period_ns = round(housekeeping_period * 1e9)
    clock_ns = time.monotonic_ns
    try:
        next_housekeeping = clock_ns()
        while True:
            now = clock_ns()
            if now >= next_housekeeping:
                executor.spin_once(timeout_sec=0)
                next_housekeeping = clock_ns() + period_ns
            if not context.ok():
                raise ExternalShutdownException()
            wait_set.clear_entities()
            for handle, *_ in entries:
                wait_set.add_subscription(handle)
            wait_set.add_guard_condition(sigint.handle)
            wait_set.wait(max(0, next_housekeeping - clock_ns()))
            ready = wait_set.get_ready_entities("subscription")
            if not ready:
                continue
            for handle, pointer, msg_type, raw, callback in entries:
                if pointer in ready:
                    taken = handle.take_message(msg_type, raw)
                    while taken is not None:
                        callback(taken[0])
                        taken = handle.take_message(msg_type, raw)
    finally:
        group.claimed = False
        sigint.destroy()
        executor.shutdown()
        wait_set.destroy_when_not_in_use()

"""A lean spin loop for a lockstep node: its hot subscriptions on a persistent wait set, the rest through rclpy.

rclpy's :class:`~rclpy.executors.SingleThreadedExecutor` rebuilds a wait set of every entity of the node (each
subscription, timer, parameter service and QoS event handler) for every callback it runs, wraps each callback in a
task and wakes itself once more per callback through its guard condition: most of the CPU of a node that handles
three small messages per step. :func:`spin` instead waits on one wait set made once and refilled with handles, and
takes and dispatches one message of every ready hot subscription per wake-up: a subscription with more messages
queued is ready again at once (rmw wait sets report unread data), so the loop never pays for the empty take that
draining a queue ends with (one per ready subscription: half of the takes and a fifth of the loop's CPU in lockstep,
where each topic carries one message per step). The same wait set also holds the node's other subscriptions and its
timers that are not cancelled; only when one of them is ready (a timer due, a rare message), and otherwise every
``housekeeping_period`` seconds (services such as ``ros2 param`` requests, clients, QoS event handlers, guard
conditions, cancelled timers), a ``SingleThreadedExecutor`` runs every ready callback of the node. Services and
clients are left to that run because a node's six parameter services were six of the thirteen entities the loop
added to its wait set at every wake-up; a request is answered within a second. Such a run is expensive (the
executor collects every entity of the node twice), so the period is a second, long against a lockstep step; a QoS
event is then handled within a second.

A node marks its hot subscriptions by creating them in a :class:`HotCallbackGroup`. Under any ordinary executor the
group behaves like a reentrant one and the node works as usual (in-process tests spin nodes that way); :func:`spin`
claims the group, which hides those subscriptions from its housekeeping executor.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor, TimeoutException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerGuardCondition

from fuzzy_q_ros.errors import FuzzyQError

HOUSEKEEPING_PERIOD_S = 1.0
SIGNAL_THREAD_TIMEOUT_S = 1.0
SIGNAL_THREAD_POLL_S = 0.001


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


def run_ready(executor: SingleThreadedExecutor) -> None:
    """Run every callback of the executor's nodes that is ready now."""
    while True:
        try:
            handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=0)
        except (TimeoutException, ShutdownException):
            return
        handler()
        if handler.exception() is not None:
            raise handler.exception()


def await_signal_thread(context: object, timeout: float = SIGNAL_THREAD_TIMEOUT_S) -> None:
    """After a Ctrl-C, wait (at most ``timeout`` s) until rclpy's signal thread has shut ``context`` down.

    rclpy's C handler only wakes a thread that then triggers every registered signal guard condition (reading the
    list without a lock) and then shuts the contexts down; Python raises KeyboardInterrupt on its own, possibly
    before that thread has run. Destroying the guard conditions then, as :func:`spin`'s cleanup does, lets the
    late thread trigger freed ones, a crash at shutdown. A context that is no longer ok means the
    thread is past the triggering.
    """
    deadline = time.monotonic() + timeout
    while context.ok() and time.monotonic() < deadline:
        time.sleep(SIGNAL_THREAD_POLL_S)


def spin(node: Node, group: HotCallbackGroup, housekeeping_period: float = HOUSEKEEPING_PERIOD_S) -> None:
    """Spin ``node`` until its context shuts down (then raise :class:`ExternalShutdownException`); the
    subscriptions of ``group`` on the lean path, everything else by an executor when ready (module docstring)."""
    context = node.context
    hot = hot_subscriptions(node, group)
    group.claimed = True
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sigint = SignalHandlerGuardCondition(context=context)
    entries = [(sub.handle, sub.handle.pointer, sub.msg_type, sub.raw, sub.callback) for sub in hot]
    hot_handles = [entry[0] for entry in entries]
    period_ns = round(housekeeping_period * 1e9)
    clock_ns = time.monotonic_ns
    wait_set = None
    shape = None
    try:
        next_housekeeping = clock_ns()
        while True:
            if not context.ok():
                raise ExternalShutdownException()
            if clock_ns() >= next_housekeeping:
                run_ready(executor)
                next_housekeeping = clock_ns() + period_ns
                others = [sub.handle for sub in node.subscriptions if sub.callback_group is not group]
                timers = [timer.handle for timer in node.timers if not timer.is_canceled()]
                if shape != (len(others), len(timers)):
                    shape = (len(others), len(timers))
                    if wait_set is not None:
                        wait_set.destroy_when_not_in_use()
                    wait_set = _rclpy.WaitSet(len(hot) + len(others), 1, len(timers), 0, 0, 0, context.handle)
            wait_set.clear_entities()
            add_subscription = wait_set.add_subscription
            for handle in hot_handles:
                add_subscription(handle)
            for handle in others:
                add_subscription(handle)
            for handle in timers:
                wait_set.add_timer(handle)
            wait_set.add_guard_condition(sigint.handle)
            wait_set.wait(max(0, next_housekeeping - clock_ns()))
            ready = wait_set.get_ready_entities("subscription")
            hot_ready = 0
            for handle, pointer, msg_type, raw, callback in entries:
                if pointer in ready:
                    hot_ready += 1
                    taken = handle.take_message(msg_type, raw)
                    if taken is not None:
                        callback(taken[0])
            if len(ready) > hot_ready or (timers and wait_set.get_ready_entities("timer")):
                next_housekeeping = 0
    except KeyboardInterrupt:
        await_signal_thread(context)
        raise
    finally:
        group.claimed = False
        sigint.destroy()
        executor.shutdown()
        if wait_set is not None:
            wait_set.destroy_when_not_in_use()


RCLError = _rclpy.RCLError
"""rclpy's error of a failed rcl call, e.g. a publish after the context shut down."""


def shut_down(node: Node | None) -> bool:
    """Whether ``node``'s context has shut down: an :data:`RCLError` then is a shutdown that landed while a callback
    ran (rclpy's signal thread shuts the contexts down on SIGINT or SIGTERM, possibly before Python raises anything
    in the main thread, and the callback's next publish fails), not a fault."""
    return node is not None and not node.context.ok()


def always_lean(node: Node) -> bool:
    """``lean`` of :func:`run_node` for a node that always spins its ``hot`` group on the lean path."""
    return True


def never_lean(node: Node) -> bool:
    """``lean`` of :func:`run_node` for a node spun by ``rclpy.spin`` alone (a plain node, or a baseline peer)."""
    return False


def run_node(make_node: Callable[[], Node], name: str, args: list[str] | None = None, *,
             lean: Callable[[Node], bool] = always_lean) -> None:
    """The Jazzy ``main()`` of a node: init, build, spin, destroy, shut down (one shutdown-safe form for all).

    The node is spun by :func:`spin` on its ``hot`` group when ``lean(node)``, else by ``rclpy.spin``. Ctrl-C and an
    external shutdown end it quietly, also when the shutdown lands while a callback runs (:func:`shut_down`). A
    :class:`FuzzyQError` (an invalid parameter at start-up) is printed as ``<name>: error: …`` and exits with status
    2, without a traceback.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        if lean(node):
            spin(node, node.hot)
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if not shut_down(node):
            raise
    except FuzzyQError as error:
        print(f"{name}: error: {error}", file=sys.stderr)
        sys.exit(2)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()

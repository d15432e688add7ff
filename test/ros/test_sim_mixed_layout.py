"""``layout: mixed`` on the sim node: each episode's arena on ``/fuzzy_q/arena`` names the layout it was drawn as,
the same one the in-process world draws from the same seed, so the recording can show it per episode."""

from __future__ import annotations

from collections.abc import Callable

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from fuzzy_q_ros.task import MIXED_LAYOUTS  # noqa: E402
from msg_tools import conversions as cv  # noqa: E402
from sim_node.node import SimNode  # noqa: E402
from sim_node.world import World, WorldConfig  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_the_arena_names_the_layout_each_mixed_episode_was_drawn_as(seed: int, ros_context: object,
                                                                   spin_until: Callable[..., None]) -> None:
    with World(WorldConfig(layout="mixed", seed=seed)) as world:
        world.reset()
        expected = world.layout.name
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("layout", value="mixed"),
                                                            Parameter("seed", value=seed)])
    probe = rclpy.create_node("arena_probe", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(sim)
    executor.add_node(probe)
    arenas: list[cv.Arena] = []
    probe.create_subscription(MarkerArray, cv.ARENA_TOPIC, lambda msg: arenas.append(cv.decode_arena(msg)),
                              cv.ARENA_QOS)
    try:
        spin_until(executor, lambda: bool(arenas), "the first episode's arena")
    finally:
        executor.shutdown()
        probe.destroy_node()
        sim.destroy_node()
    assert arenas[0].layout == expected
    assert arenas[0].layout.split(":")[0] in MIXED_LAYOUTS

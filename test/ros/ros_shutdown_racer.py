"""A node whose timer callback shuts its context down and then publishes: what a signal landing while a callback runs
does (rclpy's signal thread shuts the context down, and the callback's next publish fails). ``lean`` as the first
argument spins it on the lean path (an empty hot group), ``episode_runner`` runs that console script (its own spin
loop) with its diagnostics callback made to shut down first, else it spins by ``rclpy.spin``."""

import sys

from rclpy.node import Node
from std_msgs.msg import Empty

from fuzzy_q_ros.nodes import episode_runner
from msg_tools import hot_path


class ShutdownRacer(Node):
    """Shuts down inside its first timer callback, then publishes once more."""

    def __init__(self) -> None:
        super().__init__("shutdown_racer")
        self.hot = hot_path.HotCallbackGroup()
        self.publisher = self.create_publisher(Empty, "/shutdown_race", 1)
        self.create_timer(0.01, self.on_tick)

    def on_tick(self) -> None:
        self.publisher.publish(Empty())
        self.context.shutdown()
        self.publisher.publish(Empty())


PUBLISH_DIAGNOSTICS = episode_runner.EpisodeRunner.publish_diagnostics


def shut_down_then_publish(runner: episode_runner.EpisodeRunner) -> None:
    """The runner's diagnostics callback, after its context has shut down."""
    runner.context.shutdown()
    PUBLISH_DIAGNOSTICS(runner)


def main() -> None:
    if sys.argv[1:] == ["episode_runner"]:
        episode_runner.EpisodeRunner.publish_diagnostics = shut_down_then_publish
        episode_runner.main([sys.argv[0]])
    lean = hot_path.always_lean if sys.argv[1:] == ["lean"] else hot_path.never_lean
    hot_path.run_node(ShutdownRacer, "shutdown_racer", [sys.argv[0]], lean=lean)


if __name__ == "__main__":
    main()

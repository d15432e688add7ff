"""episode_runner over DDS in process against a scripted sim: it requests each seed on /fuzzy_q/reset, places the goal
of the episode's arena on /goal_pose in odom once the episode's reset status is in, counts the terminal status of that
episode only (statuses of other episodes and earlier stamps are ignored and counted, malformed statuses and arenas
are rejected and counted, never fatal), ends after the chosen number of episodes, and reports a stall when the sim
falls silent."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import UInt64  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from fuzzy_q_ros.errors import FuzzyQError  # noqa: E402
from fuzzy_q_ros.nodes.episode_runner import EpisodeRunner  # noqa: E402
from msg_tools import conversions as cv  # noqa: E402
from msg_tools import standard as st  # noqa: E402

pytestmark = pytest.mark.ros
PERIOD_NS = 100_000_000


class ScriptedSim:
    """The sim's side of the protocol, driven by the test: takes requests and goals (a second /goal_pose
    subscription stands for the driver's), publishes statuses and arenas."""

    def __init__(self, context: object) -> None:
        self.node = rclpy.create_node("scripted_sim", context=context)
        self.requests: list[int] = []
        self.goals: list[PoseStamped] = []
        self.node.create_subscription(UInt64, cv.RESET_TOPIC, lambda m: self.requests.append(m.data), cv.RESET_QOS)
        self.node.create_subscription(PoseStamped, st.GOAL_POSE_TOPIC, self.goals.append, st.GOAL_QOS)
        self.driver_goals: list[PoseStamped] = []
        self.node.create_subscription(PoseStamped, st.GOAL_POSE_TOPIC, self.driver_goals.append, st.GOAL_QOS)
        self.step = self.node.create_publisher(DiagnosticArray, cv.STEP_TOPIC, cv.STATE_QOS)
        self.arena = self.node.create_publisher(MarkerArray, cv.ARENA_TOPIC, cv.ARENA_QOS)

    def status(self, outcome: str, episode: int, step: int, tick: int) -> None:
        terminated, truncated = outcome in ("goal", "collision"), outcome == "timeout"
        self.step.publish(cv.encode_step(cv.StepStatus(outcome, episode, step, 0.0, terminated, truncated,
                                                       tick * PERIOD_NS)))

    def reset(self, episode: int, tick: int, goal: tuple[float, float]) -> None:
        self.arena.publish(cv.encode_arena(cv.Arena(np.zeros((0, 3)), np.zeros((0, 5)), np.zeros((0, 5)), goal, 0.3,
                                                    1.0), tick * PERIOD_NS))
        self.status("reset", episode, 0, tick)


def runner(context: object, **params: object) -> EpisodeRunner:
    return EpisodeRunner(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


@contextlib.contextmanager
def against_a_scripted_sim(context: object, **params: object) -> Iterator[tuple[ScriptedSim, EpisodeRunner,
                                                                                 SingleThreadedExecutor]]:
    """A runner with ``params`` and a scripted sim on one executor, destroyed when the block ends."""
    sim = ScriptedSim(context)
    node = runner(context, **params)
    executor = SingleThreadedExecutor(context=context)
    for each in (sim.node, node):
        executor.add_node(each)
    try:
        yield sim, node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        sim.node.destroy_node()


def test_runs_the_requested_episodes_and_counts_only_their_outcomes(ros_context: object,
                                                                    spin_until: Callable[..., None]) -> None:
    with against_a_scripted_sim(ros_context, first_seed=40, episodes=2) as (sim, node, executor):
        spin_until(executor, lambda: sim.requests == [40], "the first request")
        sim.status("collision", 7, 12, tick=5)
        sim.reset(8, tick=3, goal=(9.0, 9.0))
        bad = DiagnosticArray(status=[DiagnosticStatus(name=cv.STEP_STATUS_NAME, message="teleported")])
        sim.step.publish(bad)
        sim.arena.publish(MarkerArray())
        spin_until(executor, lambda: node.counters["rejected /fuzzy_q/step: malformed"] == 1
                   and node.counters["rejected /fuzzy_q/arena: malformed"] == 1, "the rejections")
        assert sim.goals == [] and node.phase == "resetting", "a reset stamped before the newest status is not ours"
        sim.reset(8, tick=6, goal=(1.5, -2.0))
        spin_until(executor, lambda: len(sim.goals) == 1, "the goal")
        goal = st.decode_pose_stamped(sim.goals[0])
        assert (*goal.pose[:2], goal.frame_id, goal.stamp_ns) == (1.5, -2.0, "odom", 6 * PERIOD_NS)
        sim.status("goal", 7, 30, tick=7)
        sim.status("running", 8, 1, tick=8)
        sim.status("goal", 8, 2, tick=9)
        spin_until(executor, lambda: sim.requests == [40, 41], "the second request")
        sim.reset(9, tick=10, goal=(0.5, 0.5))
        spin_until(executor, lambda: len(sim.goals) == 2, "the second goal")
        sim.status("timeout", 9, 200, tick=11)
        spin_until(executor, lambda: node.finished, "the end of the run")
        assert node.phase == "done"
        assert [(o.seed, o.episode, o.outcome, o.steps) for o in node.outcomes] == [(40, 8, "goal", 2),
                                                                                   (41, 9, "timeout", 200)]
        result = node.result()
        assert result["success_rate"] == 0.5 and result["timeout_rate"] == 0.5 and result["seeds"] == [40, 41]
        assert node.counters["ignored /fuzzy_q/step: other episode"] == 1, "the other episode's goal"
        assert node.counters["requested"] == 2 and sim.requests == [40, 41]


def test_a_silent_sim_is_a_stall_and_bad_parameters_are_refused(ros_context: object,
                                                                spin_until: Callable[..., None]) -> None:
    with against_a_scripted_sim(ros_context, episodes=3, stall_timeout=0.3) as (sim, node, executor):
        spin_until(executor, lambda: node.finished, "the stall")
        assert node.phase == "stalled" and node.outcomes == [] and sim.requests == [1_000_000]
    for params, named in (({"stall_timeout": 0.0}, "stall_timeout"), ({"episodes": 0}, "episodes"),
                          ({"odom_frame": ""}, "odom_frame")):
        with pytest.raises(FuzzyQError, match=named):
            runner(ros_context, **params)

"""End to end over real DDS: sim_node in realtime mode on the standard topics and policy_node (use_sim_time, a
checkpoint) as two processes, the episode runner in this process; /cmd_vel as Twist and as TwistStamped. Every
episode the runner counts is the one the lockstep evaluation plays in process on the same seed, with the same
outcome and the same length: the standard-topics policy gives the lockstep learner's command for every observation.
A command that comes later than its tick (a driver descheduled for a whole tick on a loaded machine) holds the
previous one and changes the trajectory; the sim counts such ``late_commands``, and only as many episodes as there
were late commands may differ."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
pytest.importorskip("nav_msgs", reason="nav_msgs is not installed: install the `ros` extra")

from fuzzy_q_ros.core.checkpoint import load_learner
from fuzzy_q_ros.navigation.agent import NavigationAgent
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.navigation.training import run_episode
from fuzzy_q_ros.orchestration.deploy_run import DeployConfig, run_deploy
from sim_node.world import World, WorldConfig

pytestmark = pytest.mark.slow
FIRST_SEED = 501
EPISODES = 3
STEP_LIMIT = 40
REAL_TIME_FACTOR = 1.0
"""100 ms of wall time per tick, as the trained robot's control period: room for a driver's answer on a loaded
2-core machine."""


def lockstep(checkpoint: Path) -> list[tuple[str, int]]:
    """(outcome, length) of each episode of the in-process greedy evaluation on the same seeds."""
    agent = NavigationAgent(load_learner(checkpoint), StateDesign(), learn=False)
    with World(WorldConfig(step_limit=STEP_LIMIT)) as world:
        return [run_episode(world, agent, FIRST_SEED + i)[::2] for i in range(EPISODES)]


@pytest.mark.timeout(240)
@pytest.mark.parametrize("stamped", [False, True], ids=["Twist", "TwistStamped"])
def test_the_deployed_policy_drives_the_lockstep_episodes(random_checkpoint: Path, tmp_path: Path,
                                                          stamped: bool) -> None:
    """The policy drives ``random_checkpoint`` (short episodes, headings that vary) as the lockstep evaluation
    does."""
    result = run_deploy(DeployConfig(random_checkpoint, FIRST_SEED, EPISODES, stamped=stamped,
                                     real_time_factor=REAL_TIME_FACTOR, sim={"step_limit": STEP_LIMIT}), tmp_path)
    sim, policy = result.counters["sim_node"], result.counters["policy_node"]
    deployed = [(o.outcome, o.steps) for o in result.outcomes]
    assert [o.seed for o in result.outcomes] == list(range(FIRST_SEED, FIRST_SEED + EPISODES))
    differ = [seed for seed, (ours, theirs) in enumerate(zip(deployed, lockstep(random_checkpoint), strict=True),
                                                         FIRST_SEED) if ours != theirs]
    assert len(differ) <= sim["late_commands"], f"seeds {differ} differ with {sim['late_commands']} late commands"
    assert result.runner["phase"] == "done" and result.runner["counters"]["requested"] == EPISODES
    assert sim["resets"] == sim["goal_poses"] == EPISODES and sim["episodes"] == EPISODES + 1
    assert sim["steps"] == sum(steps for _, steps in deployed)
    assert sim["commands"] == sim["accepted"] > sim["steps"], "every command taken; the policy answers every scan"
    assert policy["goals"] == EPISODES and policy["decisions"] >= sim["steps"]
    assert not [key for key in {**sim, **policy} if key.startswith("rejected") and (sim | policy)[key]]
    assert policy["decision_latency_us_p50"] > 0 and sim["command_latency_us_p50"] > 0

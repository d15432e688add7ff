"""`fuzzy_q bench deploy`: a checkpoint driving the realtime sim as a robot over real DDS, against the lockstep
evaluation of the same checkpoint on the same seeds.

Checkpoint: the one given with ``--checkpoint``, else one trained here in process
(:func:`fuzzy_q_ros.navigation.training.train`, default world and design, seed 0, :data:`TRAIN_STEPS` steps), so the
bench needs nothing but a fresh clone. Lockstep: the in-process greedy evaluation of ``fuzzy_q eval``
(:func:`fuzzy_q_ros.navigation.training.run_episode` on the seeds ``EVAL_SEED + i``, the default world). Deploy: the
protocol of :func:`fuzzy_q_ros.orchestration.deploy_run.run_deploy`: ``sim_node`` in realtime mode on the standard
topics at :data:`REAL_TIME_FACTOR` and ``policy_node`` (``trigger: scan``, ``use_sim_time``) as two processes, the
episode runner in this process, the first half of the seeds with ``/cmd_vel`` as ``Twist``, the second half as
``TwistStamped`` (one run each).

Metrics: ``episodes``; ``deploy_success_rate`` and ``lockstep_success_rate`` on the same seeds and
``success_gap_points`` (their difference in percentage points, absolute); ``episodes_identical`` (the fraction of
seeds whose outcome and length are the same in both); ``late_commands`` (the sim's steps at which no command had come
since the last scan, summed over both runs); ``ticks_deferred`` (ticks the sim put off to leave the driver half a
tick, summed); ``decision_latency_ms_p50`` / ``_p99`` (the policy's own, from the
receipt of a scan to the published command, over every decision of a run; the larger of the two runs);
``command_latency_ms_p50`` / ``_p99`` (the sim's, from publishing a scan to receiving the command, DDS both ways
included, over the last 1,000 scans of a run; the larger of the two). ``data`` holds the robot it drove, the seeds,
the per-seed outcomes and lengths of both, both runs' counters, and the load average before and after.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path
from typing import Any

NAME = "deploy"
TARGETS = {"episodes": ">= 50", "success_gap_points": "<= 5", "decision_latency_ms_p50": "<= 2"}
TAKES_CHECKPOINT = True
"""``fuzzy_q bench deploy --checkpoint PATH`` drives that checkpoint instead of training one."""
TRAIN_STEPS = {True: 20_000, False: 60_000}
"""In-process training steps of the checkpoint (``--quick``: 88 % greedy success on 50 seeds; full)."""
EPISODES = {True: 50, False: 100}
REAL_TIME_FACTOR = {True: 5.0, False: 2.0}
"""Sim seconds per wall second: a tick of 20 ms (``--quick``) or 50 ms of wall time for the 0.1 s control period.
On the shared 2-core machine under a load of 10, a tick of 10 ms left 8-14 % of the commands late."""


def checkpoint_of(path: Path | None, quick: bool, directory: Path) -> tuple[Path, dict[str, Any]]:
    """The checkpoint to drive and where it came from: ``path``, or one trained here into ``directory``."""
    if path is not None:
        return path, {"checkpoint": str(path)}
    from fuzzy_q_ros.core.checkpoint import save_learner
    from fuzzy_q_ros.navigation.training import TrainConfig, train

    result = train(TrainConfig(steps=TRAIN_STEPS[quick], seed=0))
    trained = save_learner(directory / "checkpoint.npz", result.learner)
    return trained, {"trained_steps": result.steps, "trained_episodes": result.episodes, "train_seed": 0,
                     "train_s": result.seconds}


def lockstep(checkpoint: Path, first_seed: int, episodes: int) -> list[tuple[str, int]]:
    """(outcome, length) of each episode of the in-process greedy evaluation on seeds ``first_seed + i``."""
    from fuzzy_q_ros.navigation.agent import NavigationAgent
    from fuzzy_q_ros.navigation.checkpoints import load_learner
    from fuzzy_q_ros.navigation.evaluation import design_of
    from fuzzy_q_ros.navigation.training import run_episode
    from sim_node.world import World, WorldConfig

    learner = load_learner(checkpoint)
    agent = NavigationAgent(learner, design_of(learner.value_function), learn=False)
    with World(WorldConfig()) as world:
        return [(e.outcome, e.length) for e in (run_episode(world, agent, first_seed + i) for i in range(episodes))]


def success(outcomes: list[tuple[str, int]]) -> float:
    return sum(outcome == "goal" for outcome, _ in outcomes) / len(outcomes)


def run(quick: bool, checkpoint: Path | None = None) -> dict:
    from fuzzy_q_ros.navigation.defaults import EVAL_SEED
    from fuzzy_q_ros.orchestration.deploy_run import DeployConfig, run_deploy
    from sim_node.world import WorldConfig

    episodes, factor = EPISODES[quick], REAL_TIME_FACTOR[quick]
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="fuzzy_q_bench_deploy_") as directory:
        out = Path(directory)
        driven, source = checkpoint_of(checkpoint, quick, out)
        reference = lockstep(driven, EVAL_SEED, episodes)
        half = episodes // 2
        runs = {}
        for stamped, first, count in ((False, EVAL_SEED, half), (True, EVAL_SEED + half, episodes - half)):
            name = "TwistStamped" if stamped else "Twist"
            runs[name] = run_deploy(DeployConfig(driven, first, count, stamped=stamped, real_time_factor=factor),
                                    out / name)
    deployed = [(o.outcome, o.steps) for result in runs.values() for o in result.outcomes]
    sims = [result.counters["sim_node"] for result in runs.values()]
    policies = [result.counters["policy_node"] for result in runs.values()]
    metrics = {
        "episodes": len(deployed),
        "deploy_success_rate": success(deployed),
        "lockstep_success_rate": success(reference),
        "success_gap_points": 100.0 * abs(success(deployed) - success(reference)),
        "episodes_identical": sum(a == b for a, b in zip(deployed, reference, strict=True)) / len(deployed),
        "late_commands": sum(sim["late_commands"] for sim in sims),
        "ticks_deferred": sum(sim["ticks_deferred"] for sim in sims),
        "decision_latency_ms_p50": max(p["decision_latency_us_p50"] for p in policies) / 1000.0,
        "decision_latency_ms_p99": max(p["decision_latency_us_p99"] for p in policies) / 1000.0,
        "command_latency_ms_p50": max(sim["command_latency_us_p50"] for sim in sims) / 1000.0,
        "command_latency_ms_p99": max(sim["command_latency_us_p99"] for sim in sims) / 1000.0,
        "steps": sum(sim["steps"] for sim in sims),
    }
    world = WorldConfig()
    data = {
        "robot": {"drive": "omni", "robot_radius": world.robot_radius, "max_speed": world.max_speed,
                  "max_yaw_rate": world.max_yaw_rate, "control_period": world.control_period,
                  "num_rays": world.num_rays, "ray_range": world.ray_range, "layout": world.layout,
                  "obstacle_count": world.obstacle_count},
        "seeds": [EVAL_SEED, EVAL_SEED + episodes - 1], "real_time_factor": factor, **source,
        "deploy": deployed, "lockstep": reference,
        "runs": {name: {"first_seed": EVAL_SEED + (half if name == "TwistStamped" else 0),
                        "episodes": len(result.outcomes),
                        "wall_s": result.seconds, "counters": result.counters, "runner": result.runner["counters"]}
                 for name, result in runs.items()},
        "load_average_before": list(load_before), "load_average_after": list(os.getloadavg()),
        "world": dataclasses.asdict(world),
    }
    return {"metrics": metrics, "data": data}


def plot(result: dict, out_dir: Path) -> list[Path]:
    """Outcome rates of the deployed and the lockstep runs side by side, and the per-seed episode lengths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    data, metrics = result["data"], result["metrics"]
    figure, (rates, lengths) = plt.subplots(1, 2, figsize=(10, 4))
    outcomes = ("goal", "collision", "timeout")
    for offset, (label, played) in enumerate((("deployed over DDS", data["deploy"]),
                                              ("lockstep, in process", data["lockstep"]))):
        share = [sum(o == outcome for o, _ in played) / len(played) for outcome in outcomes]
        rates.bar(np.arange(3) + 0.4 * offset - 0.2, share, width=0.4, label=label)
    rates.set_xticks(range(3), outcomes)
    rates.set_ylim(0, 1)
    rates.set_ylabel(f"share of {metrics['episodes']} episodes")
    rates.set_title(f"same checkpoint, same seeds: gap {metrics['success_gap_points']:.1f} points")
    rates.legend(fontsize=8)
    ours = np.array([steps for _, steps in data["deploy"]])
    theirs = np.array([steps for _, steps in data["lockstep"]])
    lengths.scatter(theirs, ours, s=10)
    top = max(ours.max(), theirs.max())
    lengths.plot([0, top], [0, top], color="k", linewidth=0.5)
    lengths.set_xlabel("lockstep episode length (steps)")
    lengths.set_ylabel("deployed episode length (steps)")
    lengths.set_title(f"{100 * metrics['episodes_identical']:.0f} % identical, "
                      f"{metrics['late_commands']} late commands")
    figure.tight_layout()
    path = Path(out_dir) / "deploy.png"
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return [path]

"""`fuzzy_q bench learning`: learning curves of full, reduced fixed-rank and reduced rank-adaptive fuzzy Q-learning
on the navigation task (paper §3.2-3.3), beside SB3 DQN on ``FuzzyQNav-v0``, same step budget, 3 seeds.

Protocol, per seed ``s`` (one process per seed, two at a time):

* **full**: :func:`fuzzy_q_ros.navigation.training.train` of the default
:class:`~fuzzy_q_ros.navigation.state.StateDesign` rule base
  (3^8·4·5 state rules × 16 headings, 2.1 M consequents) for ``budget`` steps, hyper-parameters of
  :func:`~fuzzy_q_ros.navigation.defaults.learner_config` (ε 0.3 → 0.02 over the first half of the budget) but with a
  constant step size α = 0.2 for all three: learning in the reduced form has no per-rule visit counts, and the
  comparison needs one step-size schedule.
* **reduced**: the first ``initial`` steps are the full learner's (same run, same episodes); its q is then reduced
  by HOSVD (Method 1) and learning continues *in the reduced form* (:class:`ReducedValueFunction`) for the rest of
  the budget, on the same episodes the full learner sees in its second phase, with the same ε schedule and
  exploration generator state. ``reduced_fixed``: ranks :data:`FIXED_RANKS`, residuals not tracked.
  ``reduced_adaptive``: starts at the same ranks, grows a mode when its accumulated unrepresented update exceeds
  :data:`GROWTH_THRESHOLD`, within a stored-size budget of a tenth of the full rule base
  (:data:`BUDGET_FRACTION`; the modes whose residual crosses first get it). Stored parameters are counted at the
  end (the initial phase stored the full tensor: this measures learning in the compressed form after compression,
  not learning compressed from scratch).
* **dqn**: SB3 DQN, default hyper-parameters, ``MlpPolicy``, on ``FuzzyQNav-v0`` (the raw K = 16 rays, goal
  bearing and distance) with the same budget; the env's continuous action is wrapped into 16 robot-frame headings
  at full speed (DQN needs a discrete action space). Torch on one thread.

The second half, learning in the reduced form from the first step on the default and the dense design beside the
default full learner (``success_reduced_scratch``, ``dense_*``, …), is :mod:`fuzzy_q_ros.benchmarks._compressed`;
its checkpoints go to ``--out DIR/checkpoints/`` (a temporary directory without ``--out``).

Success rates: ``success_*`` metrics are the **greedy** success on :data:`EVAL_EPISODES` evaluation worlds of seeds
``EVAL_SEED + i`` (:func:`fuzzy_q_ros.navigation.evaluation.evaluate`), unseen in training (training episode seeds are
63-bit
draws of each run's seed sequence). The curves are the rolling (200 episodes) behaviour-policy success vs learning
steps. Per-step cost: wall µs per training step of each learner's training phase, world step included (the world
is common to all; ``data.step_us`` per learner and seed, medians in the metrics).
"""

from __future__ import annotations

import importlib.util
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError

NAME = "learning"
TARGETS = {
    "adaptive_minus_full_points": ">= -2",
    "params_ratio_full_over_adaptive": ">= 10",
    "scratch_minus_full_points": ">= -1",
    "step_ratio_reduced_scratch_over_full": "<= 2",
    "dense_full_equivalent_params": ">= 1e10",
    "dense_peak_rss_mb": "<= 2048",
    "dense_step_us": "<= 1000",
    "dense_success_random6": ">= 0.95",
    "dense_success_cluttered": ">= 0.90",
    "dense_success_obstacles10": ">= 0.90",
}
WRITES_CHECKPOINTS = True
"""`fuzzy_q bench` passes the output directory: the compressed-learning runs leave their checkpoints there."""
TAKES_DESIGN = True
"""``--design NAME`` restricts the compressed-learning runs to that design (beside the default full learner)."""
SEEDS = (0, 1, 2)
FIXED_RANKS = (2,) * 8 + (2, 2, 16)
"""Reduced fixed-rank learner, and the rank-adaptive one's start: rank 2 per sector and for distance and memory, the
16 headings kept (16,706 stored parameters, 126x fewer than the full rule base)."""
BUDGET_FRACTION = 0.1
"""The rank-adaptive learner's stored-size budget as a fraction of the full rule base's."""
GROWTH_THRESHOLD = 0.25
"""‖R_n‖_F (Q̃ units) above which the rank-adaptive learner grows mode n (``--quick``: :data:`QUICK_THRESHOLD`)."""
QUICK_THRESHOLD = 0.05
"""The quick run's 1,000 reduced steps accumulate less residual: a lower threshold so that it grows too."""
FULL = {"budget": 60_000, "initial": 30_000, "eval_episodes": 200, "window": 200, "curve_every": 20,
        "growth_threshold": GROWTH_THRESHOLD}
QUICK = {"budget": 1_500, "initial": 500, "eval_episodes": 10, "window": 20, "curve_every": 5,
         "growth_threshold": QUICK_THRESHOLD}
EVAL_EPISODES = FULL["eval_episodes"]


def fuzzy_runs(seed: int, settings: dict) -> dict:
    """The three fuzzy learners of one seed (module docstring); returns curves, costs, ranks and eval results."""
    from fuzzy_q_ros.core.fuzzy_q_learning import FuzzyQLearner
    from fuzzy_q_ros.navigation.defaults import learner_config
    from fuzzy_q_ros.navigation.evaluation import evaluate
    from fuzzy_q_ros.navigation.training import TrainConfig, train
    from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction
    from fuzzy_q_ros.reduction.hosvd import hosvd

    budget, initial = settings["budget"], settings["initial"]
    fql = learner_config(budget, seed, step_size=0.2, step_size_schedule="constant")
    common = {"window": settings["window"], "curve_every": settings["curve_every"]}
    first = train(TrainConfig(steps=initial, seed=seed, fql=fql, **common))
    full = first.learner
    rule_base = full.value_function
    snapshot = rule_base.q.copy()
    generator_state = full.rng.bit_generator.state
    rest = budget - full.global_step
    second = TrainConfig(steps=rest, seed=seed + 10_000, **common)
    runs = {}

    def continued(value_function) -> FuzzyQLearner:
        learner = FuzzyQLearner(value_function, fql, rng=np.random.default_rng(seed))
        learner.rng.bit_generator.state = generator_state
        learner.global_step, learner.episode = first.learner.global_step, first.learner.episode
        return learner

    for name, ranks, options in (
        ("reduced_fixed", FIXED_RANKS, {"track_residuals": False}),
        ("reduced_adaptive", FIXED_RANKS, {"growth_threshold": settings["growth_threshold"],
                                           "max_parameters": int(BUDGET_FRACTION * snapshot.size)}),
    ):
        value_function = ReducedValueFunction.from_reduced(hosvd(snapshot, ranks=ranks), rule_base.partitions,
                                                           rule_base.action_partition, **options)
        result = train(second, continued(value_function))
        runs[name] = (result, value_function)
    runs["full"] = (train(second, full), rule_base)
    output = {}
    for name, (result, value_function) in runs.items():
        evaluation = evaluate(result.learner, settings["eval_episodes"])
        output[name] = {
            "curve": [[p["global_step"], p["success_rate"]] for p in first.curve + result.curve],
            "step_us": 1e6 * result.seconds / max(result.steps, 1),
            "params": int(value_function.stored_parameters),
            "success": evaluation.success_rate,
            "collision": evaluation.collision_rate,
            "timeout": evaluation.timeout_rate,
            "ranks": list(getattr(value_function, "ranks", ())),
            "growths": [[g.update, g.mode, g.rank] for g in getattr(value_function, "growths", [])],
            "steps": first.steps + result.steps,
        }
    output["initial_step_us"] = 1e6 * first.seconds / max(first.steps, 1)
    return output


def _discrete_env(seed: int):
    """``FuzzyQNav-v0`` with its (vx, vy) action wrapped into
    :data:`~fuzzy_q_ros.experiments.peers.HEADINGS` robot-frame headings at full speed."""
    from fuzzy_q_ros.experiments.peers import RobotHeadings
    from sim_node.env import FuzzyQNavEnv
    from sim_node.world_config import WorldConfig

    return RobotHeadings(FuzzyQNavEnv(WorldConfig(seed=seed)))


class _Outcomes:
    """Rolling success of the training episodes (``info['outcome']`` at each episode end) vs steps."""

    def __init__(self, window: int, every: int) -> None:
        self.window, self.every, self.outcomes, self.curve = window, every, [], []

    def add(self, outcome: str, step: int) -> None:
        self.outcomes.append(outcome == "goal")
        if len(self.outcomes) % self.every == 0:
            recent = self.outcomes[-self.window:]
            self.curve.append([step, sum(recent) / len(recent)])


def _dqn_run(seed: int, settings: dict) -> dict:
    """SB3 DQN with default hyper-parameters for the budget; greedy success on the evaluation seeds."""
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    from fuzzy_q_ros.navigation.defaults import EVAL_SEED

    torch.set_num_threads(1)
    outcomes = _Outcomes(settings["window"], settings["curve_every"])

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    outcomes.add(info["outcome"], self.num_timesteps)
            return True

    env = _discrete_env(seed)
    model = DQN("MlpPolicy", env, seed=seed, device="cpu")
    began = time.perf_counter()
    model.learn(total_timesteps=settings["budget"], callback=Record())
    seconds = time.perf_counter() - began
    evaluation = _discrete_env(seed)
    world = evaluation.unwrapped.world
    results = []
    for i in range(settings["eval_episodes"]):
        obs = world.reset(EVAL_SEED + i)
        vector = np.concatenate([obs.ranges, [obs.goal_bearing, obs.goal_distance]]).astype(np.float32)
        while True:
            action, _ = model.predict(vector, deterministic=True)
            vector, _, terminated, truncated, info = evaluation.step(int(action))
            if terminated or truncated:
                results.append(info["outcome"])
                break
    env.close()
    evaluation.close()
    params = sum(p.numel() for p in model.policy.q_net.parameters())
    count = len(results)
    return {"curve": outcomes.curve, "step_us": 1e6 * seconds / settings["budget"], "params": int(params),
            "success": results.count("goal") / count, "collision": results.count("collision") / count,
            "timeout": results.count("timeout") / count, "steps": settings["budget"]}


def _job(kind: str, seed: int, settings: dict) -> tuple[str, int, dict]:
    return kind, seed, (fuzzy_runs if kind == "fuzzy" else _dqn_run)(seed, settings)


def run(quick: bool, out: Path, design: str | None = None) -> dict:
    """Both halves (module docstring): the 60k-step comparison, then compressed learning from scratch
    (``design``: only that design's runs)."""
    from fuzzy_q_ros.benchmarks import _compressed

    first = _reduced_after_full(quick)
    second = _compressed.run(quick, out, design)
    return {"metrics": {**first["metrics"], **second["metrics"]},
            "data": {**first["data"], "compressed": second["data"]}}


def _reduced_after_full(quick: bool) -> dict:
    """The first half: full, reduced after the full learner's first half, and DQN, 60k steps."""
    if importlib.util.find_spec("stable_baselines3") is None:
        raise FuzzyQError("bench learning needs the bench extra (SB3 and CPU torch 2.13): `make bench` installs it")
    settings = dict(QUICK if quick else FULL)
    jobs = [(kind, seed) for seed in SEEDS for kind in ("fuzzy", "dqn")]
    per_seed: dict[str, dict[int, dict]] = {name: {} for name in ("full", "reduced_fixed", "reduced_adaptive", "dqn")}
    initial_us = []
    began = time.perf_counter()
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        futures = [pool.submit(_job, kind, seed, settings) for kind, seed in jobs]
        for future in futures:
            kind, seed, output = future.result()
            if kind == "dqn":
                per_seed["dqn"][seed] = output
            else:
                initial_us.append(output.pop("initial_step_us"))
                for name, values in output.items():
                    per_seed[name][seed] = values
    seconds = time.perf_counter() - began

    def mean(name: str, key: str) -> float:
        return float(statistics.fmean(per_seed[name][seed][key] for seed in SEEDS))

    def median(name: str, key: str) -> float:
        return float(statistics.median(per_seed[name][seed][key] for seed in SEEDS))

    metrics = {
        "success_full": mean("full", "success"),
        "success_reduced_fixed": mean("reduced_fixed", "success"),
        "success_reduced_adaptive": mean("reduced_adaptive", "success"),
        "success_dqn": mean("dqn", "success"),
        "params_full": median("full", "params"),
        "params_reduced_fixed": median("reduced_fixed", "params"),
        "params_reduced_adaptive": median("reduced_adaptive", "params"),
        "params_dqn": median("dqn", "params"),
        "step_us_full": median("full", "step_us"),
        "step_us_reduced_fixed": median("reduced_fixed", "step_us"),
        "step_us_reduced_adaptive": median("reduced_adaptive", "step_us"),
        "step_us_dqn": median("dqn", "step_us"),
    }
    metrics["adaptive_minus_full_points"] = 100.0 * (metrics["success_reduced_adaptive"] - metrics["success_full"])
    metrics["params_ratio_full_over_adaptive"] = metrics["params_full"] / metrics["params_reduced_adaptive"]
    data = {
        "settings": settings, "seeds": list(SEEDS), "eval_seed_first": 10**6, "wall_seconds": seconds,
        "fixed_ranks": list(FIXED_RANKS), "budget_fraction": BUDGET_FRACTION,
        "initial_step_us": initial_us, "runs": {name: {str(s): v for s, v in runs.items()}
                                                for name, runs in per_seed.items()},
    }
    return {"metrics": metrics, "data": data}


def plot(result: dict, out_dir: Path) -> list[Path]:
    """Rolling success vs steps per learner (mean over seeds, thin lines per seed) with final greedy success."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs, metrics = result["data"]["runs"], result["metrics"]
    labels = {"full": "full", "reduced_fixed": "reduced, fixed rank", "reduced_adaptive": "reduced, rank-adaptive",
              "dqn": "SB3 DQN"}
    figure, axis = plt.subplots(figsize=(8, 4.5))
    for colour, (name, label) in zip(("C0", "C1", "C2", "C3"), labels.items(), strict=True):
        for seed, run_data in runs[name].items():
            curve = np.asarray(run_data["curve"], dtype=float).reshape(-1, 2)
            axis.plot(curve[:, 0], curve[:, 1], color=colour, alpha=0.8, linewidth=1.0,
                      label=f"{label}: greedy {metrics[f'success_{name}']:.2f}, "
                            f"{int(metrics[f'params_{name}']):,} params" if seed == "0" else None)
    settings = result["data"]["settings"]
    axis.axvline(settings["initial"], color="k", linestyle=":", label="HOSVD of the full learner")
    axis.set_xlabel("learning steps")
    axis.set_ylabel(f"rolling success ({settings['window']} episodes)")
    axis.set_ylim(0, 1)
    axis.set_title("Navigation: full vs reduced fuzzy Q-learning vs DQN (3 seeds)")
    axis.legend(fontsize=8, loc="lower right")
    figure.tight_layout()
    path = Path(out_dir) / "learning.png"
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return [path, _plot_compressed(result["data"]["compressed"], metrics, Path(out_dir))]


def _plot_compressed(data: dict, metrics: dict, out_dir: Path) -> Path:
    """Rolling success vs steps of the compressed-learning runs, one thin line per training seed."""
    import matplotlib.pyplot as plt

    labels = {"full": "full, default design", "reduced_scratch": "reduced from scratch, default design",
              "dense": "reduced from scratch, dense design"}
    greedy = {"full": "full_success_random6", "reduced_scratch": "success_reduced_scratch",
              "dense": "dense_success_random6"}
    figure, axis = plt.subplots(figsize=(8, 4.5))
    for colour, (name, runs) in zip(("C0", "C2", "C4"), data["runs"].items(), strict=False):
        success = metrics[greedy[name]]
        for seed, run_data in runs.items():
            curve = np.asarray(run_data["curve"], dtype=float).reshape(-1, 2)
            label = f"{labels[name]}: greedy {success:.3f}, {int(run_data['params']):,} params"
            axis.plot(curve[:, 0], curve[:, 1], color=colour, alpha=0.8, linewidth=1.0,
                      label=label if seed == next(iter(runs)) else None)
    axis.set_xlabel("learning steps")
    axis.set_ylabel("rolling success (200 episodes, exploring)")
    axis.set_ylim(0, 1)
    seeds = len(data["seeds"])
    axis.set_title(f"Reduced from the first step vs full: {seeds} seed{'s' if seeds > 1 else ''}, greedy on "
                   f"{data['eval_episodes']} held-out worlds")
    axis.legend(fontsize=8, loc="lower right")
    figure.tight_layout()
    path = out_dir / "learning_scratch.png"
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path

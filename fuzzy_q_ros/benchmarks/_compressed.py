"""The compressed-learning half of `fuzzy_q bench learning` (paper §3.2, §4): rule bases learned in the reduced form
from the first step, beside the default full learner, on the same training and evaluation seeds.

Per training seed s (:data:`SEEDS`; ``--quick``: the first, tiny budgets), each run in a fresh process (its peak
RSS is the whole training process's):

* ``full``: the default design's full rule base with the default hyper-parameters
  (:func:`~fuzzy_q_ros.navigation.defaults.learner_config`, per-rule visit step sizes) for the default budget;
* ``reduced_scratch``: the default design learned in the reduced form from Q̃ = 0 (``reduced_adaptive`` with the
  design's recipe, :func:`~fuzzy_q_ros.navigation.lifecycle.form_recipe`), same budget and exploration;
* ``dense``: the dense design (1.16·10^10 full-equivalent consequents), learned the same way by its recipe.

Every trained learner is evaluated greedily on :data:`EPISODES` worlds of each evaluation layout (``random6``: the
default random layout; ``obstacles10``: the random layout with 10 obstacles; ``cluttered``; ``corridor``), seeds
:data:`EVAL_FIRST` + i, disjoint from the training episodes (63-bit draws of the run seed) and from the seeds the
recipes were tuned on (10^6 + i). Checkpoints go to ``OUT/checkpoints/<learner>-<design>-seed<s>.npz``.

Step cost, side by side: after training, one process loads seed 0's three checkpoints and lets them keep learning
in alternating episodes (:data:`STEP_EPISODES` each), world step included, so that the machine's load falls on
all three alike; µs per learning step are the medians over the rounds of alternation.
"""

from __future__ import annotations

import dataclasses
import resource
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

from fuzzy_q_ros.navigation.defaults import EVAL_WORLDS

LAYOUTS = {name: world._asdict() for name, world in EVAL_WORLDS.items()}
"""The evaluation layouts, by metric suffix (:data:`~fuzzy_q_ros.navigation.defaults.EVAL_WORLDS`)."""
EVAL_FIRST = 7 * 10**6
"""First evaluation seed of this protocol."""
SEEDS = (0, 1, 2)
EPISODES = 500
STEP_EPISODES = 30
"""Episodes per learner and round of the side-by-side step timing."""
QUICK = {"steps": {"full": 1_500, "reduced_scratch": 1_500, "dense": 1_500}, "episodes": 10, "rounds": 2,
         "step_episodes": 3}
RUNS = (("full", "full", "default"), ("reduced_scratch", "reduced_scratch", "default"),
        ("dense", "reduced_scratch", "dense"))
"""(run, learner, design) of every run of a seed: the run names the metrics, learner and design the checkpoint."""


class Job(NamedTuple):
    """One training run of the protocol."""

    run: str
    learner: str
    design: str
    seed: int
    steps: int
    episodes: int
    """Evaluation episodes per layout."""
    path: Path
    """Where its checkpoint goes."""


def checkpoint_path(out: Path, learner: str, design: str, seed: int) -> Path:
    """``out/checkpoints/<learner>-<design>-seed<seed>.npz``."""
    return out / "checkpoints" / f"{learner}-{design}-seed{seed}.npz"


def _train_and_evaluate(job: Job) -> dict[str, Any]:
    """One run in its own process: train, save, evaluate on every layout; the process's peak RSS."""
    from fuzzy_q_ros.core.checkpoint import save_learner
    from fuzzy_q_ros.core.threads import one_blas_thread
    from fuzzy_q_ros.navigation.designs import design_named
    from fuzzy_q_ros.navigation.evaluation import evaluate
    from fuzzy_q_ros.navigation.training import TrainConfig, train

    one_blas_thread()
    state_design = design_named(job.design)
    rule_base = "full" if job.learner == "full" else "reduced_adaptive"
    result = train(TrainConfig(steps=job.steps, seed=job.seed, design=state_design, rule_base=rule_base))
    job.path.parent.mkdir(parents=True, exist_ok=True)
    save_learner(job.path, result.learner, task={"design": job.design})
    value_function = result.learner.value_function
    evaluations = {name: evaluate(result.learner, job.episodes, EVAL_FIRST, design=state_design, **layout)
                   for name, layout in LAYOUTS.items()}
    return {
        "success": {name: e.success_rate for name, e in evaluations.items()},
        "collision": {name: e.collision_rate for name, e in evaluations.items()},
        "timeout": {name: e.timeout_rate for name, e in evaluations.items()},
        "params": int(value_function.stored_parameters),
        "ranks": list(getattr(value_function, "ranks", ())),
        "growths": len(getattr(value_function, "growths", ())),
        "steps": result.steps, "train_seconds": result.seconds,
        "curve": [[p["global_step"], p["success_rate"]] for p in result.curve],
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "checkpoint": str(job.path),
    }


def _side_by_side(paths: dict[str, Path], rounds: int, episodes: int) -> dict[str, float]:
    """µs per learning step (world included) of each checkpoint's learner, continuing to learn in alternation."""
    import numpy as np

    from fuzzy_q_ros.core.checkpoint import load_learner, read_task
    from fuzzy_q_ros.core.threads import one_blas_thread
    from fuzzy_q_ros.navigation.agent import NavigationAgent
    from fuzzy_q_ros.navigation.designs import design_named
    from fuzzy_q_ros.navigation.training import run_episode
    from sim_node.world import World, WorldConfig

    one_blas_thread()
    agents, worlds = {}, {}
    for name, path in paths.items():
        learner = load_learner(path)
        agents[name] = NavigationAgent(learner, design_named(read_task(path)["design"]), learn=True)
        worlds[name] = World(dataclasses.replace(WorldConfig(), seed=123))
    per_round: dict[str, list[float]] = {name: [] for name in paths}
    try:
        for _ in range(rounds):
            for name, agent in agents.items():
                before, began = agent.learner.global_step, time.perf_counter()
                for _ in range(episodes):
                    run_episode(worlds[name], agent)
                per_round[name].append(1e6 * (time.perf_counter() - began) / (agent.learner.global_step - before))
    finally:
        for world in worlds.values():
            world.close()
    medians = {name: float(statistics.median(values)) for name, values in per_round.items()}
    if "reduced_scratch" not in per_round:
        return medians
    ratios = [a / b for a, b in zip(per_round["reduced_scratch"], per_round["full"], strict=True)]
    return {**medians, "ratio_reduced_scratch_over_full": float(np.median(ratios))}


def run(quick: bool, out: Path, design: str | None = None) -> dict[str, Any]:
    """Every run of the protocol on two workers (``design``: only the full learner and that design's runs), then
    the side-by-side step timing; metrics and data."""
    from fuzzy_q_ros.navigation.defaults import DEFAULT_STEPS
    from fuzzy_q_ros.navigation.designs import DESIGNS, RECIPES, full_consequents

    steps = QUICK["steps"] if quick else {"full": DEFAULT_STEPS, "reduced_scratch": RECIPES["default"].steps,
                                          "dense": RECIPES["dense"].steps}
    episodes, rounds, step_episodes = ((QUICK["episodes"], QUICK["rounds"], QUICK["step_episodes"]) if quick
                                       else (EPISODES, 5, STEP_EPISODES))
    selected = [(run, learner, name) for run, learner, name in RUNS if run == "full" or design in (None, name)]
    seeds = SEEDS[:1] if quick else SEEDS
    jobs = [Job(run, learner, name, seed, steps[run], episodes, checkpoint_path(out, learner, name, seed))
            for seed in seeds for run, learner, name in selected]
    runs: dict[str, dict[str, dict]] = {run: {} for run, _, _ in selected}
    with ProcessPoolExecutor(max_workers=2, max_tasks_per_child=1) as pool:
        futures = [(job, pool.submit(_train_and_evaluate, job)) for job in jobs]
        for job, future in futures:
            runs[job.run][str(job.seed)] = future.result()
    with ProcessPoolExecutor(max_workers=1, max_tasks_per_child=1) as pool:
        step_us = pool.submit(_side_by_side, {job.run: job.path for job in jobs if job.seed == SEEDS[0]},
                              rounds, step_episodes).result()

    def mean(learner: str, key: str, layout: str | None = None) -> float:
        values = [run_data[key] if layout is None else run_data[key][layout] for run_data in runs[learner].values()]
        return float(statistics.fmean(values))

    def spread(learner: str, layout: str) -> float:
        return float(statistics.pstdev(run_data["success"][layout] for run_data in runs[learner].values()))

    metrics: dict[str, float] = {f"full_success_{layout}": mean("full", "success", layout) for layout in LAYOUTS}
    metrics["step_us_full_side_by_side"] = step_us["full"]
    if "reduced_scratch" in runs:
        metrics.update({
            "success_reduced_scratch": mean("reduced_scratch", "success", "random6"),
            "params_reduced_scratch": mean("reduced_scratch", "params"),
            "step_us_reduced_scratch": step_us["reduced_scratch"],
            "step_ratio_reduced_scratch_over_full": step_us["ratio_reduced_scratch_over_full"],
            "scratch_minus_full_points": 100.0 * (mean("reduced_scratch", "success", "random6")
                                                  - mean("full", "success", "random6")),
        })
    if "dense" in runs:
        metrics.update({
            "dense_full_equivalent_params": float(full_consequents(DESIGNS["dense"])),
            "dense_params": mean("dense", "params"),
            "dense_peak_rss_mb": max(run_data["peak_rss_mb"] for run_data in runs["dense"].values()),
            "dense_step_us": step_us["dense"],
            **{f"dense_success_{layout}": mean("dense", "success", layout) for layout in LAYOUTS},
        })
    data = {"seeds": list(seeds), "eval_seed_first": EVAL_FIRST, "eval_episodes": episodes, "steps": steps,
            "layouts": LAYOUTS, "runs": runs, "step_us": step_us,
            "success_spread": {learner: {layout: spread(learner, layout) for layout in LAYOUTS} for learner in runs}}
    return {"metrics": metrics, "data": data}

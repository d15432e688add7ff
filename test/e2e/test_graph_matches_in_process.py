"""The graph and the in-process trainer build the same learner from the same options: ``fuzzy_q train`` through the
three-node graph and :func:`fuzzy_q_ros.navigation.training.train` in this process, from one seed and step budget,
end with the same rule base, for every form (full, reduced, reduced from scratch with fixed ranks and with growth).
The learner node takes its form's recipe itself (:func:`fuzzy_q_ros.navigation.lifecycle.form_recipe`), so a
recipe applied by one path and not the other shows here as different rule bases.

The graph's LaserScans carry float32 (the ranges, the goal's bearing and distance) where the in-process world hands
over float64, and the reduced forms' smooth Q̃ has near-ties a rounding can flip; so the in-process side here sees
what the messages carry (its world's observations rounded to float32, :func:`as_messages_carry`) and uses one BLAS
thread as the learner node does (the sums of a product depend on how it is split), and the two rule bases must then
be equal entry for entry."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")

from fuzzy_q_ros.core.checkpoint import load_learner, save_learner
from fuzzy_q_ros.navigation.training import TrainConfig, train
from sim_node.world import World, WorldObservation

pytestmark = pytest.mark.slow
STEPS = 1500
SEED = 11
FORMS = {
    "full": ("full", {}),
    "reduced": ("reduced", {}),
    "scratch": ("reduced_adaptive", {}),
    "scratch_growing": ("reduced_adaptive", {"growth_threshold": 0.02}),
}
"""Test id -> (rule base, learner parameters given to both paths)."""


def as_messages_carry(observation: WorldObservation) -> WorldObservation:
    """``observation`` as the LaserScans of ``/scan`` and ``/goal`` carry it: ranges, goal bearing and distance in
    float32."""
    return observation._replace(ranges=observation.ranges.astype(np.float32).astype(np.float64),
                                goal_bearing=float(np.float32(observation.goal_bearing)),
                                goal_distance=float(np.float32(observation.goal_distance)))


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as stored:
        return {name: stored[name] for name in stored.files if name != "_meta"}


@pytest.mark.timeout(300)
@pytest.mark.parametrize("form", sorted(FORMS))
def test_graph_and_in_process_training_learn_the_same_rule_base(
        form: str, tmp_path: Path, fuzzy_q: Callable[..., subprocess.CompletedProcess[str]],
        monkeypatch: pytest.MonkeyPatch) -> None:
    rule_base, parameters = FORMS[form]
    options = [f"--{name.replace('_', '-')}={value}" for name, value in parameters.items()]
    done = fuzzy_q("train", "--out", tmp_path / "graph", "--steps", str(STEPS), "--seed", str(SEED), "--rule-base",
                   rule_base, *options, "--eval-episodes", "0", "--max-minutes", "0", "--json", timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout)
    graph = load_learner(tmp_path / "graph" / "checkpoint.npz")

    observe = World._observe
    monkeypatch.setattr(World, "_observe", lambda world: as_messages_carry(observe(world)))
    with threadpool_limits(limits=1, user_api="blas"):
        local = train(TrainConfig(steps=STEPS, seed=SEED, rule_base=rule_base, parameters=parameters)).learner
    save_learner(tmp_path / "local.npz", local)

    assert (graph.global_step, graph.episode) == (local.global_step, local.episode) == (
        summary["totals"]["steps"], summary["totals"]["episodes"])
    assert graph.config == local.config, "the same hyper-parameters, the form's recipe on both paths"
    assert type(graph.value_function) is type(local.value_function)
    assert getattr(graph.value_function, "ranks", None) == getattr(local.value_function, "ranks", None)
    ours, theirs = _arrays(tmp_path / "graph" / "checkpoint.npz"), _arrays(tmp_path / "local.npz")
    assert sorted(ours) == sorted(theirs)
    differ = sorted(name for name in ours if not np.array_equal(ours[name], theirs[name]))
    assert differ == [], f"arrays that differ: {differ}"

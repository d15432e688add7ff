"""learner_node with ``rule_base: reduced_adaptive`` over real DDS with sim_node: the full rule base learns for an
initial phase, is reduced by HOSVD, keeps learning in the reduced form, grows ranks (each change published and
counted), refines the partition where the residual is largest, and checkpoints the reduced-learning rule base."""

from __future__ import annotations

import pytest

from fuzzy_q_ros.core.checkpoint import load_learner
from fuzzy_q_ros.navigation.state import StateDesign
from fuzzy_q_ros.reduced_learning.learning import ReducedValueFunction


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_learner_node_trains_rank_adaptive_end_to_end(tmp_path):
    pytest.importorskip("rclpy", reason="rclpy is not installed: install the `ros` extra")
    from fuzzy_q_ros.orchestration.graph_run import run_graph

    checkpoint = tmp_path / "adaptive.npz"
    parameters = {
        "sim_node": {"mode": "lockstep", "seed": 5},
        "learner_node": {"mode": "train", "rule_base": "reduced_adaptive", "seed": 5,
                         "checkpoint_out": str(checkpoint), "max_episodes": 30, "reduce_after_steps": 150,
                         "growth_threshold": 0.01, "refine_every_episodes": 4, "reduce_every_episodes": 0,
                         "step_size_schedule": "constant", "max_parameters": 250_000},
    }
    record, _ = run_graph(tmp_path, parameters)
    counters = record.counters["learner_node"]
    assert counters["budget_reached"] == 1
    assert counters["rank changes"] >= 2, counters
    assert counters["reductions"] >= counters["rank changes"]
    assert counters.get("refinements", 0) >= 1, counters
    learner = load_learner(checkpoint)
    value_function = learner.value_function
    assert isinstance(value_function, ReducedValueFunction)
    assert value_function.growths and value_function.growth_threshold == 0.01
    assert value_function.max_parameters == 250_000
    assert value_function.stored_parameters < StateDesign().rule_base().stored_parameters / 5
    sizes = [p.size for p in value_function.partitions]
    default = [p.size for p in StateDesign().partitions()]
    assert sum(sizes) - sum(default) == counters["refinements"]
    assert learner.global_step == counters["transitions"]

"""The navigation state design: sector clearances against a brute-force oracle, goal-relative invariance, memory,
commands and validation."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.navigation.evaluation import design_of
from fuzzy_q_ros.navigation.state import StateBuilder, StateDesign, sector_clearances, wrap

K = 16
ANGLES = -math.pi + 2 * math.pi * np.arange(K) / K
ranges_strategy = st.lists(st.floats(0.0, 4.0), min_size=K, max_size=K).map(np.array)
Oracle = Callable[[np.ndarray, np.ndarray, float, int, float], list[float]]


@settings(max_examples=100, deadline=None)
@given(ranges=ranges_strategy, data=st.data(), sectors=st.sampled_from([4, 8]))
def test_sector_clearances_match_the_oracle(bearings: st.SearchStrategy[float], sector_oracle: Oracle,
                                            ranges: np.ndarray, data: st.DataObject, sectors: int) -> None:
    bearing = data.draw(bearings, label="bearing")
    got = sector_clearances(ranges, ANGLES, bearing, sectors, 0.2)
    np.testing.assert_allclose(got, sector_oracle(ranges, ANGLES, bearing, sectors, 0.2), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(ranges=ranges_strategy, data=st.data(), shift=st.integers(0, K - 1))
def test_state_is_goal_relative(bearings: st.SearchStrategy[float], ranges: np.ndarray, data: st.DataObject,
                                shift: int) -> None:
    """Turning the whole scene by whole rays (rays and goal together) leaves the state unchanged."""
    bearing = data.draw(bearings, label="bearing")
    design = StateDesign()
    delta = 2 * math.pi * shift / K
    a = StateBuilder(design).state(ranges, ANGLES, bearing, 2.0)
    b = StateBuilder(design).state(np.roll(ranges, shift), ANGLES, float(wrap(bearing + delta)), 2.0)
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_a_near_obstacle_shows_in_the_sector_that_faces_it() -> None:
    ranges = np.full(K, 4.0)
    ranges[K // 2] = 0.5
    bearing = float(ANGLES[K // 2 + 4])
    state = StateBuilder(StateDesign()).state(ranges, ANGLES, bearing, 1.5)
    assert state[6] == pytest.approx(0.3)
    assert np.all(np.delete(state[:8], 6) == pytest.approx(3.8))
    assert state[8] == 1.5


@given(data=st.data(), action=st.integers(0, 15))
def test_memory_is_previous_heading_relative_to_the_goal(bearings: st.SearchStrategy[float], data: st.DataObject,
                                                         action: int) -> None:
    first, second = data.draw(bearings, label="first"), data.draw(bearings, label="second")
    design = StateDesign()
    builder = StateBuilder(design)
    ranges = np.full(K, 4.0)
    assert builder.state(ranges, ANGLES, first, 2.0)[-1] == 0.0
    vx, vy, wz = builder.command(action, first)
    heading = first + design.action_angles[action]
    assert (vx, vy, wz) == pytest.approx((2.5 * math.cos(heading), 2.5 * math.sin(heading), 0.0))
    memory = builder.state(ranges, ANGLES, second, 2.0)[-1]
    assert math.cos(memory) == pytest.approx(math.cos(heading - second), abs=1e-9)
    assert math.sin(memory) == pytest.approx(math.sin(heading - second), abs=1e-9)
    assert -math.pi <= memory < math.pi
    builder.reset()
    assert builder.state(ranges, ANGLES, second, 2.0)[-1] == 0.0


def test_straight_heads_for_the_goal() -> None:
    vx, vy, _ = StateBuilder(StateDesign()).straight(0.7)
    assert math.atan2(vy, vx) == pytest.approx(0.7)
    assert math.hypot(vx, vy) == pytest.approx(2.5)


def test_rule_base_shape_and_design_round_trip() -> None:
    design = StateDesign()
    rule_base = design.rule_base()
    assert rule_base.q.shape == (3,) * 8 + (4, 5, 16)
    assert design_of(rule_base) == design
    memoryless = StateDesign(memory=False, sectors=4, actions=8)
    assert memoryless.rule_base().q.shape == (3,) * 4 + (4, 8)
    assert design_of(memoryless.rule_base()) == memoryless
    assert not design.matches(memoryless.rule_base())


@pytest.mark.parametrize(
    ("field", "value"),
    [("sectors", 0), ("actions", 1), ("clearance_centres", (1.0, 0.5)), ("distance_centres", (0.0,)),
     ("robot_radius", -0.1), ("max_speed", math.nan), ("memory", 1)],
)
def test_bad_design_names_the_field(field: str, value: object) -> None:
    with pytest.raises(FuzzyQError, match=field):
        StateDesign(**{field: value})

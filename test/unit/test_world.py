"""The pybullet navigation world (paper §3.3): rays against analytic distances, collision, goal, reward, seeds."""

from __future__ import annotations

import hashlib
import math
from collections import deque

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.task import LAYOUTS, MIXED_LAYOUTS, MIXED_OBSTACLES, ROBOTS
from sim_node.layouts import CLUTTERED_COUNT, CLUTTERED_SIZE_MAX, Layout, Obstacle, episode_layout
from sim_node.world import World, WorldConfig
from sim_node.world_config import ROBOT_PRESETS, robot_world

RAY_TOLERANCE = 1e-6


def analytic_ranges(layout: Layout, x: float, y: float, angles: np.ndarray, ray_range: float) -> np.ndarray:
    """Independent ray tracer: distance to the first circle or wall along each world-frame angle (inf: none)."""
    out = np.full(len(angles), np.inf)
    half = layout.arena_size / 2.0
    for i, angle in enumerate(angles):
        ux, uy = math.cos(angle), math.sin(angle)
        best = min(
            (half - x) / ux if ux > 1e-12 else math.inf,
            (-half - x) / ux if ux < -1e-12 else math.inf,
            (half - y) / uy if uy > 1e-12 else math.inf,
            (-half - y) / uy if uy < -1e-12 else math.inf,
        )
        for o in layout.obstacles:
            assert o.kind == "cylinder"
            fx, fy = x - o.x, y - o.y
            b = fx * ux + fy * uy
            disc = b * b - (fx * fx + fy * fy - o.half_extents[0] ** 2)
            if disc >= 0.0 and -b - math.sqrt(disc) > 0.0:
                best = min(best, -b - math.sqrt(disc))
        out[i] = best if best <= ray_range else np.inf
    return out


def explicit(obstacles=(), start=(0.0, 0.0, 0.0), goal=(-3.0, 3.0), **config) -> World:
    config.setdefault("ray_range", 5.0)
    return World(WorldConfig(**config), Layout(8.0, tuple(obstacles), start, goal))


def test_rays_match_known_layout_for_boxes_cylinders_walls_and_heading() -> None:
    obstacles = [Obstacle("cylinder", 2.0, 0.0, (0.5, 0.5)), Obstacle("box", 0.0, -2.0, (0.4, 0.3))]
    with explicit(obstacles, num_rays=4) as world:
        obs = world.reset(0)
        # robot-frame angles -pi, -pi/2, 0, pi/2 = world -x (wall), -y (box face at y=-1.7), +x (cylinder), +y (wall)
        np.testing.assert_allclose(obs.ranges, [4.0, 1.7, 1.5, 4.0], atol=RAY_TOLERANCE)
        assert obs.hits.all()
        np.testing.assert_allclose(obs.angles, [-math.pi, -math.pi / 2, 0.0, math.pi / 2])
    with explicit(obstacles, start=(0.0, 0.0, math.pi / 2), num_rays=4) as world:
        obs = world.reset(0)
        # heading +y: robot -pi/2 points to world +x (cylinder), 0 to +y (wall), -pi to -y (box)
        np.testing.assert_allclose(obs.ranges, [1.7, 1.5, 4.0, 4.0], atol=RAY_TOLERANCE)


def test_rotated_box_corner_and_out_of_range() -> None:
    diamond = Obstacle("box", 0.0, 2.0, (0.5, 0.5), yaw=math.pi / 4)
    with explicit([diamond], num_rays=4, ray_range=3.0) as world:
        obs = world.reset(0)
        # Bullet rounds box edges by its collision margin: a corner hit is within 1 mm, faces are exact
        assert obs.ranges[3] == pytest.approx(2.0 - 0.5 * math.sqrt(2.0), abs=1e-3)
        assert not obs.hits[0] and obs.ranges[0] == 3.0 and obs.scan_ranges[0] == math.inf
        assert obs.scan_ranges[3] == obs.ranges[3]


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-3.0, 3.0), y=st.floats(-3.0, 3.0), yaw=st.floats(-math.pi, math.pi),
    cx=st.floats(-3.0, 3.0), cy=st.floats(-3.0, 3.0), r=st.floats(0.3, 0.7),
)
def test_rays_match_a_ray_tracer(*, x: float, y: float, yaw: float, cx: float, cy: float, r: float) -> None:
    assume(math.hypot(x - cx, y - cy) >= r + 0.25)
    layout = Layout(8.0, (Obstacle("cylinder", cx, cy, (r, r)),), (x, y, yaw), (3.5, 3.5))
    with World(WorldConfig(num_rays=16, ray_range=3.7), layout) as world:
        obs = world.reset(0)
        world_angles = obs.angles + yaw
        expected = analytic_ranges(layout, x, y, world_angles, 3.7)
        # Bullet's convex ray cast: within 5 mm (median 3e-5 m), except rays grazing within 1 cm of a tangent
        miss = np.abs((x - cx) * np.sin(world_angles) - (y - cy) * np.cos(world_angles)) - r
        clear = (np.abs(miss) > 0.01) & ~np.isclose(expected, 3.7, atol=0.01)  # and not at the range limit
        np.testing.assert_allclose(obs.scan_ranges[clear], expected[clear], atol=5e-3)
        assert clear.sum() >= 8


def test_collision_stops_robot_before_the_obstacle() -> None:
    with explicit([Obstacle("cylinder", 1.0, 0.0, (0.3, 0.3))], start=(0.1, 0.0, 0.0)) as world:
        world.reset(0)
        _, reward, terminated, _, info = world.step((2.5, 0.0))
        assert info["outcome"] == "running" and not terminated
        _, reward, terminated, truncated, info = world.step((2.5, 0.0))
        assert info["outcome"] == "collision" and terminated and not truncated and reward == -1.0
        assert 0.35 < info["position"][0] < 0.5, "the robot stops at the last collision-free sample"
        with pytest.raises(FuzzyQError, match="reset"):
            world.step((0.0, 0.0))


def test_collision_between_the_end_points_is_not_tunnelled() -> None:
    # a box corner at (0.125, 0.19) reaches into the middle of the 0.25 m sweep, both end discs stay clear of it
    corner = Obstacle("box", 0.125, 0.19 + 0.3 * math.sqrt(2.0), (0.3, 0.3), yaw=math.pi / 4)
    assert corner.distance(0.0, 0.0) > 0.2 and corner.distance(0.25, 0.0) > 0.2 and corner.distance(0.125, 0.0) < 0.2
    with explicit([corner]) as world:
        world.reset(0)
        assert world.step((2.5, 0.0))[4]["outcome"] == "collision"


def test_goal_reached_even_when_the_step_passes_over_it() -> None:
    # end points 0.316 m from the goal, the path passes 0.29 m from it (goal radius 0.3)
    with explicit(goal=(0.375, 0.29)) as world:
        world.reset(0)
        _, reward, terminated, _, info = world.step((2.5, 0.0))
        assert info["outcome"] == "running"
        _, reward, terminated, _, info = world.step((2.5, 0.0))
        assert info["outcome"] == "goal" and terminated and reward == 1.0


def test_shaping_reward_clamping_goal_vector_and_timeout() -> None:
    with explicit(start=(0.0, 0.0, math.pi / 2), goal=(3.0, 0.0), step_limit=3) as world:
        obs = world.reset(0)
        assert obs.goal_bearing == pytest.approx(-math.pi / 2) and obs.goal_distance == pytest.approx(3.0)
        obs, reward, *_, info = world.step((0.0, -10.0))  # robot-frame -y = world +x, clamped to 2.5 m/s
        assert info["clamped"] and info["position"][0] == pytest.approx(0.25)
        assert reward == pytest.approx(0.1 * 0.25 - 0.002)
        assert obs.goal_distance == pytest.approx(2.75)
        world.step((0.0, 0.0, 100.0))
        assert world.yaw == pytest.approx(0.6 * math.pi), "yaw rate clipped to max_yaw_rate = pi"
        *_, terminated, truncated, info = world.step((0.0, 0.0))
        assert truncated and not terminated and info["outcome"] == "timeout"


def test_same_seed_same_episode_bit_for_bit_with_noise() -> None:
    config = WorldConfig(ray_noise_std=0.05)
    actions = np.random.default_rng(3).uniform(-2.5, 2.5, size=(120, 2))

    def rollout(world: World, seed: int) -> list:
        obs = world.reset(seed)
        trace = [*obs]
        for action in actions:
            obs, reward, terminated, truncated, info = world.step(action)
            trace += [*obs, reward, info["outcome"]]
            if terminated or truncated:
                trace += [*world.reset(seed + 1)]
        return trace

    with World(config) as a, World(config) as b:
        first, second = rollout(a, 11), rollout(b, 11)
        other = rollout(a, 12)
    assert len(first) == len(second)
    assert all(np.array_equal(u, v) for u, v in zip(first, second, strict=True))
    assert not np.array_equal(first[0], other[0])


def free_cells_connected(layout: Layout, radius: float, cell: float = 0.04) -> bool:
    """Grid oracle: is the goal reachable from the start (8-connected) through cells ``radius`` from everything?"""
    half = layout.arena_size / 2.0
    n = int(layout.arena_size / cell)
    centres = -half + cell * (np.arange(n) + 0.5)
    gx, gy = np.meshgrid(centres, centres, indexing="ij")
    clearance = half - np.maximum(np.abs(gx), np.abs(gy))
    for o in layout.obstacles:
        c, s = math.cos(o.yaw), math.sin(o.yaw)
        lx, ly = c * (gx - o.x) + s * (gy - o.y), -s * (gx - o.x) + c * (gy - o.y)
        if o.kind == "cylinder":
            distance = np.hypot(lx, ly) - o.half_extents[0]
        else:
            nearest_x = np.clip(lx, -o.half_extents[0], o.half_extents[0])
            nearest_y = np.clip(ly, -o.half_extents[1], o.half_extents[1])
            distance = np.hypot(lx - nearest_x, ly - nearest_y)
        clearance = np.minimum(clearance, distance)
    free = clearance >= radius

    def index(p: tuple[float, ...]) -> tuple[int, int]:
        return int((p[0] + half) / cell), int((p[1] + half) / cell)

    start, goal = index(layout.start), index(layout.goal)
    assert free[start] and free[goal]
    seen, queue = {start}, deque([start])
    while queue:
        i, j = queue.popleft()
        if (i, j) == goal:
            return True
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                nxt = (i + di, j + dj)
                if 0 <= nxt[0] < n and 0 <= nxt[1] < n and free[nxt] and nxt not in seen:
                    seen.add(nxt)
                    queue.append(nxt)
    return False


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32), layout=st.sampled_from(["random", "cluttered", "corridor", "mixed"]),
       robot=st.sampled_from(ROBOTS))
def test_placement_never_blocks_start_or_goal(seed: int, layout: str, robot: str) -> None:
    config = robot_world(robot, layout=layout)
    with World(config) as world:
        world.reset(seed)
        arena = world.layout
        margin = config.robot_radius + config.clearance
        assert arena.free_distance(*arena.start[:2]) >= margin and arena.free_distance(*arena.goal) >= margin
        assert math.dist(arena.start[:2], arena.goal) >= config.min_start_goal_distance
        if not arena.name.startswith("corridor"):
            for i, a in enumerate(arena.obstacles):
                for b in arena.obstacles[i + 1:]:
                    assert math.dist((a.x, a.y), (b.x, b.y)) - a.bounding_radius - b.bounding_radius >= config.min_gap
        assert free_cells_connected(arena, config.robot_radius)
        assert world.step((0.0, 0.0))[4]["outcome"] != "collision"


@pytest.mark.parametrize(
    ("field", "value"),
    [("num_rays", 0), ("max_speed", -1.0), ("layout", "maze"), ("min_gap", 0.3), ("ray_range", math.nan),
     ("step_limit", 2.5), ("random_start_yaw", 1)],
)
def test_invalid_config_names_the_field(field: str, value: object) -> None:
    with pytest.raises(FuzzyQError, match=field):
        WorldConfig(**{field: value})


@pytest.mark.parametrize("velocity", [(math.nan, 0.0), (0.0,), "fast", (1.0, math.inf, 0.0)])
def test_malformed_velocity_is_rejected(velocity: object) -> None:
    with World() as world:
        world.reset(0)
        with pytest.raises(FuzzyQError, match="velocity"):
            world.step(velocity)


def test_impossible_obstacle_count_is_a_user_error() -> None:
    with World(WorldConfig(obstacle_count=60)) as world, pytest.raises(FuzzyQError, match="obstacle_count"):
        world.reset(0)


def test_mixed_draws_its_layouts_per_episode_from_the_seed_and_the_others_are_unchanged() -> None:
    """``mixed``: every episode is one of the mixed layouts (random with 4-10 obstacles, cluttered, corridor), drawn
    from the episode seed: the same seed gives the same worlds, each named by its layout; the other layouts name
    theirs too."""
    def episodes(layout: str, seed: int, count: int) -> list[tuple[str, tuple, tuple, int]]:
        with World(WorldConfig(layout=layout, seed=seed)) as world:
            drawn = []
            for _ in range(count):
                world.reset()
                arena = world.layout
                drawn.append((arena.name, arena.start, arena.goal, len(arena.obstacles)))
            return drawn

    mixed = episodes("mixed", 5, 60)
    assert mixed == episodes("mixed", 5, 60), "the same seed, the same sequence of worlds"
    assert mixed != episodes("mixed", 6, 60)
    kinds = {name.split(":")[0] for name, *_ in mixed}
    assert kinds == set(MIXED_LAYOUTS)
    for name, _, _, count in mixed:
        if name.startswith("random:"):
            assert int(name.split(":")[1]) == count and MIXED_OBSTACLES[0] <= count <= MIXED_OBSTACLES[1]
        elif name == "cluttered":
            assert count == CLUTTERED_COUNT
    assert {name for name, *_ in episodes("cluttered", 5, 3)} == {"cluttered"}
    assert {name for name, *_ in episodes("random", 5, 3)} == {f"random:{WorldConfig().obstacle_count}"}


def layout_digest(layout: Layout) -> str:
    """The first 16 hex digits of the SHA-256 of everything a layout holds, floats by their repr."""
    parts = [layout.name, repr(layout.arena_size), repr(layout.start), repr(layout.goal)]
    parts += [repr((o.kind, o.x, o.y, o.half_extents, o.yaw)) for o in layout.obstacles]
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


WORLDS_BEFORE_SCALING = {
    ("omni", "random"): ["f06f203e99a14cbd", "322a4403fbe0595b", "effd16b6be40e1dd", "0db382b718da128e"],
    ("omni", "empty"): ["d54fa4f32efc4d2c", "83dea0d03d03fcad", "dfd7c3e370978c0b", "547856b2746eb8b3"],
    ("omni", "corridor"): ["b130f1d86bce9ed2", "589a52f9b937ad43", "a6c95348c69d8cb3", "90b66f16336d64ff"],
    ("omni", "cluttered"): ["449c1a5626334f77", "95008a2975d85560", "8e218109fc7194a4", "02dee489f5fe47e0"],
    ("omni", "mixed"): ["ed171071a2a5739e", "ea7c82b8cac6bee4", "ea30abaa7c3318df", "1ddb5db9ad0610ee"],
    ("diff_drive", "random"): ["6fa572e489ed5938", "0319ef51e5cd6477", "181928e82a124f42", "300bfa31797adf4e"],
    ("diff_drive", "empty"): ["480a156ecbb86ca8", "0a4d02732f262941", "7338fbd061a49677", "7451d8a946ae8d23"],
}
"""Digests of the worlds of seeds 0, 1, 7 and 9e6 as the layouts drew them before the named layouts followed the
robot's scale: the omni robot's every layout, and the layouts the diff-drive robot already had."""


@pytest.mark.parametrize(("robot", "layout"), sorted(WORLDS_BEFORE_SCALING))
def test_the_worlds_that_existed_are_drawn_as_before(robot: str, layout: str) -> None:
    config = robot_world(robot, layout=layout)
    drawn = [layout_digest(episode_layout(config, np.random.default_rng(seed))) for seed in (0, 1, 7, 9_000_000)]
    assert drawn == WORLDS_BEFORE_SCALING[robot, layout]


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_every_layout_places_for_every_robot(robot: str, layout: str) -> None:
    """300 seeds of every layout of every robot place, with the layout's gaps and clearances in that robot's scale."""
    config = robot_world(robot, layout=layout)
    margin = config.robot_radius + config.clearance
    for seed in range(300):
        arena = episode_layout(config, np.random.default_rng(seed))
        assert arena.arena_size == config.arena_size
        assert arena.free_distance(*arena.start[:2]) >= margin and arena.free_distance(*arena.goal) >= margin
        if arena.name == "cluttered":
            assert len(arena.obstacles) == CLUTTERED_COUNT
            assert max(max(o.half_extents) for o in arena.obstacles) <= CLUTTERED_SIZE_MAX * config.layout_scale + 0.01
        if arena.name != "corridor":
            for i, a in enumerate(arena.obstacles):
                assert arena.wall_distance(a.x, a.y) - a.bounding_radius >= config.min_gap
                for b in arena.obstacles[i + 1:]:
                    assert math.dist((a.x, a.y), (b.x, b.y)) - a.bounding_radius - b.bounding_radius >= config.min_gap


def test_the_named_layouts_are_the_same_in_robot_radii() -> None:
    """The diff-drive corridor is the omni corridor with every length times the radius ratio (to 2 significant
    figures), and its preset's layout lengths are the omni defaults scaled the same way (hand-computed)."""
    omni, diff = robot_world("omni", layout="corridor"), robot_world("diff_drive", layout="corridor")
    assert diff.layout_scale == pytest.approx(0.525) and omni.layout_scale == 1.0
    walls = {robot: episode_layout(config, np.random.default_rng(3)).obstacles
             for robot, config in (("omni", omni), ("diff_drive", diff))}
    assert [(o.y, o.half_extents) for o in walls["omni"]] == [(-0.9, (2.5, 0.1)), (0.9, (2.5, 0.1))]
    assert [v for o in walls["diff_drive"] for v in (o.y, *o.half_extents)] == pytest.approx(
        [-0.472, 1.3125, 0.052, 0.472, 1.3125, 0.052])
    lengths = {"arena_size": 4.2, "obstacle_size_min": 0.16, "obstacle_size_max": 0.37, "min_gap": 0.26,
               "clearance": 0.16, "min_start_goal_distance": 1.6, "goal_radius": 0.16}
    assert {name: ROBOT_PRESETS["diff_drive"][name] for name in lengths} == lengths

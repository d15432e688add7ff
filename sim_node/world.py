"""The navigation world of paper §3.3 on pybullet (DIRECT mode): an omnidirectional or differential-drive robot among
obstacles.

The robot is a vertical cylinder with idealistic dynamics (:mod:`sim_node.kinematics`): for the omni robot the
commanded planar velocity ``(vx, vy)`` in the robot frame *is* its velocity (clamped to ``max_speed`` in norm) and the
yaw rate is integrated into its heading; the diff_drive robot (unicycle) drives along its heading at ``vx`` and turns
at ``wz``, both clipped to its limits, along an exact arc. It is moved kinematically
(``resetBasePositionAndOrientation``), no dynamics are simulated. Its observation is a set of direction–distance
vectors: ``K`` ray casts (``rayTestBatch``) at fixed robot-frame angles ``-pi + 2 pi i / K`` from
the robot centre, and the goal point as a bearing and a distance in the robot frame.

One step over ``control_period`` seconds:

1. the command is limited and its path over the step computed (:class:`sim_node.kinematics.StepPath`: the omni
   robot's velocity rotated into the world frame with the heading at the start of the step and integrated by
   explicit Euler into a segment; the unicycle's arc);
2. collision: the swept path is sampled every ``sweep_spacing`` metres of its length at most, and at each sample
   the robot's cylinder is tested against the bodies that overlap the swept AABB (pybullet broadphase
   ``getOverlappingObjects``, then exact ``getClosestPoints``). With a 0.2 m robot and 0.1 m spacing an obstacle
   corner can reach at most 6 mm into the swept disc between two samples undetected; a whole obstacle (≥ 0.3 m
   across) can never be jumped. On collision the robot stops at the last collision-free sample;
3. goal: reached when the (collision-free part of the) path passes within ``goal_radius`` of the goal point
   (so a fast robot cannot step over it; the exact segment or arc). A collision on the same step wins;
4. reward (all weights from ``WorldConfig``): ``reward_goal`` on reaching the goal, ``reward_collision`` on a
   collision, otherwise the shaping term ``progress_weight * (d_before - d_after) - step_cost`` with ``d`` the
   distance to the goal (so the timeout step is shaped too). Set both weights to 0 for the paper's pure
   reinforcement signal;
5. goal and collision terminate the episode; reaching ``step_limit`` steps truncates it (outcome ``"timeout"``).

Ranges are Bullet's convex ray casts: exact on flat faces, within about 5 mm on cylinders (spheres, see below) and
rounded box corners (Bullet's collision margin), more for rays within 1 cm of a tangent. An :class:`WorldObservation`
holds the measured distance clipped to ``[0, ray_range]`` and a boolean ``hits`` mask (False: no return within
range, the distance is then ``ray_range``); a return nearer than ``ray_range_min`` reads ``ray_range_min``, and
:attr:`WorldObservation.scan_ranges` gives the REP 117 form (``+inf`` for no return, ``-inf`` for too close) that
``/scan`` carries. Optional Gaussian range noise (``ray_noise_std``) applies to returns only and comes
from the episode's seeded generator.

Determinism: ``reset(seed)`` draws the layout, start, goal and every noise sample from
``numpy.random.default_rng(seed)``, so the same seed and the same commands give the same episode bit for bit.
Several worlds can live in one process: each owns its pybullet client and passes its ``physicsClientId`` to every
call.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.geometry import PlanarPose
from sim_node.kinematics import StepPath, limited
from sim_node.layouts import Layout, episode_layout
from sim_node.world_config import COMMAND_LIMIT, TWO_PI, WorldConfig

RAY_HEIGHT = 0.5
OBSTACLE_HEIGHT = 2.0 * RAY_HEIGHT
ROBOT_HEIGHT = 0.4
WALL_THICKNESS = 0.2
PARKING_DEPTH = -100.0
OUTCOMES = ("running", "goal", "collision", "timeout")


class WorldObservation(NamedTuple):
    """The world's raw observation: what the robot senses after a reset or a step (the task decodes it into a
    ``fuzzy_q_ros.navigation.agent.TaskObservation``).

    Attributes
    ----------
    ranges : (K,) float64, distance along each ray to the first obstacle or wall, clipped to ``[0, ray_range]``
        (``ray_range`` where there is no return).
    hits : (K,) bool, True where the ray returned within ``ray_range``.
    angles : (K,) float64, robot-frame ray angles (rad), ``-pi + 2 pi i / K``.
    goal_bearing : direction of the goal point in the robot frame (rad, in [-pi, pi)).
    goal_distance : distance from the robot centre to the goal point (m).
    pose : (3,) float64, robot ``(x, y, yaw)`` in the world frame (m, m, rad).
    range_min : the lidar's smallest range (m, ``WorldConfig.ray_range_min``); a nearer return reads ``range_min``
        in ``ranges``.
    """

    ranges: np.ndarray
    hits: np.ndarray
    angles: np.ndarray
    goal_bearing: float
    goal_distance: float
    pose: np.ndarray
    range_min: float = 0.0

    @property
    def scan_ranges(self) -> np.ndarray:
        """(K,) ranges in the REP 117 form of ``/scan``: ``+inf`` where there is no return, ``-inf`` where the return
        is at ``range_min`` > 0 (too close to measure)."""
        if self.range_min > 0.0:
            return np.where(self.hits, np.where(self.ranges <= self.range_min, -np.inf, self.ranges), np.inf)
        return np.where(self.hits, self.ranges, np.inf)


def wrap_angle(angle: float) -> float:
    """The angle wrapped into [-pi, pi)."""
    return (angle + math.pi) % TWO_PI - math.pi


class World:
    """One navigation world: a pybullet DIRECT client holding the walls, the obstacles and the robot.

    Parameters
    ----------
    config : the world's settings.
    layout : an explicit layout replacing ``config.layout`` (its arena size must equal ``config.arena_size``); its
        start and goal, when given, are used at every reset, else they are drawn from the episode seed.
    """

    def __init__(self, config: WorldConfig | None = None, layout: Layout | None = None) -> None:
        import pybullet

        self.config = config = config or WorldConfig()
        if layout is not None and layout.arena_size != config.arena_size:
            raise FuzzyQError(
                f"layout arena_size {layout.arena_size} differs from config.arena_size {config.arena_size}"
            )
        self._fixed = layout
        self._pb = pybullet
        self._client = pybullet.connect(pybullet.DIRECT)
        self._seeds = np.random.default_rng(config.seed)
        self._angles = config.ray_angles
        self._angles.setflags(write=False)
        self._ray_from = np.zeros((config.num_rays, 3))
        self._ray_to = np.stack(
            [config.ray_range * np.cos(self._angles), config.ray_range * np.sin(self._angles), self._ray_from[:, 2]],
            axis=1,
        )
        self._robot_shape = self._shape("cylinder", (config.robot_radius, config.robot_radius), ROBOT_HEIGHT)
        self._robot = pybullet.createMultiBody(
            0.0, self._robot_shape, basePosition=(0.0, 0.0, RAY_HEIGHT), physicsClientId=self._client
        )
        pybullet.setCollisionFilterGroupMask(self._robot, -1, 0, 0, physicsClientId=self._client)
        self._build_walls()
        self._unit_shapes = {
            "cylinder": self._pb.createCollisionShape(self._pb.GEOM_SPHERE, radius=1.0, physicsClientId=self._client),
            "box": self._shape("box", (1.0, 1.0), OBSTACLE_HEIGHT),
        }
        self._pool: dict[str, list[int]] = {"cylinder": [], "box": []}
        self._built_obstacles: tuple | None = None
        self.layout: Layout | None = None
        self.episode = -1
        self.episode_seed: int | None = None
        self.step_index = 0
        self._done = True

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        if self._client is not None:
            self._pb.disconnect(physicsClientId=self._client)
            self._client = None

    @property
    def position(self) -> tuple[float, float]:
        """Robot centre ``(x, y)`` in the world frame (m)."""
        return self._x, self._y

    @property
    def yaw(self) -> float:
        """Robot heading in the world frame (rad)."""
        return self._yaw

    @property
    def goal(self) -> tuple[float, float]:
        """Goal point ``(x, y)`` in the world frame (m)."""
        return self._gx, self._gy

    def reset(self, seed: int | None = None) -> WorldObservation:
        """Start a new episode drawn from ``seed`` (or the next seed of ``config.seed``'s sequence).

        Returns the first observation.
        """
        if seed is None:
            seed = int(self._seeds.integers(2**63 - 1))
        elif isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise FuzzyQError(f"seed must be a non-negative int, got {seed!r}")
        self._require_open()
        self._rng = np.random.default_rng(int(seed))
        self.layout = episode_layout(self.config, self._rng, self._fixed)
        self._build_obstacles(self.layout.obstacles)
        self._x, self._y, self._yaw = self.layout.start
        self._gx, self._gy = self.layout.goal
        self._move_robot()
        self.episode += 1
        self.episode_seed = int(seed)
        self.step_index = 0
        self._done = False
        return self._observe()

    def step(self, velocity: object) -> tuple[WorldObservation, float, bool, bool, dict]:
        """Apply ``velocity`` = ``(vx, vy)`` or ``(vx, vy, wz)`` (robot frame, m/s and rad/s) for one control period.

        Returns ``(observation, reward, terminated, truncated, info)``; ``info`` holds ``outcome`` (``running``,
        ``goal``, ``collision`` or ``timeout``), ``position`` and ``goal`` (world ``(x, y)``), ``yaw``, ``step``
        (index within the episode), ``episode`` and ``clamped`` (the command exceeded a limit).
        """
        if self._done:
            raise FuzzyQError("the episode is over (or never started): call reset() before step()")
        vx, vy, wz = checked_velocity(velocity)
        cfg = self.config
        twist = limited(cfg.robot, vx, vy, wz, max_speed=cfg.max_speed, max_yaw_rate=cfg.max_yaw_rate)
        x0, y0 = self._x, self._y
        path = StepPath(PlanarPose(x0, y0, self._yaw), twist, cfg.control_period, cfg.robot == "diff_drive")
        before = math.hypot(self._gx - x0, self._gy - y0)
        fraction = self._free_fraction(path)
        collided = fraction < 1.0
        self._x, self._y, yaw = path.at(fraction)
        self._yaw = wrap_angle(yaw)
        self._move_robot()
        self.step_index += 1
        if collided:
            outcome, reward = "collision", cfg.reward_collision
        elif path.distance_to(self._gx, self._gy) <= cfg.goal_radius:
            outcome, reward = "goal", cfg.reward_goal
        else:
            after = math.hypot(self._gx - self._x, self._gy - self._y)
            reward = cfg.progress_weight * (before - after) - cfg.step_cost
            outcome = "timeout" if self.step_index >= cfg.step_limit else "running"
        terminated = outcome in ("goal", "collision")
        truncated = outcome == "timeout"
        self._done = terminated or truncated
        info = {
            "outcome": outcome,
            "position": (self._x, self._y),
            "yaw": self._yaw,
            "goal": (self._gx, self._gy),
            "step": self.step_index,
            "episode": self.episode,
            "clamped": twist.clamped,
        }
        return self._observe(), float(reward), terminated, truncated, info

    def observe(self) -> WorldObservation:
        """The observation at the current pose (no step)."""
        self._require_open()
        return self._observe()

    def _observe(self) -> WorldObservation:
        """Cast the rays in the robot's frame (``parentObjectUniqueId``: the body carries them, no per-step arrays)."""
        cfg = self.config
        x, y = self._x, self._y
        results = self._pb.rayTestBatch(
            self._ray_from, self._ray_to, parentObjectUniqueId=self._robot, parentLinkIndex=-1,
            physicsClientId=self._client,
        )
        ids, _, fractions, _, _ = zip(*results, strict=True)
        hits = np.array(ids) >= 0
        ranges = np.array(fractions)
        ranges *= cfg.ray_range
        if cfg.ray_noise_std > 0.0:
            ranges += self._rng.normal(0.0, cfg.ray_noise_std, cfg.num_rays) * hits
            np.clip(ranges, 0.0, cfg.ray_range, out=ranges)
        if cfg.ray_range_min > 0.0:
            np.maximum(ranges, cfg.ray_range_min, out=ranges)
        gx, gy = self._gx - x, self._gy - y
        return WorldObservation(
            ranges,
            hits,
            self._angles,
            wrap_angle(math.atan2(gy, gx) - self._yaw),
            math.hypot(gx, gy),
            np.array((x, y, self._yaw)),
            cfg.ray_range_min,
        )

    def _free_fraction(self, path: StepPath) -> float:
        """Fraction of the step's path the robot travels before its first collision along it (1.0: none)."""
        samples = max(1, math.ceil(path.length / self.config.sweep_spacing))
        points = [path.at(i / samples) for i in range(samples + 1)]
        r = self.config.robot_radius + 0.01 + (0.5 * self.config.sweep_spacing if path.unicycle else 0.0)
        pb, client = self._pb, self._client
        xs, ys = [p.x for p in points], [p.y for p in points]
        low = (min(xs) - r, min(ys) - r, RAY_HEIGHT - ROBOT_HEIGHT / 2.0)
        high = (max(xs) + r, max(ys) + r, RAY_HEIGHT + ROBOT_HEIGHT / 2.0)
        overlapping = pb.getOverlappingObjects(low, high, physicsClientId=client)
        if not overlapping:
            return 1.0
        bodies = [body for body, _ in overlapping if body != self._robot]
        if not bodies:
            return 1.0
        for i, point in enumerate(points[1:], start=1):
            where = (point.x, point.y, RAY_HEIGHT)
            for body in bodies:
                contacts = pb.getClosestPoints(
                    -1, body, 0.0, collisionShapeA=self._robot_shape, collisionShapePositionA=where,
                    physicsClientId=client,
                )
                if any(contact[8] <= 0.0 for contact in contacts):
                    return (i - 1) / samples
        return 1.0

    def _move_robot(self) -> None:
        half_yaw = 0.5 * self._yaw
        self._pb.resetBasePositionAndOrientation(
            self._robot, (self._x, self._y, RAY_HEIGHT), (0.0, 0.0, math.sin(half_yaw), math.cos(half_yaw)),
            physicsClientId=self._client,
        )

    def _shape(self, kind: str, half_extents: tuple[float, float], height: float) -> int:
        pb = self._pb
        if kind == "cylinder":
            return pb.createCollisionShape(
                pb.GEOM_CYLINDER, radius=half_extents[0], height=height, physicsClientId=self._client
            )
        return pb.createCollisionShape(
            pb.GEOM_BOX, halfExtents=(*half_extents, height / 2.0), physicsClientId=self._client
        )

    def _add_static(self, shape: int, x: float, y: float, yaw: float) -> int:
        pb = self._pb
        return pb.createMultiBody(
            0.0, shape, basePosition=(x, y, RAY_HEIGHT),
            baseOrientation=pb.getQuaternionFromEuler((0.0, 0.0, yaw)), physicsClientId=self._client,
        )

    def _build_walls(self) -> None:
        half = self.config.arena_size / 2.0
        t = WALL_THICKNESS / 2.0
        shape = self._shape("box", (half + WALL_THICKNESS, t), OBSTACLE_HEIGHT)
        self.walls = tuple(
            (x, y, half + WALL_THICKNESS, t, yaw)
            for x, y, yaw in ((0.0, half + t, 0.0), (0.0, -half - t, 0.0), (half + t, 0.0, math.pi / 2.0),
                              (-half - t, 0.0, math.pi / 2.0))
        )
        """The four walls as ``(x, y, half_x, half_y, yaw)`` boxes (m, rad), their inner faces on the arena border."""
        for x, y, _, _, yaw in self.walls:
            self._add_static(shape, x, y, yaw)

    def _build_obstacles(self, obstacles: tuple) -> None:
        """Place the episode's obstacles, reusing a pool of unit-size bodies.

        Creating a pybullet body is slow and slows with the body count, so each obstacle is a pooled
        unit body rescaled to its size with pybullet's ``unsupportedChangeScaling`` (exact for rays and closest
        points, as ``test_world.py`` checks against analytic distances); bodies not used in this episode are parked
        far below the arena. A vertical cylinder obstacle is a *sphere* of its radius centred at the ray height:
        in the plane of the rays, and for the robot's vertical cylinder centred at that height (whose closest
        approach to a sphere is at the equator), the two are the same shape, and Bullet casts a ray against a
        sphere analytically, much faster than its iterative cast against a cylinder.
        """
        if obstacles == self._built_obstacles:
            return
        pb, client = self._pb, self._client
        used = {"cylinder": 0, "box": 0}
        for o in obstacles:
            pool = self._pool[o.kind]
            if used[o.kind] == len(pool):
                pool.append(self._add_static(self._unit_shapes[o.kind], 0.0, 0.0, 0.0))
            body = pool[used[o.kind]]
            used[o.kind] += 1
            scale = (*o.half_extents, o.half_extents[0] if o.kind == "cylinder" else 1.0)
            pb.unsupportedChangeScaling(body, scale, physicsClientId=client)
            pb.resetBasePositionAndOrientation(
                body, (o.x, o.y, RAY_HEIGHT), pb.getQuaternionFromEuler((0.0, 0.0, o.yaw)),
                physicsClientId=client,
            )
        for kind, pool in self._pool.items():
            for i, body in enumerate(pool[used[kind]:]):
                pb.resetBasePositionAndOrientation(body, (0.0, 0.0, PARKING_DEPTH - 3.0 * i), (0.0, 0.0, 0.0, 1.0),
                                                   physicsClientId=client)
        self._built_obstacles = obstacles

    def _require_open(self) -> None:
        if self._client is None:
            raise FuzzyQError("this World is closed")


class CommandRejectedError(FuzzyQError):
    """A velocity command the world does not take, with the ``reason`` it is counted under (``malformed``,
    ``non_finite`` or ``out_of_range``)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


def checked_velocity(velocity: object) -> tuple[float, float, float]:
    """``(vx, vy, wz)`` from a 2- or 3-sequence of finite numbers each within ``COMMAND_LIMIT`` in magnitude;
    else :class:`CommandRejectedError`."""
    try:
        values = [float(v) for v in velocity]
    except (TypeError, ValueError) as error:
        raise CommandRejectedError(
            "malformed", f"velocity must be a sequence of 2 or 3 numbers (vx, vy[, wz]), got {velocity!r}") from error
    if len(values) not in (2, 3):
        raise CommandRejectedError(
            "malformed", f"velocity must have 2 or 3 components (vx, vy[, wz]), got {len(values)}")
    if not all(map(math.isfinite, values)):
        raise CommandRejectedError("non_finite", f"velocity must be finite, got {values}")
    if max(map(abs, values)) > COMMAND_LIMIT:
        raise CommandRejectedError("out_of_range",
                                   f"velocity components must be within +-{COMMAND_LIMIT}, got {values}")
    return values[0], values[1], values[2] if len(values) == 3 else 0.0


"""Rerun logging of a training run from plain numpy / Python data (no ROS): the monitor node's back end.

Two timelines: ``sim_time`` (a duration, the step's stamp in exact nanoseconds) and ``episode`` (a sequence).
Entity paths (stable; the end-to-end test and README refer to them):

- ``episode/return``, ``episode/length``, ``episode/epsilon`` and ``rates/success``, ``rates/collision``,
  ``rates/timeout`` (rolling, from the learner): :class:`rerun.Scalars`, one point per finished episode;
- ``singular_values/latest/mode<k>``: :class:`rerun.BarChart` of the latest singular values of mode k (paper
  §3.1, Method 1); ``singular_values/history/mode<k>``: :class:`rerun.Scalars`, one series per singular value;
- ``reduction/error_bound`` (paper Remark 2), ``reduction/compression`` (stored_full / stored_reduced),
  ``reduction/stored`` (stored_reduced, the parameters the reduced form holds), ``reduction/ranks/mode<k>`` and
  ``reduction/sets/mode<k>`` (the rank and the antecedent sets of mode k): :class:`rerun.Scalars`, one point per
  report, so rank growth and refinement show over time beside the singular values;
- ``arena/walls`` (static), ``arena/obstacles/cylinders``, ``arena/obstacles/boxes``, ``arena/goal`` (logged at
  each episode's reset on ``sim_time``, so scrubbing back shows that episode's scene); ``arena/robot``,
  ``arena/robot/heading``, ``arena/robot/goal_direction``, ``arena/trail``, ``arena/rays`` (at the steps the
  monitor picks, every ``arena_every_n_steps``).

The module is a little over 400 lines because it is the whole rerun back end in one place: the entity layout
above, the blueprint that opens on it, and the buffered column senders that write it must change together.
"""

from __future__ import annotations

import ipaddress
import math
import socket
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from fuzzy_q_ros.errors import FuzzyQError

APPLICATION_ID = "fuzzy_q_ros"
GOAL_DIRECTION_LENGTH = 0.6
"""Length (m) of the line from the robot towards the goal (shorter when the goal is nearer)."""
SIM_TIME = "sim_time"
EPISODE = "episode"
_CIRCLE = np.stack([np.cos(np.linspace(0, 2 * np.pi, 33)), np.sin(np.linspace(0, 2 * np.pi, 33))], axis=1)
_COLORS = {
    "walls": (90, 90, 90),
    "obstacles": (150, 150, 165),
    "goal": (40, 200, 60),
    "robot": (40, 110, 230),
    "trail": (40, 110, 230, 140),
    "hit": (230, 80, 40),
    "miss": (200, 200, 200, 90),
    "heading": (20, 20, 20),
}
_RGBA = {name: np.array([color + (255,) * (4 - len(color))], dtype=np.uint8) for name, color in _COLORS.items()}
"""The colours as (1, 4) RGBA rows, to tile into columns."""
FRAME_BATCH = 32
"""Robot frames, scenes or episodes buffered before they are sent (at the default decimation, one chunk of robot
frames per 320 steps)."""


class TrailPoint(NamedTuple):
    """One point of the robot trail: the step's stamp (ns) and the robot position (world frame, m)."""

    stamp_ns: int
    x: float
    y: float


class Rays(NamedTuple):
    """A scan to draw from the robot: robot-frame beam ``angles`` (K,) rad, decoded ``ranges`` (K,) m and
    ``returned`` (K,) bool (the beam hit something: drawn red; no return and beams that are not measurements are
    drawn as misses to ``range_max``, ``msg_tools.beams``)."""

    angles: np.ndarray
    ranges: np.ndarray
    returned: np.ndarray


class _Episode(NamedTuple):
    """One finished episode waiting to be sent: its stamp (ns), index and outcome (a text log entry), and the values
    of the series of :data:`EPISODE_SERIES`."""

    stamp_ns: int
    episode: int
    outcome: str
    episode_return: float
    length: float
    epsilon: float
    success_rate: float
    collision_rate: float
    timeout_rate: float


EPISODE_SERIES = {
    "episode/return": "episode_return",
    "episode/length": "length",
    "episode/epsilon": "epsilon",
    "rates/success": "success_rate",
    "rates/collision": "collision_rate",
    "rates/timeout": "timeout_rate",
}
"""Entity path of each per-episode series -> the :class:`_Episode` field it plots."""


@dataclass
class _Scene:
    """One episode's scene waiting to be sent (world frame, m): the outlines of the cylinders ((33, 2) closed
    polylines) and boxes ((5, 2)), the goal position (2,) and radius (m), the layout it was drawn as."""

    stamp_ns: int
    cylinders: list[np.ndarray]
    boxes: list[np.ndarray]
    goal: list[float]
    goal_radius: float
    layout: str = ""


@dataclass
class _Frame:
    """One robot frame waiting to be sent: its stamp, position (2,) and the line strips ((p, 2) arrays) of each
    entity at that step (an empty list: none); ``ray_colors`` (rays, 4) RGBA."""

    stamp_ns: int
    position: list[float]
    heading: list[np.ndarray]
    trail: list[np.ndarray] = field(default_factory=list)
    rays: list[np.ndarray] = field(default_factory=list)
    ray_colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), dtype=np.uint8))
    goal_direction: list[np.ndarray] = field(default_factory=list)


def sim_time_column(stamps_ns: list[int]) -> rr.TimeColumn:
    """The ``sim_time`` index of rows stamped ``stamps_ns`` (exact integer ns)."""
    return rr.TimeColumn(SIM_TIME, duration=np.array(stamps_ns, dtype="timedelta64[ns]"))


def strip_columns(rows: list[list[np.ndarray]], radius: float, colors: np.ndarray) -> rr.ComponentColumnList:
    """Line strips per row (each row a list of (p, 2) strips, possibly empty) as LineStrips2D columns partitioned
    by row; ``colors`` one (1, 4) RGBA row for every strip, or (total strips, 4). Strips of one shape (the rays,
    the headings) go to rerun as one (strips, p, 2) array, its vectorised path (a list costs a conversion each)."""
    strips = [strip for row in rows for strip in row]
    if len(colors) != len(strips):
        colors = np.tile(colors, (len(strips), 1))
    if strips and all(strip.shape == strips[0].shape for strip in strips):
        strips = np.stack(strips)
    return rr.LineStrips2D.columns(strips=strips, radii=np.full(len(strips), radius), colors=colors).partition(
        [len(row) for row in rows])


def whole_run_series(origin: str, name: str, *, legend: bool = True) -> rrb.TimeSeriesView:
    """A time series view that shows the whole run on both timelines: its queries cover every time and its x axis
    opens on all the data (rerun's default axis is a window of a few tens of seconds about the time cursor, which on
    a run of an hour of sim time shows a few episodes)."""
    whole = rrb.TimeRangeBoundary.infinite()
    return rrb.TimeSeriesView(
        origin=origin,
        name=name,
        axis_x=rrb.TimeAxis(view_range=rr.TimeRange(start=whole, end=whole)),
        time_ranges=[rrb.VisibleTimeRange(timeline, start=whole, end=whole) for timeline in (SIM_TIME, EPISODE)],
        plot_legend=None if legend else rrb.PlotLegend(visible=False),
    )


def blueprint(modes: int = 0) -> rrb.Blueprint:
    """The views the recording opens on: the 2-D arena at the time cursor, episode return and rolling rates over the
    whole run, and the singular values per mode (latest as bar charts, ``modes`` of them once known, in a grid of at
    most 4 columns so that each keeps a readable title; and their history over the whole run, beside the ranks per
    mode and the stored parameters over the whole run)."""
    no_legend = rrb.PlotLegend(visible=False)
    bars = [
        rrb.BarChartView(origin=f"singular_values/latest/mode{k}", name=f"σ mode {k}", plot_legend=no_legend)
        for k in range(modes)
    ]
    if not bars:
        bars = [rrb.BarChartView(origin="singular_values/latest", name="singular values (latest)")]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="arena", name="arena"),
            rrb.Vertical(
                whole_run_series("episode/return", "episode return", legend=False),
                whole_run_series("rates", "rolling success / collision / timeout"),
                rrb.Grid(*bars, grid_columns=min(len(bars), 4)),
                rrb.Horizontal(
                    whole_run_series("singular_values/history", "singular values (history)", legend=False),
                    whole_run_series("reduction/ranks", "ranks per mode"),
                    whole_run_series("reduction/stored", "stored parameters", legend=False),
                ),
                row_shares=[1, 1, 2, 1],
            ),
            column_shares=[1, 1],
        ),
        collapse_panels=True,
    )


def _box_outlines(boxes: np.ndarray) -> np.ndarray:
    """(m, 5) boxes ``x, y, half_x, half_y, yaw`` -> (m, 5, 2) closed rectangle outlines in the world frame."""
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]], dtype=np.float64)
    local = corners[None, :, :] * boxes[:, None, 2:4]
    c, s = np.cos(boxes[:, 4])[:, None], np.sin(boxes[:, 4])[:, None]
    x = boxes[:, None, 0] + c * local[..., 0] - s * local[..., 1]
    y = boxes[:, None, 1] + s * local[..., 0] + c * local[..., 1]
    return np.stack([x, y], axis=-1)


def ray_segments(x: float, y: float, yaw: float, angles: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """(K, 2, 2) world-frame segments from the robot centre along each beam (robot-frame ``angles`` rad, K) to
    ``ranges`` m."""
    heading = yaw + angles
    ends = np.stack([x + ranges * np.cos(heading), y + ranges * np.sin(heading)], axis=1)
    starts = np.broadcast_to(np.array([x, y]), ends.shape)
    return np.stack([starts, ends], axis=1)


def bind_ip(address: str) -> str:
    """The IP literal the live server listens on for ``address``: the address itself when it is an IPv4 or IPv6
    literal, else the first address a host name resolves to (rerun takes literals only and dies with a traceback on
    anything else); FuzzyQError with the reason when it is neither."""
    try:
        return str(ipaddress.ip_address(address))
    except ValueError:
        pass
    try:
        resolved = socket.getaddrinfo(address, None, proto=socket.IPPROTO_TCP)
    except (OSError, UnicodeError) as error:
        raise FuzzyQError(f"bind address {address!r} is neither an IPv4/IPv6 address nor a host name that resolves "
                          f"({error})") from None
    return str(resolved[0][4][0])


class Recording:
    """A rerun recording of one run: a ``.rrd`` file and/or a live gRPC server with a web viewer, both bound to
    ``bind`` (127.0.0.1 unless told otherwise; the web viewer is rerun's command line server, since the SDK's own
    listens on every interface). All methods take plain numbers and arrays; none blocks on I/O (rerun batches and writes
    on its own thread)."""

    def __init__(
        self,
        recording_path: Path | str | None,
        *,
        serve: bool = False,
        grpc_port: int = 9876,
        web_port: int = 9090,
        bind: str = "127.0.0.1",
        robot_radius: float = 0.2,
        application_id: str = APPLICATION_ID,
    ) -> None:
        if recording_path is None and not serve:
            raise FuzzyQError("a recording needs a recording_path, a live server, or both")
        if not (math.isfinite(robot_radius) and robot_radius > 0):
            raise FuzzyQError(f"robot_radius must be > 0, got {robot_radius}")
        self.robot_radius = float(robot_radius)
        bind = bind_ip(bind)
        self.stream = rr.RecordingStream(application_id)
        sinks = []
        if recording_path is not None:
            path = Path(recording_path)
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise FuzzyQError(f"recording_path {path}: cannot create its directory ({error.strerror})") from None
            sinks.append(rr.FileSink(path))
        if serve:
            server = rr.GrpcServerSink(bind_ip=bind, port=grpc_port)
            sinks.append(server)
        try:
            self.stream.set_sinks(*sinks, default_blueprint=blueprint())
        except RuntimeError as error:
            raise FuzzyQError(f"the recording cannot start: {error}") from None
        self._viewer: subprocess.Popen | None = None
        if serve:
            self._viewer = subprocess.Popen(
                [sys.executable, "-m", "rerun", "--serve-web", "--bind", bind, "--web-viewer-port", str(web_port),
                 server.uri], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.modes = 0
        self.trail: list[TrailPoint] = []
        self._frames: list[_Frame] = []
        self._scenes: list[_Scene] = []
        self._episodes: list[_Episode] = []
        self._walls: np.ndarray | None = None

    def _time(self, stamp_ns: int, episode: int | None = None) -> None:
        self.stream.set_time(SIM_TIME, duration=np.timedelta64(int(stamp_ns), "ns"))
        if episode is not None:
            self.stream.set_time(EPISODE, sequence=int(episode))

    def log_episode(
        self,
        stamp_ns: int,
        *,
        episode: int,
        outcome: str,
        episode_return: float,
        length: int,
        success_rate: float,
        collision_rate: float,
        timeout_rate: float,
        epsilon: float,
    ) -> None:
        """One finished episode: its return and length, the learner's rolling rates and exploration rate
        (``outcome`` as a text log entry). Buffered like the robot frames (:meth:`send_buffered`)."""
        self._episodes.append(_Episode(
            int(stamp_ns), int(episode), outcome, episode_return=float(episode_return), length=float(length),
            epsilon=float(epsilon), success_rate=float(success_rate), collision_rate=float(collision_rate),
            timeout_rate=float(timeout_rate)))
        if len(self._episodes) >= FRAME_BATCH:
            self._send_episodes()

    def log_singular_values(self, stamp_ns: int, modes: Sequence[np.ndarray], episode: int | None = None) -> None:
        """Singular values of every mode (a list of (r_k,) arrays): latest as bar charts, history as series."""
        self._time(stamp_ns, episode)
        if len(modes) != self.modes:
            self.modes = len(modes)
            self.stream.send_blueprint(blueprint(self.modes))
        for k, values in enumerate(modes):
            self.stream.log(f"singular_values/latest/mode{k}", rr.BarChart(np.asarray(values, dtype=np.float64)))
            self.stream.log(f"singular_values/history/mode{k}", rr.Scalars(np.asarray(values, dtype=np.float64)))

    def log_reduction(
        self,
        stamp_ns: int,
        *,
        error_bound: float,
        stored_full: int,
        stored_reduced: int,
        ranks: Sequence[int],
        sets: Sequence[int],
        episode: int | None = None,
    ) -> None:
        """One reduction report: the error bound (paper Remark 2), the compression ratio of stored parameters, the
        stored parameters of the reduced form, and per mode its rank and antecedent sets (one series per mode)."""
        self._time(stamp_ns, episode)
        self.stream.log("reduction/error_bound", rr.Scalars(error_bound))
        self.stream.log("reduction/compression", rr.Scalars(stored_full / max(stored_reduced, 1)))
        self.stream.log("reduction/stored", rr.Scalars(float(stored_reduced)))
        for k, (rank, size) in enumerate(zip(ranks, sets, strict=True)):
            self.stream.log(f"reduction/ranks/mode{k}", rr.Scalars(float(rank)))
            self.stream.log(f"reduction/sets/mode{k}", rr.Scalars(float(size)))

    def log_arena(
        self,
        stamp_ns: int,
        *,
        cylinders: np.ndarray,
        boxes: np.ndarray,
        walls: np.ndarray,
        goal: np.ndarray,
        goal_radius: float,
        layout: str = "",
    ) -> None:
        """One episode's scene (world frame, m): cylinders (n, 3) ``x, y, r``; boxes and walls (m, 5) ``x, y,
        half_x, half_y, yaw``; goal (2,); the ``layout`` it was drawn as (the goal's label in the arena view, and
        ``arena/layout``, one text entry per episode). Starts a new robot trail. The walls are logged static when
        they change; the rest is buffered like the robot frames (:meth:`send_buffered`)."""
        self.trail = [point for point in self.trail if point.stamp_ns >= stamp_ns]
        if self._walls is None or not np.array_equal(self._walls, walls):
            self._walls = np.array(walls, dtype=np.float64)
            self.stream.log("arena/walls", rr.LineStrips2D(_box_outlines(self._walls), colors=_COLORS["walls"],
                                                           radii=0.03), static=True)
        circles = cylinders[:, None, :2] + cylinders[:, None, 2:3] * _CIRCLE[None]
        self._scenes.append(_Scene(int(stamp_ns), list(circles), list(_box_outlines(boxes)),
                                   [float(goal[0]), float(goal[1])], float(goal_radius), layout))
        if len(self._scenes) >= FRAME_BATCH:
            self._send_scenes()

    def add_trail_point(self, stamp_ns: int, x: float, y: float) -> None:
        """Extend the robot trail of the current episode (drawn at the next :meth:`log_robot`)."""
        self.trail.append(TrailPoint(stamp_ns, x, y))

    def log_robot(
        self,
        stamp_ns: int,
        *,
        x: float,
        y: float,
        yaw: float,
        rays: Rays | None = None,
        goal: tuple[float, float] | None = None,
    ) -> None:
        """The robot pose (world frame), the trail since the episode's reset, the rays of the step's scan when
        given and the direction to the goal when its position is given (world frame, m; a line of at most 0.6 m).

        Frames are buffered and sent as columns, one ``send_columns`` per entity for :data:`FRAME_BATCH` frames
        (several times cheaper than one ``log`` per entity and frame); :meth:`flush` and :meth:`close` send what
        is buffered. A frame without rays or goal shows none at its step."""
        tip = [x + 1.5 * self.robot_radius * math.cos(yaw), y + 1.5 * self.robot_radius * math.sin(yaw)]
        frame = _Frame(int(stamp_ns), [x, y], [np.array([[x, y], tip])])
        if len(self.trail) > 1:
            frame.trail.append(np.array([(point.x, point.y) for point in self.trail]))
        if rays is not None:
            frame.rays = list(ray_segments(x, y, yaw, rays.angles, rays.ranges))
            frame.ray_colors = np.where(rays.returned[:, None], _RGBA["hit"], _RGBA["miss"])
        if goal is not None:
            dx, dy = goal[0] - x, goal[1] - y
            scale = min(1.0, GOAL_DIRECTION_LENGTH / max(math.hypot(dx, dy), 1e-9))
            frame.goal_direction.append(np.array([[x, y], [x + scale * dx, y + scale * dy]]))
        self._frames.append(frame)
        if len(self._frames) >= FRAME_BATCH:
            self._send_frames()

    def _send(self, times: list[rr.TimeColumn], columns: dict[str, rr.ComponentColumnList]) -> None:
        """One ``send_columns`` per entity path, all rows at ``times``."""
        for path, column in columns.items():
            rr.send_columns(path, indexes=times, columns=column, recording=self.stream)

    def _send_frames(self) -> None:
        """The buffered robot frames as one chunk of columns per entity."""
        frames, self._frames = self._frames, []
        if not frames:
            return
        n = len(frames)
        self._send([sim_time_column([f.stamp_ns for f in frames])], {
            "arena/robot": rr.Points2D.columns(positions=[f.position for f in frames],
                                               radii=np.full(n, self.robot_radius),
                                               colors=np.tile(_RGBA["robot"], (n, 1))),
            "arena/robot/heading": strip_columns([f.heading for f in frames], 0.02, _RGBA["heading"]),
            "arena/trail": strip_columns([f.trail for f in frames], 0.02, _RGBA["trail"]),
            "arena/robot/goal_direction": strip_columns([f.goal_direction for f in frames], 0.02, _RGBA["goal"]),
            "arena/rays": strip_columns([f.rays for f in frames], 0.01,
                                        np.concatenate([f.ray_colors for f in frames] + [_RGBA["hit"][:0]])),
        })

    def _send_scenes(self) -> None:
        """The buffered episode scenes as one chunk of columns per entity."""
        scenes, self._scenes = self._scenes, []
        if not scenes:
            return
        self._send([sim_time_column([scene.stamp_ns for scene in scenes])], {
            "arena/obstacles/cylinders": strip_columns([scene.cylinders for scene in scenes], 0.02,
                                                       _RGBA["obstacles"]),
            "arena/obstacles/boxes": strip_columns([scene.boxes for scene in scenes], 0.02, _RGBA["obstacles"]),
            "arena/goal": rr.Points2D.columns(positions=[scene.goal for scene in scenes],
                                              radii=[scene.goal_radius for scene in scenes],
                                              colors=np.tile(_RGBA["goal"], (len(scenes), 1)),
                                              labels=[f"goal ({scene.layout})" if scene.layout else "goal"
                                                      for scene in scenes]),
            "arena/layout": rr.TextLog.columns(text=[scene.layout for scene in scenes]),
        })

    def _send_episodes(self) -> None:
        """The buffered episodes as one chunk per series, on both timelines."""
        episodes, self._episodes = self._episodes, []
        if not episodes:
            return
        columns = {path: rr.Scalars.columns(scalars=np.array([getattr(e, name) for e in episodes]))
                   for path, name in EPISODE_SERIES.items()}
        columns["episode/outcome"] = rr.TextLog.columns(text=[e.outcome for e in episodes])
        self._send([sim_time_column([e.stamp_ns for e in episodes]),
                    rr.TimeColumn(EPISODE, sequence=[e.episode for e in episodes])], columns)

    def send_buffered(self) -> None:
        """Send the buffered robot frames, scenes and episodes to the sinks now (without waiting for them to be
        written); the monitor calls it every second, so a live viewer lags by at most about that."""
        self._send_frames()
        self._send_scenes()
        self._send_episodes()

    def flush(self) -> None:
        """Send everything buffered and write everything logged so far to the sinks (blocking)."""
        self.send_buffered()
        self.stream.flush()

    def close(self) -> None:
        """Flush and close the sinks (the ``.rrd`` gets its footer) and stop the web viewer."""
        self.flush()
        self.stream.disconnect()
        if self._viewer is not None:
            self._viewer.terminate()
            self._viewer.wait(timeout=10)

"""fuzzy_q_ros.recording: a .rrd written through it loads with rerun's own CLI and holds the expected entities."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun.blueprint as rrb

from fuzzy_q_ros.errors import FuzzyQError
from fuzzy_q_ros.recording import EPISODE, SIM_TIME, Rays, Recording, blueprint, ray_segments, strip_columns

RERUN = str(Path(sys.executable).with_name("rerun"))


def rrd_entities(path: Path) -> dict[str, int]:
    """``{entity path: rows}`` of the data chunks in ``path``, as `rerun rrd print` reports them."""
    verify = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run([RERUN, "rrd", "print", str(path)], capture_output=True, text=True, timeout=60)
    assert printed.returncode == 0, printed.stderr
    rows: dict[str, int] = {}
    for match in re.finditer(r"with (\d+) rows .* - (/\S+) - data columns", printed.stdout):
        rows[match[2]] = rows.get(match[2], 0) + int(match[1])
    return rows


def test_recording_reads_back_with_return_series_singular_values_and_arena(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    recording = Recording(path)
    for reset_ns, boxes in ((0, np.array([[-2.0, 1.0, 0.4, 0.3, 0.7]])), (10**9, np.zeros((0, 5)))):
        recording.log_arena(
            reset_ns,
            cylinders=np.array([[1.0, 2.0, 0.5]]),
            boxes=boxes,
            walls=np.array([[0.0, 4.0, 4.0, 0.05, 0.0], [0.0, -4.0, 4.0, 0.05, 0.0]]),
            goal=np.array([3.0, 3.0]),
            goal_radius=0.3,
            layout="cluttered" if reset_ns else "random:6",
        )
    angles = -np.pi + 2 * np.pi / 16 * np.arange(16)
    for step in range(5):
        recording.add_trail_point(step * 10**8, 0.1 * step, 0.0)
        recording.log_robot(
            step * 10**8,
            x=0.1 * step,
            y=0.0,
            yaw=0.0,
            rays=Rays(angles, np.full(16, 2.0), np.arange(16) % 2 == 0),
            goal=(3.0, 3.0),
        )
    for episode in range(7):
        recording.log_episode(
            episode * 10**9,
            episode=episode,
            outcome="goal",
            episode_return=0.1 * episode,
            length=20,
            success_rate=0.5,
            collision_rate=0.25,
            timeout_rate=0.25,
            epsilon=0.1,
        )
    recording.log_singular_values(10**9, [np.array([3.0, 2.0, 1.0]), np.array([5.0, 0.1])], episode=6)
    recording.log_reduction(10**9, error_bound=0.2, stored_full=1000, stored_reduced=80, ranks=(2, 1),
                            sets=(3, 2), episode=6)
    recording.log_reduction(2 * 10**9, error_bound=0.0, stored_full=1200, stored_reduced=90, ranks=(3, 1),
                            sets=(4, 2), episode=7)
    recording.close()
    rows = rrd_entities(path)
    assert rows["/episode/return"] == rows["/episode/length"] == rows["/episode/epsilon"] == 7
    assert rows["/arena/layout"] == 2, "each episode's layout, beside its scene"
    assert rows["/episode/outcome"] == 7
    assert rows["/rates/success"] == rows["/rates/collision"] == rows["/rates/timeout"] == 7
    assert rows["/singular_values/latest/mode0"] == rows["/singular_values/latest/mode1"] == 1
    assert rows["/singular_values/history/mode1"] == 1
    assert rows["/reduction/error_bound"] == rows["/reduction/stored"] == 2
    for k in (0, 1):
        assert rows[f"/reduction/ranks/mode{k}"] == rows[f"/reduction/sets/mode{k}"] == 2, "one point per report"
    assert rows["/arena/walls"] == 1, "unchanged walls are logged (static) once"
    for entity in ("/arena/obstacles/cylinders", "/arena/obstacles/boxes", "/arena/goal"):
        assert rows[entity] == 2, entity
    assert rows["/arena/robot"] == rows["/arena/rays"] == rows["/arena/robot/goal_direction"] == 5
    assert rows["/arena/trail"] == 5, "one row per frame (the first one empty: one point is no trail yet)"


@pytest.mark.parametrize("shapes", [[(2, 2)] * 4, [(2, 2), (5, 2), (2, 2), (3, 2)]])
def test_strip_columns_hold_every_strip_in_its_row(shapes: list[tuple[int, int]]) -> None:
    import rerun as rr

    strips = [np.random.default_rng(len(shape) + k).random(shape) for k, shape in enumerate(shapes)]
    rows = [strips[:3], [], strips[3:]]
    color = np.array([[10, 20, 30, 255]], dtype=np.uint8)
    expected = rr.LineStrips2D.columns(strips=strips, radii=np.full(4, 0.01), colors=np.tile(color, (4, 1)))
    columns = strip_columns(rows, 0.01, color)
    for column, reference in zip(columns, expected.partition([3, 0, 1]), strict=True):
        assert column.as_arrow_array().equals(reference.as_arrow_array())


def test_ray_segments_point_along_the_rotated_beams() -> None:
    segments = ray_segments(1.0, 2.0, np.pi / 2, np.array([0.0, np.pi / 2]), np.array([1.0, 2.0]))
    np.testing.assert_allclose(segments[:, 0], [[1.0, 2.0], [1.0, 2.0]])
    np.testing.assert_allclose(segments[:, 1], [[1.0, 3.0], [-1.0, 2.0]], atol=1e-12)


def boundary_kinds(ranges: pa.StructArray) -> list[tuple[str, str]]:
    """``(start kind, end kind)`` of each time range (``CursorRelative``, ``Absolute`` or ``Infinite``)."""
    def kind(boundaries: pa.UnionArray, row: int) -> str:
        code = boundaries.type_codes[row].as_py()
        return boundaries.type.field(boundaries.type.type_codes.index(code)).name

    return [(kind(ranges.field("start"), row), kind(ranges.field("end"), row)) for row in range(len(ranges))]


def time_series_views(container: rrb.Container) -> list[rrb.TimeSeriesView]:
    """The time series views anywhere under ``container``."""
    views = []
    for item in container.contents:
        if isinstance(item, rrb.Container):
            views += time_series_views(item)
        elif isinstance(item, rrb.TimeSeriesView):
            views.append(item)
    return views


@pytest.mark.parametrize("modes", [0, 11])
def test_every_time_series_opens_on_the_whole_run(modes: int) -> None:
    views = time_series_views(blueprint(modes).root_container)
    assert {view.origin for view in views} == {"episode/return", "rates", "singular_values/history",
                                               "reduction/ranks", "reduction/stored"}
    for view in views:
        axis = view.properties["TimeAxis"].view_range.as_arrow_array()
        assert boundary_kinds(axis) == [("Infinite", "Infinite")], f"{view.origin}: x axis is not the whole run"
        ranges = view.properties["VisibleTimeRanges"].ranges.as_arrow_array()
        assert ranges.field("timeline").to_pylist() == [SIM_TIME, EPISODE]
        assert boundary_kinds(ranges.field("range")) == [("Infinite", "Infinite")] * 2, view.origin


def test_recording_rejects_nowhere_to_write_and_bad_radius(tmp_path: Path) -> None:
    with pytest.raises(FuzzyQError, match="recording_path, a live server"):
        Recording(None)
    with pytest.raises(FuzzyQError, match="robot_radius must be > 0"):
        Recording(tmp_path / "x.rrd", robot_radius=0.0)

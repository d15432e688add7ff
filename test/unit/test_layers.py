"""The layers hold: the library, `fuzzy_q eval`, `fuzzy_q compress` and the in-process trainer run where importing
rclpy (or any ROS message package) raises, and the public API resolves every name it exports."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import fuzzy_q_ros

ROOT = Path(__file__).resolve().parents[2]
NO_ROS = """
import importlib.abc, sys
class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {"rclpy", "rosidl_runtime_py", "sensor_msgs", "geometry_msgs", "std_msgs",
                                  "diagnostic_msgs", "rosgraph_msgs", "visualization_msgs", "msg_tools"}:
            raise ImportError(f"{name} imported where ROS must not be needed")
sys.meta_path.insert(0, NoRos())
"""
CLI = NO_ROS + "import runpy; sys.argv = ['fuzzy_q', *sys.argv[1:]]; runpy.run_module('fuzzy_q_ros.cli', " \
               "run_name='__main__')"


def _without_ros(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=240, cwd=ROOT)


def test_the_guard_refuses_rclpy() -> None:
    done = _without_ros(NO_ROS + "import rclpy")
    assert done.returncode != 0 and "imported where ROS must not be needed" in done.stderr


@pytest.mark.slow
def test_api_example_runs_without_ros() -> None:
    """docs/api.md's example: train in process, reduce by HOSVD, evaluate (its own assertion included)."""
    example = re.search(r"```python\n(.*?)```", (ROOT / "docs" / "api.md").read_text(), re.S).group(1)
    assert len(example.splitlines()) <= 25
    done = _without_ros(NO_ROS + example)
    assert done.returncode == 0, done.stderr
    assert re.search(r"2099520 -> 105162 parameters", done.stdout)
    assert re.search(r"full \d+%, reduced \d+%, straight \d+%", done.stdout)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("no_ros") / "learner.npz"
    code = NO_ROS + (f"import fuzzy_q_ros as fq; r = fq.train(fq.TrainConfig(steps=2000, seed=3)); "
                     f"fq.save_learner({str(path)!r}, r.learner)")
    done = _without_ros(code)
    assert done.returncode == 0, done.stderr
    return path


@pytest.mark.slow
def test_eval_runs_without_ros(checkpoint: Path) -> None:
    done = _without_ros(CLI, "eval", "--checkpoint", str(checkpoint), "--episodes", "3", "--rule-base", "reduced",
                        "--json")
    assert done.returncode == 0, done.stderr
    assert '"episodes": 3' in done.stdout and '"rule_base": "reduced"' in done.stdout


@pytest.mark.slow
def test_compress_runs_without_ros(checkpoint: Path, tmp_path: Path) -> None:
    out = tmp_path / "reduced.npz"
    done = _without_ros(CLI, "compress", "--checkpoint", str(checkpoint), "--ranks", "3,3,3,2,2,2,3,3,3,3,6",
                        "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    assert out.is_file() and '"error_bound"' in done.stdout


def test_every_public_name_resolves_to_the_module_that_defines_it() -> None:
    assert set(fuzzy_q_ros.__all__) == {"FuzzyQError", "__version__", *fuzzy_q_ros._MODULE_OF}
    for name in fuzzy_q_ros.__all__:
        value = getattr(fuzzy_q_ros, name)
        if callable(value) and name != "FuzzyQError":
            assert value.__module__.startswith("fuzzy_q_ros."), name
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        _ = fuzzy_q_ros.not_a_name

"""Fuzzy Q-learning with an HOSVD-compressed rule base (the maths: no rclpy here)."""

from importlib.metadata import PackageNotFoundError, version

from fuzzy_q_ros.errors import FuzzyQError

try:
    __version__ = version("fuzzy_q_ros")
except PackageNotFoundError as error:
    raise ImportError("fuzzy_q_ros is not installed: run `make test` or `pip install -e .`") from error

__all__ = ["FuzzyQError", "__version__"]

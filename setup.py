"""ament_python set-up of fuzzy_q_ros; the version comes from package.xml (the one source of truth)."""

import xml.etree.ElementTree as ET
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "fuzzy_q_ros"
HERE = Path(__file__).resolve().parent
VERSION = ET.parse(HERE / "package.xml").getroot().findtext("version").strip()

ROS_JAZZY = [
    "ros-jazzy-rclpy[fastrtps]==7.1.6",
    "ros-jazzy-std-msgs==5.3.6",
    "ros-jazzy-sensor-msgs==5.3.6",
    "ros-jazzy-geometry-msgs==5.3.6",
    "ros-jazzy-diagnostic-msgs==5.3.6",
    "ros-jazzy-visualization-msgs==5.3.6",
    "ros-jazzy-rosgraph-msgs==2.0.3",
    "ros-jazzy-nav-msgs==5.3.6",
]

BAG = ["rosbags==0.11.*"]
"""`fuzzy_q bag`: rosbag2 bags with MCAP storage, written and read without rosbag2."""
COLCON = ["colcon-core==0.21.*", "colcon-ros==0.5.*", "colcon-python-setup-py==0.2.*",
          "colcon-package-selection==0.2.*", "colcon-recursive-crawl==0.2.*", "catkin_pkg==1.1.*"]
"""`colcon build` of this package in a venv without a ROS install (the install space `ros2 run` reads)."""

SWEEP = ["ray==2.61.*", "tqdm>=4.66"]
"""`fuzzy_q sweep`: trials on a local Ray or a cluster, with a progress bar."""

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*", "sim_node", "sim_node.*", "msg_tools", "msg_tools.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml") + glob("config/*.xml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.py"))),
    ],
    python_requires=">=3.10",
    install_requires=["numpy>=1.26", "scipy>=1.11", "pybullet>=3.2.6", "rerun-sdk==0.41.*", "PyYAML>=6", "psutil>=5.9",
                      "threadpoolctl>=3.1"],
    extras_require={
        "ros": ROS_JAZZY,
        "bag": BAG,
        "colcon": COLCON,
        "sweep": SWEEP,
        "test": ["pytest>=8", "pytest-timeout>=2.3", "hypothesis>=6.100", "ruff>=0.6", "import-linter>=2.1",
                 "tensorly>=0.9", "gymnasium>=1.0", "matplotlib>=3.8", *SWEEP, *BAG, *COLCON],
        "bench": ["matplotlib>=3.8", "tensorly>=0.9", "gymnasium>=1.0", "torch==2.13.0", "stable-baselines3>=2.3"],
    },
    zip_safe=True,
    maintainer="fuzzy_q_ros developers",
    maintainer_email="fuzzy-q-ros@example.org",
    description="Fuzzy Q-learning with an HOSVD-compressed rule base for ROS 2 Jazzy robot navigation",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "fuzzy_q = fuzzy_q_ros.cli.main:main",
            "monitor_node = fuzzy_q_ros.nodes.monitor_node:main",
            "learner_node = fuzzy_q_ros.nodes.learner_node:main",
            "policy_node = fuzzy_q_ros.nodes.policy_node:main",
            "episode_runner = fuzzy_q_ros.nodes.episode_runner:main",
            "sim_node = sim_node.node:main",
        ],
    },
)

"""``ros2 launch fuzzy_q_ros fuzzy_q.launch.py``: sim_node, learner_node and monitor_node with the installed config.

Each node loads ``share/fuzzy_q_ros/config/<node>.yaml``; the launch arguments below override a few parameters
(e.g. ``ros2 launch fuzzy_q_ros fuzzy_q.launch.py seed:=3 layout:=cluttered serve_web_viewer:=true``). Every other
parameter is changed in the YAML files. Without a ROS 2 install, ``fuzzy_q train`` runs the same graph.
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "fuzzy_q_ros"
ARGUMENTS = {
    "seed": ("0", "seed of the world's episodes and of the learner's exploration"),
    "layout": ("random", "world layout: random | cluttered | corridor | empty"),
    "obstacle_count": ("6", "obstacles of the random layout"),
    "recording_path": ("fuzzy_q.rrd", "the .rrd recording the monitor writes ('' for none)"),
    "serve_web_viewer": ("false", "also serve a live rerun web viewer on 127.0.0.1:9090"),
}


def config(node: str) -> PathJoinSubstitution:
    """The installed parameter file of ``node``."""
    return PathJoinSubstitution([FindPackageShare(PACKAGE), "config", f"{node}.yaml"])


def generate_launch_description() -> LaunchDescription:
    """The three nodes of the training graph, each with its YAML file and the launch arguments' overrides."""
    arguments = [DeclareLaunchArgument(name, default_value=value, description=text)
                 for name, (value, text) in ARGUMENTS.items()]
    value = {name: LaunchConfiguration(name) for name in ARGUMENTS}
    overrides = {
        "sim_node": {"seed": value["seed"], "layout": value["layout"], "obstacle_count": value["obstacle_count"]},
        "learner_node": {"seed": value["seed"]},
        "monitor_node": {"recording_path": value["recording_path"], "serve_web_viewer": value["serve_web_viewer"]},
    }
    nodes = [Node(package=PACKAGE, executable=name, name=name, parameters=[config(name), params], output="screen",
                  emulate_tty=True)
             for name, params in overrides.items()]
    return LaunchDescription([*arguments, *nodes])

"""Conversions between ROS messages and numpy, and topic tools that need no ros2cli."""

"""Helpers the tests share: quiet ROS domains, the ros2 CLI, colcon, bag checks and the
world-frame reference stride."""

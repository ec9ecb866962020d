"""Markers the test modules share."""

import importlib.util

import pytest


def needs_rclpy(what: str):
    """Skip a module that starts ROS processes (without importing rclpy itself) where
    rclpy is not installed: "WHAT needs ROS 2 (rclpy)"."""
    return pytest.mark.skipif(
        importlib.util.find_spec("rclpy") is None, reason=f"{what} needs ROS 2 (rclpy)"
    )

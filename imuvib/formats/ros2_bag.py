"""Registry entry for a ROS 2 bag (a directory with metadata.yaml, or its sqlite3 or MCAP storage file); the reader is :mod:`imuvib.formats.ros_bags`."""

from __future__ import annotations

from .ros_bags import entry

__all__ = ["FORMAT", "sniff", "read", "list_streams"]

FORMAT = "ros2-bag"
sniff, read, list_streams = entry("ros2")

"""Registry entry for a ROS 1 bag (content starts with #ROSBAG V2.0); the reader is :mod:`imuvib.formats.ros_bags`."""

from __future__ import annotations

from .ros_bags import entry

__all__ = ["FORMAT", "sniff", "read", "list_streams"]

FORMAT = "ros1-bag"
sniff, read, list_streams = entry("ros1")

"""Registry entry for a plain MCAP file (MCAP magic bytes, no ROS 2 metadata.yaml naming it); the reader is :mod:`imuvib.formats.ros_bags`."""

from __future__ import annotations

from .ros_bags import entry

__all__ = ["FORMAT", "sniff", "read", "list_streams"]

FORMAT = "mcap"
sniff, read, list_streams = entry("mcap")

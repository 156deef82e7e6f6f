"""Test-wide settings: DDS stays on the loopback, each run gets a domain."""

import os

# Set before anything imports rclpy: discovery must never leave the loopback.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", "42")
os.environ.setdefault("MPLBACKEND", "Agg")

"""The rclpy nodes and their ROS helpers (message conversions, parameter tables, shutdown)."""

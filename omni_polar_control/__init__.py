"""omni_polar_control: the pure core and the thin ROS nodes."""

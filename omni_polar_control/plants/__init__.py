"""Plant models: what the simulator and the ``sim`` backend drive (numpy only, no ROS)."""

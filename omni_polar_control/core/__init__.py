"""The control core: kinematics, laws, adaptation, references, odometry (numpy only, no ROS)."""

# The robot's pose in polar coordinates about the configured polar origin,
# expressed in the `odom` frame (REP-105), and its rates.
# phi and theta are unwrapped: continuous, not folded into (-pi, pi].
std_msgs/Header header     # stamp: time of the wheel state it was computed from; frame_id: odom
uint64 cycle               # that wheel state's cycle (0: not from a wheel state)
float64 r                  # [m] distance from the polar origin, >= 0
float64 phi                # [rad] polar angle of the robot's centre, unwrapped
float64 theta              # [rad] heading of base_link in odom, unwrapped
float64 r_dot              # [m/s]
float64 phi_dot            # [rad/s]
float64 theta_dot          # [rad/s]
float64 x                  # [m] Cartesian position in odom (same instant)
float64 y                  # [m]
# The wheel state the pose was computed from, so a controller can step on the pose alone:
# one message on the sample path instead of a pose and a wheel state to pair.
bool has_wheel_state       # false: the two fields below are not set (pair with wheel_states)
float64[3] wheel_velocity  # [rad/s] that wheel state's wheel speeds
uint32 wheel_faults        # its WheelState FAULT_* bits

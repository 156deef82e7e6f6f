# The desired polar pose z_d = [r, phi, theta] and its first two time
# derivatives, as the controller needs them (Eqs. 14, 20, 26).
uint8 KIND_TRACKING = 0
uint8 KIND_PATH_FOLLOWING = 1
uint8 KIND_REGULATION = 2

std_msgs/Header header     # stamp: when it was computed; frame_id: odom
uint8 kind                 # one of KIND_*
float64[3] z_d             # [m, rad, rad]
float64[3] z_d_dot         # [m/s, rad/s, rad/s]
float64[3] z_d_ddot        # [m/s^2, rad/s^2, rad/s^2]
float64 reference_time     # [s] time on the reference's own time base (paused time excluded)
float64 path_parameter     # [rad] phi_d of a path-following reference; NaN otherwise
bool feasible              # false where the reference asks more than the wheels can do
string name                # scenario or curve, e.g. "ellipse-robot" or "r = 0.2 + 0.1*cos(phi)"

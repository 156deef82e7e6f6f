# What the controller did in one cycle, for monitoring and bags.
uint8 STATUS_IDLE = 0        # waiting for inputs: 0 V
uint8 STATUS_RUNNING = 1     # law running
uint8 STATUS_HOLD_ZERO = 2   # an input is missing, stale or invalid: 0 V
uint8 STATUS_ERROR = 3       # the law raised or produced non-finite values: 0 V

uint32 FLAG_VOLTAGE_SATURATED = 1
uint32 FLAG_OMEGA_STAR_LIMITED = 2
uint32 FLAG_SMALL_R_GUARD = 4
uint32 FLAG_ALPHA_PROJECTED = 8
uint32 FLAG_BETA_PROJECTED = 16
uint32 FLAG_SOFT_START = 32
uint32 FLAG_REFERENCE_INFEASIBLE = 64
uint32 FLAG_INPUT_STALE = 128

# Why the status is HOLD_ZERO (NONE otherwise): what took the drives off.
uint8 HOLD_NONE = 0
uint8 HOLD_ESTOP = 1             # the hardware's e-stop is latched
uint8 HOLD_COMMAND_TIMEOUT = 2   # the hardware timed our commands out (0 V applied there)
uint8 HOLD_BACKEND_FAULT = 3     # the hardware latched a fault (backend, frozen counters)
uint8 HOLD_INACTIVE = 4          # the hardware node left its active state
uint8 HOLD_INPUT_STALE = 5       # the reference is missing or stale, or an input was refused
uint8 HOLD_LINK_LOST = 6         # no hardware sample arrived for input_timeout_s

std_msgs/Header header     # stamp: start of the control cycle
string controller          # kinematic | robust | adaptive | cartesian_pi
string preset              # paper | practical
uint8 status               # one of STATUS_*
float64[3] pose_error      # Z_e = z - z_d [m, rad, rad]
float64[3] eta             # T^-1 (omega - omega*) [m/s, rad/s, rad/s]
float64[3] omega_star      # [rad/s] kinematic wheel-speed command
float64[3] voltage         # [V] commanded U (after limits)
string[] estimate_names    # e.g. [alpha_hat, beta_hat]
float64[] estimate_values  # same order; alpha_hat [rad/(s^2 V)], beta_hat [1/s]
uint32 flags               # bit set of FLAG_*
float64 speed_scale        # [0, 1] path-parameter speed the wheels allow
float64 compute_time       # [s] time spent in the law this cycle
uint64 overruns            # cycles that started late by more than one period, since start
uint64 cycle               # cycles since start
uint8 hold_reason          # one of HOLD_* (HOLD_NONE unless status is HOLD_ZERO)
builtin_interfaces/Time pose_stamp  # stamp of the pose this cycle stepped on (zero: none yet)
float64[3] pose            # that pose z = (r, phi, theta) [m, rad, rad] (the reference
                           # rejoins its path there after a hold: trajectory_node)

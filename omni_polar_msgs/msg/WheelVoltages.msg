# Command for the three wheel drives, in model volts (the U of Eq. 11).
# Exactly three finite entries (wheels 1, 2, 3); the hardware node refuses
# any other length, NaN or inf, and applies 0 V instead.
std_msgs/Header header               # stamp: when the command was computed (its age is checked)
float64[] voltage                    # [V], 3 entries
# The wheel_states reading this command answers (its header.stamp and cycle): the
# hardware node applies a sample-triggered command only if it answers a recent reading,
# and measures read -> write latency from it. reading_cycle 0: answers no reading
# (a stop, a command from a tool): applied when it arrives.
builtin_interfaces/Time reading_stamp
uint64 reading_cycle

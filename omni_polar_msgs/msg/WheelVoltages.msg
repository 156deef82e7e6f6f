# Command for the three wheel drives, in model volts (the U of Eq. 11).
# Exactly three finite entries (wheels 1, 2, 3); the hardware node refuses
# any other length, NaN or inf, and applies 0 V instead.
std_msgs/Header header     # stamp: when the command was computed (its age is checked)
float64[] voltage          # [V], 3 entries

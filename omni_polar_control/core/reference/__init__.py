"""References in polar coordinates: what the robot is asked to do.

Modules
-------
curves, expression, expression_parser
    Polar curves ``r = f(φ)`` with exact derivatives; user curves parsed safely.

References
----------
    Tracking, path following and regulation references.
feasibility
    Whether the wheels can follow a reference (rim speeds, Eq. 8).
velocity_reference
    cmd_vel teleop: a twist integrated within speed and acceleration limits.
start_ramp, rejoin
    A start from rest, and rejoining a held reference where the robot stands.
time_base, tick_phase
    The trajectory node's time base (start, pause, hold, rejoin) and its ticks' phase.
received
    The reference as the controller receives it: restarts, the value at a pose's instant.
path_points
    What a viewer draws: the curve as points on it, a polar pose in x, y, the travelled path.
status
    The trajectory node's ``/diagnostics`` status from its time base.
"""

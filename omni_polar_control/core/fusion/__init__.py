"""Ground truth from an external pose (motion capture) fused with the wheel odometry.

The wheel odometry (`core.odometry`) is continuous and drifts; a motion-capture
system sees the true pose of a marker, late and now and then wrong. This
unit keeps the odometry as it is (``odom`` stays continuous, REP-105) and
estimates the ``map -> odom`` correction from the external poses.

Modules
-------
se2
    Poses ``(x, y, theta)`` on SE(2): compose, invert, the relative pose, and
    the Jacobians the filter needs.
mocap
    One external sample made planar (roll, pitch and height checked), the
    marker's offset from ``base_link``, and the ``world -> odom`` alignment
    taken at rest.
filter
    `PoseFusion`: an extended Kalman filter on SE(2) with the odometry's
    increments as its process model, each sample applied at its own stamp, a
    Mahalanobis gate, dropouts that fall back to odometry, and a published
    correction that moves by at most a set step per sample.
"""

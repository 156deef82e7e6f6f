"""The platform law: Eq. 26's polar backstepping on the robot's rigid-body input map.

Modules
-------
law
    `PlatformController`, the default law of the nodes and the simulator.
description
    `PlatformParams`: body, wheels, gearmotors, contact (the robot, not a plant).
model
    `PlatformModel`: the input map the law inverts.
config
    `PlatformLawConfig`: gains, adaptation and observer settings.
backstep, observer, adaptation, integral, speed
    The law's parts: the backstepping step, the wheel-speed observer and delay
    predictor, the physical-parameter adaptation, the pose-error integral and
    the path speed scale.
"""

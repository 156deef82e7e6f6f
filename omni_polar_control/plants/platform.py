"""The platform's physical parameters, as the plants take them.

`PlatformParams` describes the robot (body, wheels, gearmotors, contact), not
a plant: it lives in the core
(`omni_polar_control.core.platform.description`), where the platform
controller takes its nominal platform from it too. The plants import it from
here as before.
"""

from omni_polar_control.core.platform.description import GRAVITY, PlatformParams

__all__ = ["GRAVITY", "PlatformParams"]

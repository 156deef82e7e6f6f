"""The last line of every executable's ``main()``: shut rclpy down, once.

``rclpy.try_shutdown()`` checks ``ok()`` and then shuts the context down, but
rclpy's own SIGINT/SIGTERM handler shuts the same context down from its
thread without taking that lock. When the signal lands while ``main`` is
leaving (seen when a node is stopped during its start), the two race and
``try_shutdown`` raises ``RCLError: rcl_shutdown already called`` — and the
process exits 1 after a clean stop. `try_shutdown` here treats exactly that
as done.
"""

import rclpy


def try_shutdown(context=None):
    """Shut ``context`` (default: the global one) down unless something already did."""
    try:
        rclpy.try_shutdown(context=context)
    except RuntimeError:  # rclpy's RCLError derives from it
        if rclpy.ok(context=context):
            raise  # not the race: the context is still up, so this is a real failure

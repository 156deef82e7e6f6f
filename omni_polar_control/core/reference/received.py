"""The reference as the controller receives it: its restarts, and its value at a pose's instant.

The trajectory node publishes samples stamped on its own cycle; the law must
compare each pose with the reference at the instant that pose was measured,
whatever the phases of the nodes. `ReceivedReference` carries the newest
sample from its stamp to the pose's stamp along its own derivatives
(`references.carry`) and tells the controller when the reference restarted
(its ``t`` went backwards) or switched (its ``name`` changed), after which the
law is reset to the measured pose. (Carried to the cycle's time instead, the
law drove z(t_pose) to z_d(now) and the robot led the reference by
ż_d (now - t_pose): 2 mrad of φ on the demo ellipse.)
"""

from omni_polar_control.core.reference.references import carry
from omni_polar_control.core.types import ReferenceSample, fast_frozen

#: [s] a reference time this far below the last one is a restart (not rounding).
RESTART_TOLERANCE = 1e-6


class ReceivedReference:
    """Restart detection and the carry of the newest reference sample (module doc)."""

    def __init__(self):
        self._key = None  # (name, t) of the sample the last step followed

    def follow(self, item, t):
        """Return ``(sample, restarted)``: the reference ``item`` carried to ``t`` [s].

        Parameters
        ----------
        item : tuple
            ``(stamp [s], (ReferenceSample, name))`` as received; the sample's
            vectors 3 floats each.
        t : float
            The instant [s] (a pose's stamp) to carry it to, on the stamps' clock.

        Returns
        -------
        sample : ReferenceSample
            ``z_d``, ``z_d_dot`` at ``t``; ``t`` of the sample moved by as much.
        restarted : bool
            True on the first call, and when the reference's time went back or
            its name changed since the last call (judged on the published
            time base, not the carried one).
        """
        stamp, (raw, name) = item
        key = self._key
        restarted = key is None or name != key[0] or raw.t < key[1] - RESTART_TOLERANCE
        self._key = (name, raw.t)
        d = t - stamp  # both fresh (the supervisor checked), so a few periods
        z_d, z_d_dot = carry(raw.z_d, raw.z_d_dot, raw.z_d_ddot, d)
        # Without the dataclass's __init__ (fast_frozen): about 3 us on a cold path.
        return fast_frozen(ReferenceSample, t=raw.t + d, z_d=z_d, z_d_dot=z_d_dot,
                           z_d_ddot=raw.z_d_ddot, kind=raw.kind,
                           path_parameter=raw.path_parameter, feasible=raw.feasible), restarted

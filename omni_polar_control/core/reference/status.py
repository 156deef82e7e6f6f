"""What the trajectory node says on ``/diagnostics`` (no ROS).

`reference_health` condenses the time base (`time_base.ReferenceTimeBase`)
into a `omni_polar_control.core.control.health.Health`: OK while it runs,
is paused or waits for its first ``~/start``; WARN while it is HELD (the
controller holds 0 V, or its state is silent: the reference waits for the
robot), naming the controller's last hold reason. The values are the state,
the reference time, the mode (tracking, path following, regulation), the
reference's name, the speed scale followed and the holds waited through.
"""

from omni_polar_control.core.control.health import Health, Level
from omni_polar_control.core.reference.time_base import RunState
from omni_polar_control.core.types import HoldReason

_TEXT = {RunState.IDLE: "waiting for ~/start", RunState.RUNNING: "running",
         RunState.PAUSED: "paused", RunState.HELD: "held"}


def _reason_name(reason):
    try:
        return HoldReason(int(reason)).name.lower()
    except ValueError:
        return str(reason)


def reference_health(base, hold_reason=HoldReason.NONE):
    """Return the `Health` of the reference's time base ``base``.

    Parameters
    ----------
    base : ReferenceTimeBase
        Its ``state``, ``ref_time`` [s], ``name``, ``reference.kind``,
        ``speed_scale``, ``holds``, ``controller_holds`` and ``refused_poses``
        are read.
    hold_reason : HoldReason or int
        The controller's last hold reason (NONE while it drives).

    Returns
    -------
    Health
    """
    kind = getattr(base.reference, "kind", None)
    mode = kind.name.lower() if kind is not None else "unknown"
    values = {"state": base.state.name.lower(), "reference_time_s": f"{base.ref_time:.3f}",
              "mode": mode, "reference": base.name, "speed_scale": f"{base.speed_scale:.3f}",
              "holds": str(base.holds), "controller_holds": str(bool(base.controller_holds)),
              "refused_poses": str(getattr(base, "refused_poses", 0))}
    text = f"{_TEXT[base.state]}: {base.name} at t = {base.ref_time:.3f} s"
    if base.state is RunState.HELD:
        why = _reason_name(hold_reason) if hold_reason else "silent"
        values["hold_reason"] = why
        return Health(Level.WARN, f"{text}: the controller holds 0 V ({why}), the reference "
                      "waits", values)
    return Health(Level.OK, text, values)

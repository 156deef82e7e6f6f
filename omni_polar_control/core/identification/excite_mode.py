"""The controller's excite mode: the supervisor running the excitation instead of a law.

``controller: excite`` runs `excitation.ExcitationController` under the same
supervisor as every law (`omni_polar_control.core.control.supervisor`), so each
watchdog, timeout, refusal and e-stop hold stays in force. What differs:

- no reference is read (none is needed, none is judged stale);
- a step is the excitation's whole step (it has no split ``step_voltage``);
  after a hold it goes on from the same start (its origin and signal clock
  are kept), and a fault gives ERROR and 0 V as a law's does;
- the injected part of each command, answering the same reading, is handed
  on (``injected``) beside the command: the fit's instrument.
"""

from omni_polar_control.core.control.supervisor import ControllerStatus, Supervisor
from omni_polar_control.core.identification.excitation import ExcitationController
from omni_polar_control.core.types import Measurement


class ExciteSupervisor(Supervisor):
    """`Supervisor` of an `ExcitationController` (module doc).

    Parameters
    ----------
    controller : ExcitationController
    injected : callable
        ``injected(t, voltage, reading_stamp, reading_cycle)``: the injected
        wheel voltages [V], shape (3,), of the command just handed on.
    **kwargs
        The `Supervisor`'s other parameters but ``reference`` (there is none).
    """

    def __init__(self, controller, injected, **kwargs):
        if not isinstance(controller, ExcitationController):
            raise TypeError(f"controller must be an ExcitationController, not {controller!r}")
        super().__init__(controller, reference=None, **kwargs)
        self._injected = injected
        self._excited = None  # (ControlOutput, ControllerStatus) of the step in progress

    def _drive(self, now, dt):
        """Step the excitation: no reference; after a hold it goes on from the same start."""
        meas = Measurement(now, self.pose[1], self.wheels[1])
        if not self.running:
            self._restart(meas)
            dt = min(dt, self.period)
        out = self.controller.step(meas, None, dt)
        status = ControllerStatus.RUNNING
        if self.controller.last_fault:
            self._say("fault", f"excitation fault: {self.controller.last_fault}: 0 V", 1.0,
                      error=True)
            status = ControllerStatus.ERROR
        self._excited = (out, status)
        return out.voltage

    def _finish(self):
        done, self._excited = self._excited, None
        return done

    def _answered(self, out, stamp, cycle, t):
        self._injected(t, self.controller.injected, stamp, cycle)

"""The controller's supervisor without ROS: a fake clock, a recording law, recorded outputs.

Each hardware reading steps the law once with ``dt`` from the stamps; stale,
refused or missing inputs and the wheel state's faults hold 0 V with the
right reason; leaving a hold resets the law with one period as its ``dt``;
free-running steps on a timer; the excite mode runs the excitation with no
reference. The enum numbers are the messages' (read from the ``.msg`` files).
"""

import math
import pathlib
import re

import numpy as np
import pytest

from omni_polar_control.core.control.supervisor import (
    ControllerStatus,
    InputLimits,
    Supervisor,
    WheelFault,
)
from omni_polar_control.core.identification.excitation import (
    ExcitationConfig,
    ExcitationController,
)
from omni_polar_control.core.identification.excite_mode import ExciteSupervisor
from omni_polar_control.core.reference.received import ReceivedReference
from omni_polar_control.core.sampling import SyncMode
from omni_polar_control.core.types import ControlOutput, HoldReason, ReferenceKind
from omni_polar_control.core.types import ReferenceSample as Ref

T = 0.01
MSG = pathlib.Path(__file__).resolve().parents[1] / "omni_polar_msgs" / "msg"


class Law:
    """Records (r, dt, reference r) of every step and its resets; answers 1 V."""

    def __init__(self, fault=None):
        self.steps, self.resets, self.frozen, self.fault = [], [], False, fault
        self.last_fault = None

    def reset(self, meas, keep_estimates=False):
        self.resets.append((meas.t, keep_estimates))

    def freeze(self):
        self.frozen = True

    def resume(self):
        self.frozen = False

    def step_voltage(self, meas, ref, dt):
        self.steps.append((meas.z[0], dt, ref.z_d[0]))
        return (1.0, 1.0, 1.0)

    def finish_step(self):
        self.last_fault = self.fault
        z = np.zeros(3)
        return ControlOutput(np.ones(3), z, z, z, {}, 0, 1.0)


class Rig:
    """A supervisor on a clock this test sets; commands and reports recorded."""

    def __init__(self, sync=SyncMode.SAMPLE_TRIGGERED, law=None, excite=False):
        self.now = 100.0
        self.commands, self.reports, self.logs, self.injected = [], [], [], []
        kw = dict(period=T, sync=sync, limits=InputLimits(), clock=lambda: self.now,
                  command=lambda v, c, s, t: self.commands.append((tuple(v), c, s)),
                  report=self.reports.append, warn=self.logs.append,
                  error=lambda text: self.logs.append("error: " + text), timer=lambda: 0.0)
        if excite:
            law = ExcitationController(ExcitationConfig(ramp_s=0.0, duration_s=10.0))
            self.sup = ExciteSupervisor(law, injected=lambda *a: self.injected.append(a), **kw)
        else:
            self.sup = Supervisor(law or Law(), reference=ReceivedReference(), **kw)

    def reference(self, t, r=0.3, name="goal", ref_t=None):
        ref = Ref(t if ref_t is None else ref_t, [r, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0] * 3,
                  ReferenceKind.REGULATION)
        self.sup.on_reference((t, (ref, name)))

    def reading(self, cycle, t, r, faults=0, carried=True):
        """Feed reading ``cycle`` read at ``t``: its pose carrying its wheel state, or both."""
        z, omega = (r, 0.0, 0.0), (0.0, 0.0, 0.0)
        if carried:
            self.sup.on_pose((t, z), (f"stamp{cycle}", cycle), (t, omega), faults)
        else:
            self.sup.on_wheels((t, omega), cycle, faults)
            self.sup.on_pose((t, z), (f"stamp{cycle}", cycle))


def test_each_reading_steps_once_with_dt_from_the_stamps_and_answers_it():
    rig = Rig()
    rig.reference(rig.now)
    t0 = rig.now - 0.05
    rig.reading(1, t0, 0.21, carried=False)
    rig.reading(2, t0 + 0.012, 0.22)
    rig.reading(2, t0 + 0.012, 0.22)  # a duplicate
    rig.reading(3, t0 + 0.020, 0.23, carried=False)
    rig.reading(5, t0 + 0.041, 0.25)  # reading 4 lost: an overrun
    law = rig.sup.controller
    assert [s[0] for s in law.steps] == [0.21, 0.22, 0.23, 0.25]
    assert [s[1] for s in law.steps] == pytest.approx([T, 0.012, 0.008, 0.021], abs=1e-9)
    assert [(c, s) for _, c, s in rig.commands] == [(k, f"stamp{k}") for k in (1, 2, 3, 5)]
    assert rig.sup.overruns == 1 and rig.reports[-1].overruns == 1
    # The reference is carried to each pose's stamp: 0.3 + 0.1 (t_pose - t_ref).
    assert law.steps[-1][2] == pytest.approx(0.3 + 0.1 * (t0 + 0.041 - rig.now))
    assert all(r.status is ControllerStatus.RUNNING for r in rig.reports)


def test_no_sample_for_the_timeout_holds_zero_and_says_the_link_is_lost():
    rig = Rig()
    rig.reference(rig.now)
    rig.reading(1, rig.now, 0.2)
    rig.sup.watchdog()  # a sample just came: quiet
    assert len(rig.commands) == 1
    rig.now += 0.12
    rig.sup.watchdog()
    assert rig.commands[-1] == ((0.0, 0.0, 0.0), 0, None)
    rep = rig.reports[-1]
    assert rep.status is ControllerStatus.HOLD_ZERO and rep.hold is HoldReason.LINK_LOST
    assert rep.out is None and rep.flags is not None
    assert rig.sup.controller.frozen and any("link_lost" in text for text in rig.logs)


@pytest.mark.parametrize("faults, reason", [
    (WheelFault.ESTOP, HoldReason.ESTOP), (WheelFault.BACKEND, HoldReason.BACKEND_FAULT),
    (WheelFault.COUNTER_FROZEN, HoldReason.BACKEND_FAULT),
    (WheelFault.INACTIVE, HoldReason.INACTIVE),
    (WheelFault.COMMAND_TIMEOUT, HoldReason.COMMAND_TIMEOUT)])
def test_the_wheel_state_faults_hold_without_a_step(faults, reason):
    rig = Rig()
    rig.reference(rig.now)
    rig.reading(1, rig.now, 0.2)
    rig.reading(2, rig.now + T, 0.21, faults=int(faults))
    assert len(rig.sup.controller.steps) == 1
    assert rig.commands[-1][0] == (0.0, 0.0, 0.0) and rig.commands[-1][1] == 2
    assert rig.reports[-1].hold is reason and rig.reports[-1].flags is None


def test_leaving_a_hold_resets_the_law_with_one_period():
    rig = Rig()
    rig.reference(rig.now)
    rig.reading(1, rig.now, 0.2)
    rig.reading(2, rig.now + T, 0.2, faults=int(WheelFault.ESTOP))
    rig.now += 0.05
    rig.reference(rig.now)
    rig.reading(7, rig.now, 0.2)  # 6 periods later: dt is one period, the law reset
    law = rig.sup.controller
    assert law.steps[-1][1] == T and len(law.resets) == 2 and not law.frozen
    assert law.resets[-1][1] is True  # estimates kept


def test_a_stop_of_the_process_itself_restarts_the_law_on_fresh_inputs():
    # Stopped 3 s (SIGSTOP): no watchdog ran, so no hold; the first cycle after it may come
    # on a fresh pose with a fresh reference. It must not continue the 3 s old state.
    rig = Rig()
    rig.reference(rig.now)
    rig.reading(1, rig.now, 0.2)
    rig.now += T
    rig.reading(2, rig.now, 0.2)
    law = rig.sup.controller
    assert len(law.resets) == 1
    rig.now += 3.0
    rig.reference(rig.now)
    rig.reading(302, rig.now, 0.25)
    assert len(law.resets) == 2 and law.resets[-1] == (rig.now, True)  # estimates kept
    assert law.steps[-1][1] == pytest.approx(T)  # one period, as after a hold
    assert rig.reports[-1].status is ControllerStatus.RUNNING
    assert any("no cycle for 3.00 s" in text for text in rig.logs)
    # A gap within input_timeout_s (a late sample) is no stop: no reset.
    rig.now += 0.05
    rig.reference(rig.now)
    rig.reading(307, rig.now, 0.25)
    assert len(law.resets) == 2


@pytest.mark.parametrize("named", [256, 512])  # WheelState.FAULT_BOARD_RESET, FAULT_LINK_LOST
def test_a_board_fault_being_mended_holds_then_the_law_restarts(named):
    # The hardware node flags each cycle of a board reset / lost link with BACKEND and
    # the fault's own bit; once they clear the law starts again at the pose (soft start).
    rig = Rig()
    rig.reference(rig.now)
    rig.reading(1, rig.now, 0.2)
    for k in range(2, 6):
        rig.reading(k, rig.now + (k - 1) * T, 0.2, faults=int(WheelFault.BACKEND) | named)
        assert rig.commands[-1][0] == (0.0, 0.0, 0.0)
        assert rig.reports[-1].hold is HoldReason.BACKEND_FAULT
    law = rig.sup.controller
    assert len(law.steps) == 1 and law.frozen
    rig.now += 0.05  # the outage went on without readings the listener saw
    rig.reference(rig.now)
    rig.reading(12, rig.now, 0.2)  # dt: one period, not the hold's
    assert len(law.steps) == 2 and law.steps[-1][1] == pytest.approx(T) and not law.frozen
    assert len(law.resets) == 2 and law.resets[-1][1] is True


def test_a_reference_restart_or_switch_resets_the_law():
    rig = Rig()
    rig.reference(rig.now, ref_t=5.0)
    rig.reading(1, rig.now, 0.2)
    rig.reference(rig.now, ref_t=5.01)
    rig.reading(2, rig.now + T, 0.2)
    assert len(rig.sup.controller.resets) == 1
    rig.reference(rig.now, ref_t=0.0)  # its time went back
    rig.reading(3, rig.now + 2 * T, 0.2)
    rig.reference(rig.now, ref_t=0.01, name="other")
    rig.reading(4, rig.now + 3 * T, 0.2)
    assert len(rig.sup.controller.resets) == 3


def test_refused_or_stale_inputs_give_zero_volts():
    rig = Rig()
    rig.reading(1, rig.now, 0.2)  # no reference yet: input stale, idle on the first cycle
    assert rig.reports[-1].status is ControllerStatus.IDLE
    assert rig.reports[-1].hold is HoldReason.INPUT_STALE
    rig.reference(rig.now)
    rig.reading(2, rig.now + T, 0.2)
    assert rig.reports[-1].status is ControllerStatus.RUNNING
    rig.sup.on_wheels(None)  # refused: 0 V at once, answering nothing
    assert rig.commands[-1] == ((0.0, 0.0, 0.0), 0, None) and rig.sup.refused == 1
    assert rig.reports[-1].hold is HoldReason.LINK_LOST
    # A reference stamped beyond stamp_tolerance_s from its arrival is not taken.
    rig.reference(rig.now - 1.0)
    rig.reading(3, rig.now + 2 * T, 0.2)
    assert rig.reports[-1].hold is HoldReason.INPUT_STALE
    assert any("clock offset" in text for text in rig.logs)


def test_a_law_fault_after_the_voltage_sends_a_stop():
    rig = Rig(law=Law(fault="math domain error"))
    rig.reference(rig.now)
    rig.reading(1, rig.now, 0.2)
    assert rig.commands == [((1.0, 1.0, 1.0), 1, "stamp1"), ((0.0, 0.0, 0.0), 0, None)]
    assert rig.reports[-1].status is ControllerStatus.ERROR
    assert rig.logs == ["error: law fault: math domain error: 0 V"]


def test_free_running_steps_on_the_latest_inputs_at_the_tick():
    rig = Rig(sync=SyncMode.FREE_RUNNING)
    rig.reference(rig.now)
    rig.reading(1, rig.now, 0.2, carried=False)
    assert rig.commands == []  # no step on the sample itself
    rig.sup.tick()
    rig.now += 0.03  # a late tick: an overrun, dt capped at 3 periods
    rig.reference(rig.now)
    rig.reading(2, rig.now, 0.22, carried=False)
    rig.sup.tick()
    assert [s[:2] for s in rig.sup.controller.steps] == [(0.2, T), (0.22, pytest.approx(0.03))]
    assert [c for _, c, _ in rig.commands] == [1, 2] and rig.sup.overruns == 1


def test_excite_runs_without_a_reference_and_hands_on_the_injected_part():
    rig = Rig(excite=True)
    for k in range(1, 4):
        rig.reading(k, rig.now + k * T, 0.0)
    assert all(r.status is ControllerStatus.RUNNING for r in rig.reports)
    assert [c for _, c, _ in rig.commands] == [1, 2, 3]
    assert [a[3] for a in rig.injected] == [1, 2, 3] and len(rig.injected[0][1]) == 3


def _constants(msg, prefix):
    text = (MSG / msg).read_text()
    return {m[1]: int(m[2]) for m in re.finditer(rf"^\w+ {prefix}(\w+) = (\d+)", text, re.M)}


def test_the_enums_carry_the_messages_numbers():
    status = _constants("ControllerState.msg", "STATUS_")
    assert {s.name: s.value for s in ControllerStatus} == status
    faults = _constants("WheelState.msg", "FAULT_")
    assert all(faults[f.name] == f.value for f in WheelFault)
    holds = _constants("ControllerState.msg", "HOLD_")
    assert {h.name: h.value for h in HoldReason} == holds


@pytest.mark.parametrize("ahead", [1e6, 5.0, math.nan])
def test_a_reading_stamped_beyond_the_tolerance_is_refused_and_the_next_real_one_drives(ahead):
    # A pose (with its wheel state) stamped far in the future was taken by the sample
    # clock as its newest reading: every real one after it was "older", and the law held
    # 0 V for good (found by the graph fuzzer, benchmarks/fuzz_runs.py).
    rig = Rig()
    rig.reference(rig.now)
    rig.reading(1, rig.now, 0.2)
    assert rig.reports[-1].status is ControllerStatus.RUNNING
    rig.now += T
    rig.reading(2**64 - 1, rig.now + ahead, 0.9)
    assert rig.commands[-1] == ((0.0, 0.0, 0.0), 0, None)  # 0 V at once, answering nothing
    assert rig.reports[-1].status is ControllerStatus.HOLD_ZERO
    assert [s[0] for s in rig.sup.controller.steps] == [0.2]  # the law never saw it
    rig.now += T
    rig.reading(2, rig.now, 0.21)
    assert rig.reports[-1].status is ControllerStatus.RUNNING, rig.reports[-1]
    assert rig.commands[-1][1:] == (2, "stamp2")
    assert rig.sup.controller.steps[-1][0] == 0.21

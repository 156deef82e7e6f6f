"""The controller's and the trajectory's /diagnostics status, from plain data."""

import math

import numpy as np
import pytest

from omni_polar_control.core.control.health import ControllerHealth, Level, quantiles_ms
from omni_polar_control.core.control.states import ControllerStatus, CycleReport
from omni_polar_control.core.reference.curves import ellipse
from omni_polar_control.core.reference.references import RegulationReference, TrackingReference
from omni_polar_control.core.reference.status import reference_health
from omni_polar_control.core.reference.time_base import ReferenceTimeBase, RunState
from omni_polar_control.core.types import ControlOutput, HoldReason, LimitFlags


def out(flags=LimitFlags.NONE, **estimates):
    z = np.zeros(3)
    return ControlOutput(z, z, z, z, estimates, flags)


def report(cycle, status=ControllerStatus.RUNNING, hold=HoldReason.NONE, law=None,
           compute=0.001, rate=100.0):
    return CycleReport(cycle / rate, status, law, compute, 2, cycle, hold, None, None)


def test_running_is_ok_with_rate_quantiles_and_estimates():
    h = ControllerHealth(100.0)
    assert h.status().level is Level.STALE  # no cycle yet
    assert h.record(report(1, law=out(alpha_hat=31.5)))
    for c in range(2, 101):
        assert not h.record(report(c, law=out(alpha_hat=31.5), compute=0.001 * (c == 100)
                                   + 0.0002))
    first = h.status()
    assert first.level is Level.OK and first.message == "running"
    assert float(first.values["rate_hz_achieved"]) == pytest.approx(100.0)  # since cycle 1
    for c in range(101, 201):
        h.record(report(c, law=out(alpha_hat=31.5)))
    st = h.status()
    v = st.values
    assert float(v["rate_hz_achieved"]) == 100.0  # from the reports' stamps
    assert v["overruns"] == "2" and v["alpha_hat"] == "31.5"
    assert v["estimate_at_bound"] == "False" and v["estimates_at_bound"] == "none"
    assert float(v["compute_max_ms"]) == 1.2 and float(v["compute_p50_ms"]) == 1.0


def test_a_hold_warns_naming_its_reason_and_a_bound_is_named():
    h = ControllerHealth(100.0)
    h.record(report(1, law=out(LimitFlags.BETA_PROJECTED, beta_hat=0.0)))
    st = h.status()
    assert st.level is Level.OK and "beta" in st.message
    assert st.values["estimate_at_bound"] == "True" and st.values["estimates_at_bound"] == "beta"
    assert h.record(report(2, ControllerStatus.HOLD_ZERO, HoldReason.ESTOP))
    assert not h.record(report(52, ControllerStatus.HOLD_ZERO, HoldReason.ESTOP))
    st = h.status()
    assert st.level is Level.WARN and "estop" in st.message
    assert float(st.values["hold_for_s"]) == 0.5 and st.values["holds"] == "1"
    assert h.record(report(53))  # drives again: a change
    assert h.status().level is Level.OK


def test_a_fault_is_an_error_latched_until_the_next_status():
    h = ControllerHealth(100.0)
    h.record(report(1))
    h.record(report(2, ControllerStatus.ERROR))
    h.record(report(3))  # the law drives again before the status is taken
    st = h.status("non-finite voltage")
    assert st.level is Level.ERROR and "non-finite voltage" in st.message
    assert st.values["law_faults"] == "1"
    assert h.status().level is Level.OK


def test_quantiles_nearest_rank():
    q = quantiles_ms([i * 1e-3 for i in range(1, 101)])
    assert q == {"p50_ms": "51.000", "p99_ms": "99.000", "max_ms": "100.000"}
    assert all(math.isnan(float(v)) for v in quantiles_ms([]).values())


def test_the_reference_status_names_state_time_and_mode():
    clock = [0.0]
    base = ReferenceTimeBase(TrackingReference(ellipse(0.2, 0.3)), "ellipse", 0.01,
                             lambda: clock[0], lambda: clock[0], running=False)
    st = reference_health(base)
    assert st.level is Level.OK and st.values["state"] == "idle"
    assert st.values["mode"] == "tracking" and "~/start" in st.message
    base.start()
    for _ in range(50):
        clock[0] += 0.01
        base.tick(clock[0])
    st = reference_health(base)
    assert st.values["state"] == "running" and float(st.values["reference_time_s"]) > 0.3
    base.on_state(None, 1.0, True, int(HoldReason.LINK_LOST))
    assert base.state is RunState.HELD
    st = reference_health(base, HoldReason.LINK_LOST)
    assert st.level is Level.WARN and "link_lost" in st.message
    base.switch(RegulationReference([0.2, 0.0, 1.0]), "goal")
    assert reference_health(base).values["mode"] == "regulation"

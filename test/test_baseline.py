"""Tests of the Cartesian PI baseline (omni_polar_control.core.control.baseline)."""

import math

import numpy as np
import pytest

from omni_polar_control.core import kinematics as km
from omni_polar_control.core.control.baseline import CartesianPIController, cartesian_reference
from omni_polar_control.core.controllers import (
    ControllerConfig,
    ControllerKind,
    Preset,
    make_controller,
)
from omni_polar_control.core.types import LimitFlags, Measurement, ReferenceSample

GEOM = km.Geometry()
PAPER = ControllerConfig.preset(Preset.PAPER)


def meas(z, omega=(0.0, 0.0, 0.0), t=0.0):
    return Measurement(t, np.asarray(z, dtype=float), np.asarray(omega, dtype=float))


def ref(z_d, z_d_dot=(0.0, 0.0, 0.0), t=0.0):
    return ReferenceSample(t, np.asarray(z_d, float), np.asarray(z_d_dot, float), np.zeros(3))


def test_default_gains_are_those_of_equations_md():
    assert (PAPER.pi_kp, PAPER.pi_ki, PAPER.pi_kw, PAPER.pi_kwi) == (7.5, 2.0, 25.0, 10.0)
    ctl = make_controller(ControllerKind.CARTESIAN_PI, PAPER)
    assert isinstance(ctl, CartesianPIController) and ctl.kind is ControllerKind.CARTESIAN_PI


def test_cartesian_reference_derivative():
    def zd(t):
        return np.array([1 + 0.3 * math.sin(t), 0.5 * t, 0.2 * t]), np.array(
            [0.3 * math.cos(t), 0.5, 0.2]
        )

    h = 1e-6
    for t in (0.0, 1.3):
        p, p_dot = cartesian_reference(*zd(t))
        fd = (cartesian_reference(*zd(t + h))[0] - cartesian_reference(*zd(t - h))[0]) / (2 * h)
        np.testing.assert_allclose(p_dot, fd, atol=1e-8)
        assert p[0] == pytest.approx(zd(t)[0][0] * math.cos(0.5 * t))


def test_first_steps_follow_the_formula():
    # omega* = P(theta) (p_d' + K_P e + K_I int e) / R;  U = K_w (omega* - omega) + K_wI int.
    z, w = np.array([1.0, 0.2, 0.3]), np.array([0.5, -0.4, 0.1])
    r = ref([1.1, 0.25, 0.35], [0.02, 0.1, 0.0])
    ctl = make_controller(ControllerKind.CARTESIAN_PI, PAPER)
    p = np.array([math.cos(0.2), math.sin(0.2), 0.3])
    p_d, p_d_dot = cartesian_reference(r.z_d, r.z_d_dot)
    e = p_d - p
    w_star = km.p_matrix(0.3, GEOM.L) @ (p_d_dot + 7.5 * e) / GEOM.R
    out = ctl.step(meas(z, w), r, 0.01)
    np.testing.assert_allclose(out.omega_star, w_star, rtol=1e-12)
    np.testing.assert_allclose(out.voltage, 25.0 * (w_star - w), rtol=1e-12)
    np.testing.assert_allclose(out.pose_error, z - r.z_d)
    np.testing.assert_array_equal(out.eta, 0.0)
    # Second step, same inputs: the integrals now hold one period of each error.
    w_star2 = km.p_matrix(0.3, GEOM.L) @ (p_d_dot + 7.5 * e + 2.0 * 0.01 * e) / GEOM.R
    out2 = ctl.step(meas(z, w), r, 0.01)
    np.testing.assert_allclose(out2.omega_star, w_star2, rtol=1e-12)
    want = 25.0 * (w_star2 - w) + 10.0 * 0.01 * (w_star - w)
    np.testing.assert_allclose(out2.voltage, want, rtol=1e-12)


def test_conditional_integration_while_saturated():
    cfg = ControllerConfig.preset(Preset.PAPER, voltage_limit=1.0)
    ctl = make_controller(ControllerKind.CARTESIAN_PI, cfg)
    m, r = meas([1.0, 0.0, 0.0]), ref([1.5, 0.3, 0.2])
    first = ctl.step(m, r, 0.01)
    assert first.flags & LimitFlags.VOLTAGE_SATURATED
    assert np.max(np.abs(first.voltage)) == pytest.approx(1.0)
    second = ctl.step(m, r, 0.01)
    # Nothing was integrated, so the same inputs give the same output.
    np.testing.assert_array_equal(second.voltage, first.voltage)
    np.testing.assert_array_equal(second.omega_star, first.omega_star)
    # Unsaturated, the integrals do move.
    free = make_controller(ControllerKind.CARTESIAN_PI, PAPER)
    a, b = free.step(m, r, 0.01), free.step(m, r, 0.01)
    assert not np.allclose(a.voltage, b.voltage)


def test_r_zero_is_fine_for_the_cartesian_law():
    ctl = make_controller(ControllerKind.CARTESIAN_PI, PAPER)
    out = ctl.step(meas([0.0, 0.0, 0.0]), ref([0.2, 0.0, math.pi / 2], [0.0, 0.2, 0.0]), 0.01)
    assert np.all(np.isfinite(out.voltage)) and np.any(out.voltage != 0)
    assert ctl.last_fault is None and not out.flags & LimitFlags.SMALL_R_GUARD


def test_integral_removes_constant_disturbance_on_ideal_plant():
    # Stand still at the reference against f = 0.3 on every wheel: PI drives the wheel-speed
    # error to zero, so the pose stays put. Plant integrated with explicit Euler at 1 ms.
    ctl = make_controller(ControllerKind.CARTESIAN_PI, PAPER)
    z_ref = np.array([0.5, 0.0, 0.0])
    x, y = km.polar_to_cartesian(z_ref[0], z_ref[1])
    p, w = np.array([x, y, 0.0]), np.zeros(3)
    for k in range(3000):
        r, phi = km.cartesian_to_polar(p[0], p[1], phi_near=0.0)
        u = ctl.step(meas([r, phi, p[2]], w, k * 0.001), ref(z_ref), 0.001).voltage
        w = w + 0.001 * (0.4 * u - 0.4 * w - 0.3)
        p = p + 0.001 * km.body_from_wheel_speeds(p[2], w, GEOM)
    # The integral must hold U = f / alpha = 0.75 V on every wheel.
    np.testing.assert_allclose(u, 0.75, atol=1e-3)
    assert np.max(np.abs(p - [x, y, 0.0])) < 2e-3

"""Offline simulator: the same controllers as the robot, against the Eq. 11 plant.

A digital controller runs at the scenario's rate with zero-order hold. The
plant is Eq. 11 for the three drives plus Eq. 2 for the body, integrated in
**Cartesian** coordinates ``(x, y, θ)`` with RK4 substeps, so passing through
the pole ``r = 0`` is harmless (the polar model is singular there, the plant
is not). The controller sees the polar pose computed from Cartesian with φ
kept continuous about the polar origin (φ is held where ``r`` is ~0).

Realism switches (`SimOptions`): quantized encoders (300 pulses × 4 × gear
ratio counts per wheel turn) with dead reckoning of the quantized angles,
DAC resolution, a plant-side voltage clamp, a one-sample (or longer) command
delay, constant or bounded-random disturbance, α/β schedules, and wheel slip
(the body moves by a fraction less than the wheels turn; the encoders do not
see it).

The inner loop works on Python floats (numpy on 3-vectors costs more than it
saves); each step is logged as one flat tuple, turned into arrays at the end.
"""

import enum
import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.types import Measurement, ReferenceKind, fast_frozen
from omni_polar_control.sim.analysis import SimResult, metrics

_SQ3 = 1.0 / math.sqrt(3.0)
_TWO_PI = 2.0 * math.pi
#: Plant states beyond these are taken as divergence and stop the run.
POSITION_BOUND_M = 1e6
OMEGA_BOUND = 1e7


class Disturbance(enum.Enum):
    """How the wheel disturbance ``f`` of Eq. 11 behaves."""

    NONE = 0
    CONSTANT = 1
    RANDOM = 2  # uniform in [-f, f], independent per wheel, redrawn every period


class FromScenario(enum.Enum):
    """Marker: take the value from the scenario."""

    VALUE = 0


FROM_SCENARIO = FromScenario.VALUE


@dataclass(frozen=True)
class SimOptions:
    """Realism switches of the simulator (defaults: the ideal plant of the scenario).

    Attributes
    ----------
    real_encoders : bool
        Quantize the wheel angles to counts; the measured pose is dead
        reckoning of the quantized angles (Eq. 2, exact on SE(2)) and the
        measured speeds are count differences over the period.
    encoder_ppr : int
        Encoder pulses per motor revolution (300; ×4 quadrature).
    gear_ratio : float
        Motor turns per wheel turn ``r_g`` (20).
    encoder_phase : float
        In [0, 1): where each wheel's angle starts within its first count, as a
        fraction of a count past the counter's edge. 0.5 (default) is the
        middle of a count, the expected value of a start nobody aligned: the
        readings are then unbiased. 0 starts exactly on an edge, the worst
        case: every reading lags by half a count on average while the wheel
        turns forward, and dead reckoning turns the whole path by that heading
        bias (on `payload`, 11 m from the pole, it doubles the true error).
    dac_bits : int or None
        Quantize the commanded voltage to this many bits over
        ``±dac_range_v`` (None = ideal).
    dac_range_v : float
        DAC full scale [V].
    plant_voltage_limit : float or None or FROM_SCENARIO
        Per-wheel clamp of the applied voltage [V] (None = unlimited).
    delay_steps : int
        Commands take effect this many periods late (1 = one-sample delay).
    disturbance : Disturbance
    disturbance_value : float or None
        ``f`` [rad/s²]; None = the scenario's.
    plant : MotorParams or None
        True α, β (None = the scenario's, including its schedule).
    slip_fraction : float
        In [0, 1): fraction of each wheel's rim speed lost to slip.
    substep_s : float
        Largest RK4 step [s] (each period is split evenly).
    seed : int
        Seed of the random disturbance.
    stop_on_divergence : bool
        End the run when the plant state leaves `POSITION_BOUND_M` /
        `OMEGA_BOUND` or becomes non-finite.
    start_ramp_s : float
        Start the reference from rest over this time [s]
        (`omni_polar_control.core.start_ramp.StartRamp`); 0 = as the scenario
        defines it (the paper's runs).
    """

    real_encoders: bool = False
    encoder_ppr: int = 300
    gear_ratio: float = 20.0
    encoder_phase: float = 0.5
    dac_bits: int | None = None
    dac_range_v: float = 24.0
    plant_voltage_limit: object = FROM_SCENARIO
    delay_steps: int = 0
    disturbance: Disturbance = Disturbance.CONSTANT
    disturbance_value: float | None = None
    plant: object = None
    slip_fraction: float = 0.0
    substep_s: float = 0.01
    seed: int = 0
    stop_on_divergence: bool = True
    start_ramp_s: float = 0.0

    @property
    def counts_per_rev(self):
        """Encoder counts per wheel turn (``ppr × 4 × r_g``)."""
        return self.encoder_ppr * 4 * self.gear_ratio

    def validate(self):
        """Check the options; return ``self``. Raises `ParameterError`."""
        require_range("encoder_ppr", self.encoder_ppr, 1)
        require_range("gear_ratio", self.gear_ratio, 0.0, low_open=True)
        require_range("encoder_phase", self.encoder_phase, 0.0, 1.0, high_open=True)
        if self.dac_bits is not None and not (
            isinstance(self.dac_bits, int) and 1 <= self.dac_bits <= 32
        ):
            raise ParameterError("dac_bits", self.dac_bits, "must be an int in [1, 32] or None")
        require_range("dac_range_v", self.dac_range_v, 0.0, low_open=True)
        if self.plant_voltage_limit not in (None, FROM_SCENARIO):
            require_range("plant_voltage_limit", self.plant_voltage_limit, 0.0, low_open=True)
        if not (isinstance(self.delay_steps, int) and 0 <= self.delay_steps <= 100):
            raise ParameterError("delay_steps", self.delay_steps, "must be an int in [0, 100]")
        if not isinstance(self.disturbance, Disturbance):
            raise ParameterError("disturbance", self.disturbance, "must be a Disturbance")
        if self.disturbance_value is not None:
            require_range("disturbance_value", self.disturbance_value, 0.0)
        require_range("slip_fraction", self.slip_fraction, 0.0, 1.0, high_open=True)
        require_range("substep_s", self.substep_s, 0.0, low_open=True)
        require_range("start_ramp_s", self.start_ramp_s, 0.0)
        return self


def _unwrap(angle, near):
    return angle + _TWO_PI * round((near - angle) / _TWO_PI)


def _plant_period(x, y, th, w1, w2, w3, q1, q2, q3, u, f, alpha, beta, k_rim, inv3l, h, n):
    """Advance the plant by ``n`` RK4 steps of ``h`` with ``u``, ``f`` held (ZOH).

    The body twist is linear in the wheel speeds (``P(0)^-1``, constant), the
    world velocity is that twist rotated by θ: ``ẋ = cos θ b_x − sin θ b_y``.
    """
    u1, u2, u3 = u
    f1, f2, f3 = f
    a1, a2, a3 = alpha * u1 - f1, alpha * u2 - f2, alpha * u3 - f3
    for _ in range(n):
        # Wheel speeds at the four RK4 stages (the wheel ODE does not depend on the pose).
        # Stage derivatives of the pose: evaluated inline for speed.
        d1 = (a1 - beta * w1, a2 - beta * w2, a3 - beta * w3)
        v = (w1, w2, w3)
        kx1, ky1, kt1 = _pose_rate(th, v, k_rim, inv3l)
        hh = 0.5 * h
        v2 = (w1 + hh * d1[0], w2 + hh * d1[1], w3 + hh * d1[2])
        d2 = (a1 - beta * v2[0], a2 - beta * v2[1], a3 - beta * v2[2])
        kx2, ky2, kt2 = _pose_rate(th + hh * kt1, v2, k_rim, inv3l)
        v3 = (w1 + hh * d2[0], w2 + hh * d2[1], w3 + hh * d2[2])
        d3 = (a1 - beta * v3[0], a2 - beta * v3[1], a3 - beta * v3[2])
        kx3, ky3, kt3 = _pose_rate(th + hh * kt2, v3, k_rim, inv3l)
        v4 = (w1 + h * d3[0], w2 + h * d3[1], w3 + h * d3[2])
        d4 = (a1 - beta * v4[0], a2 - beta * v4[1], a3 - beta * v4[2])
        kx4, ky4, kt4 = _pose_rate(th + h * kt3, v4, k_rim, inv3l)
        h6 = h / 6.0
        x += h6 * (kx1 + 2.0 * kx2 + 2.0 * kx3 + kx4)
        y += h6 * (ky1 + 2.0 * ky2 + 2.0 * ky3 + ky4)
        th += h6 * (kt1 + 2.0 * kt2 + 2.0 * kt3 + kt4)
        q1 += h6 * (w1 + 2.0 * v2[0] + 2.0 * v3[0] + v4[0])
        q2 += h6 * (w2 + 2.0 * v2[1] + 2.0 * v3[1] + v4[1])
        q3 += h6 * (w3 + 2.0 * v2[2] + 2.0 * v3[2] + v4[2])
        w1 += h6 * (d1[0] + 2.0 * d2[0] + 2.0 * d3[0] + d4[0])
        w2 += h6 * (d1[1] + 2.0 * d2[1] + 2.0 * d3[1] + d4[1])
        w3 += h6 * (d1[2] + 2.0 * d2[2] + 2.0 * d3[2] + d4[2])
    return x, y, th, w1, w2, w3, q1, q2, q3


def _pose_rate(th, w, k_rim, inv3l):
    # Body twist = P(0)^-1 R w (rows 2/3 s(0), 2/3 c(0), 1/(3L)); then rotate by theta.
    v1, v2, v3 = k_rim * w[0], k_rim * w[1], k_rim * w[2]
    bx = _SQ3 * (v3 - v2)
    by = (2.0 * v1 - v2 - v3) / 3.0
    c, s = math.cos(th), math.sin(th)
    return c * bx - s * by, s * bx + c * by, (v1 + v2 + v3) * inv3l


def dead_reckon_step(x, y, th, dq, wheel_radius, wheel_base):
    """Integrate one set of wheel-angle increments ``dq`` [rad] exactly on SE(2).

    Same arithmetic as `odometry.DeadReckoning` (constant body twist over the
    step), without its covariance, for the simulator's inner loop.

    Returns
    -------
    tuple of float
        ``(x, y, theta)`` [m, m, rad].
    """
    v1, v2, v3 = wheel_radius * dq[0], wheel_radius * dq[1], wheel_radius * dq[2]
    sx = _SQ3 * (v3 - v2)
    sy = (2.0 * v1 - v2 - v3) / 3.0
    a = (v1 + v2 + v3) / (3.0 * wheel_base)
    if abs(a) < 1e-9:
        vs, vc = 1.0 - a * a / 6.0, 0.5 * a
    else:
        vs, vc = math.sin(a) / a, (1.0 - math.cos(a)) / a
    bx, by = vs * sx - vc * sy, vc * sx + vs * sy
    c, s = math.cos(th), math.sin(th)
    return x + c * bx - s * by, y + s * bx + c * by, th + a


def _seq(a):
    """Return a 3-vector as a list of floats (ndarray.tolist is the fast path)."""
    return a.tolist() if isinstance(a, np.ndarray) else a


# Columns of a logged row (see the loop): name -> (first column, width).
_COLUMNS = {
    "t": (0, 1), "z": (1, 3), "xy": (4, 2), "z_meas": (6, 3), "z_d": (9, 3),
    "z_d_dot": (12, 3), "omega": (15, 3), "omega_meas": (18, 3), "voltage": (21, 3),
    "voltage_cmd": (24, 3), "omega_star": (27, 3), "eta": (30, 3), "pose_error": (33, 3),
    "flags": (36, 1), "speed_scale": (37, 1), "path_parameter": (38, 1), "faults": (39, 1),
    "alpha_true": (40, 1), "beta_true": (41, 1), "disturbance": (42, 3),
}
_ROW_WIDTH = 45


def _result_from_rows(rows, estimates):
    """Turn the loop's flat per-step tuples into a `SimResult` (one array per series)."""
    n = len(rows)
    table = np.fromiter(itertools.chain.from_iterable(rows), dtype=float,
                        count=n * _ROW_WIDTH).reshape(n, _ROW_WIDTH)  # fmt: skip
    series = {}
    for name, (i, width) in _COLUMNS.items():
        series[name] = table[:, i] if width == 1 else table[:, i:i + width].copy()
    series["flags"] = series["flags"].astype(np.int64)
    series["faults"] = series["faults"].astype(bool)
    names = []
    for est in estimates:  # keep first-seen order; a name may appear late
        names.extend(k for k in est if k not in names)
    series["estimates"] = {k: np.array([e.get(k, math.nan) for e in estimates], dtype=float)
                           for k in names}  # fmt: skip
    return SimResult(**series)


def _controller_name(kind):
    return getattr(kind, "value", str(kind))


def simulate(scenario, kind, config, options=None, progress=False, controller=None):
    """Run ``scenario`` with a controller of ``kind`` configured by ``config``.

    Parameters
    ----------
    scenario : Scenario
    kind : ControllerKind
    config : ControllerConfig
    options : SimOptions or None
    progress : bool
        Show a tqdm progress bar.
    controller : object or None
        A ready controller (``reset``/``step``) to use instead of
        ``make_controller(kind, config)`` (tests use small local laws).

    Returns
    -------
    SimResult
        Time series (one row per control period, values at its start and
        the voltage applied over it) and ``metrics``.
    """
    opts = (options or SimOptions()).validate()
    if controller is None:
        from omni_polar_control.core.controllers import make_controller

        controller = make_controller(kind, config)
    geometry = config.geometry
    big_r, big_l = geometry.R, geometry.L
    dt = 1.0 / scenario.rate_hz
    n_steps = int(round(scenario.duration_s * scenario.rate_hz))
    n_sub = max(1, math.ceil(dt / opts.substep_s - 1e-9))
    h = dt / n_sub
    k_rim = big_r * (1.0 - opts.slip_fraction)
    inv3l = 1.0 / (3.0 * big_l)

    # Plant parameters, limits, disturbance.
    if opts.plant is not None:
        def params_at(_t):
            return opts.plant.alpha, opts.plant.beta
    else:
        params_at = scenario.params_at
    u_lim = scenario.voltage_limit if opts.plant_voltage_limit is FROM_SCENARIO \
        else opts.plant_voltage_limit
    u_lim = math.inf if u_lim is None else float(u_lim)
    f_val = scenario.disturbance if opts.disturbance_value is None else opts.disturbance_value
    if opts.disturbance is Disturbance.RANDOM:
        rng = np.random.default_rng(opts.seed)  # only here: creating one costs ms
        f_table = rng.uniform(-f_val, f_val, size=(n_steps, 3)).tolist()
    else:
        f_c = 0.0 if opts.disturbance is Disturbance.NONE else float(f_val)
        f_table = None
    dac_lsb = None
    if opts.dac_bits is not None:
        dac_lsb = 2.0 * opts.dac_range_v / 2**opts.dac_bits
    encoders = opts.real_encoders
    count_rad = _TWO_PI / opts.counts_per_rev
    phase = float(opts.encoder_phase)  # the counters read 0 at the start: phase < 1
    dead_reckoning = encoders or opts.slip_fraction > 0.0

    # Initial state (wheels at rest).
    r0, phi0, th0 = (float(v) for v in scenario.initial_pose)
    x, y, th = r0 * math.cos(phi0), r0 * math.sin(phi0), th0
    w1 = w2 = w3 = 0.0
    q1 = q2 = q3 = 0.0
    phi_true = phi_meas = phi0
    xm, ym, thm = x, y, th
    qm_prev = (0.0, 0.0, 0.0)

    reference = scenario.make_reference()
    if opts.start_ramp_s > 0.0:
        from omni_polar_control.core.start_ramp import StartRamp

        reference = StartRamp(reference, opts.start_ramp_s)
    path_following = scenario.kind is ReferenceKind.PATH_FOLLOWING

    rows, estimates = [], []
    log_append, log_estimates = rows.append, estimates.append
    pending = [(0.0, 0.0, 0.0)] * opts.delay_steps
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_steps, unit="step", desc=scenario.name, leave=False)
    stride = max(1, n_steps // 100)
    wall0 = time.perf_counter()
    stopped = False
    k = 0
    for k in range(n_steps):
        t = k * dt
        # --- measurement -------------------------------------------------
        rt = math.hypot(x, y)
        if rt > 1e-12:
            phi_true = _unwrap(math.atan2(y, x), phi_true)
        if dead_reckoning:
            if encoders:
                qm = (math.floor(q1 / count_rad + phase) * count_rad,
                      math.floor(q2 / count_rad + phase) * count_rad,
                      math.floor(q3 / count_rad + phase) * count_rad)
                wm = ((qm[0] - qm_prev[0]) / dt, (qm[1] - qm_prev[1]) / dt,
                      (qm[2] - qm_prev[2]) / dt) if k else (0.0, 0.0, 0.0)
            else:
                qm = (q1, q2, q3)
                wm = (w1, w2, w3)
            xm, ym, thm = dead_reckon_step(xm, ym, thm, (qm[0] - qm_prev[0], qm[1] - qm_prev[1],
                                           qm[2] - qm_prev[2]), big_r, big_l)
            qm_prev = qm
            rm = math.hypot(xm, ym)
            if rm > 1e-12:
                phi_meas = _unwrap(math.atan2(ym, xm), phi_meas)
            z_meas = (rm, phi_meas, thm)
        else:
            wm = (w1, w2, w3)
            z_meas = (rt, phi_true, th)
        meas = fast_frozen(Measurement, t=t, z=np.array(z_meas), omega=np.array(wm))
        ref = reference.sample(t)
        if k == 0:
            controller.reset(meas)
        out = controller.step(meas, ref, dt)

        # --- actuation: delay, DAC, plant clamp ----------------------------
        u_cmd = out.voltage
        if pending:
            pending.append((float(u_cmd[0]), float(u_cmd[1]), float(u_cmd[2])))
            u = pending.pop(0)
        else:
            u = (float(u_cmd[0]), float(u_cmd[1]), float(u_cmd[2]))
        if dac_lsb is not None:
            top = opts.dac_range_v
            u = tuple(min(top, max(-top, round(v / dac_lsb) * dac_lsb)) for v in u)
        if u_lim != math.inf:
            u = (min(u_lim, max(-u_lim, u[0])), min(u_lim, max(-u_lim, u[1])),
                 min(u_lim, max(-u_lim, u[2])))
        alpha, beta = params_at(t)
        f = f_table[k] if f_table is not None else (f_c, f_c, f_c)

        # --- log row k: one flat tuple of floats (numpy row writes cost more than the law)
        log_append((t, rt, phi_true, th, x, y, *z_meas, *_seq(ref.z_d), *_seq(ref.z_d_dot),
                    w1, w2, w3, *wm, *u, *_seq(u_cmd), *_seq(out.omega_star), *_seq(out.eta),
                    *_seq(out.pose_error), int(out.flags), out.speed_scale, ref.path_parameter,
                    getattr(controller, "last_fault", None) is not None, alpha, beta, *f))
        log_estimates(out.estimates)

        # --- plant over [t, t + dt) ----------------------------------------
        x, y, th, w1, w2, w3, q1, q2, q3 = _plant_period(
            x, y, th, w1, w2, w3, q1, q2, q3, u, f, alpha, beta, k_rim, inv3l, h, n_sub)
        if path_following:
            reference.advance(dt, out.speed_scale)
        if opts.stop_on_divergence and not (
            abs(x) < POSITION_BOUND_M and abs(y) < POSITION_BOUND_M
            and abs(th) < POSITION_BOUND_M and abs(w1) < OMEGA_BOUND
            and abs(w2) < OMEGA_BOUND and abs(w3) < OMEGA_BOUND
        ):
            stopped = True
            break
        if bar is not None and k % stride == 0:
            bar.update(stride if k else 1)
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - wall0
    res = _result_from_rows(rows, estimates)
    res.wall_time_s = wall
    res.stopped_early = stopped
    res.name = scenario.name
    res.controller = _controller_name(kind)
    preset = getattr(config, "preset_name", None)
    res.preset = getattr(preset, "value", "custom")
    res.kind = scenario.kind
    res.curve = scenario.curve
    res.rate_hz = scenario.rate_hz
    res.settle_time_s = scenario.settle_time_s
    res.fault_count = int(getattr(controller, "fault_count", 0))
    res.metrics = metrics(res)
    return res

"""Offline simulator: the same controllers as the robot, against a plant of `PlantKind`.

A digital controller runs at the scenario's rate with zero-order hold. The
plant (`omni_polar_control.sim.options.make_sim_plant`; by default the Eq. 11
plant of `omni_polar_control.plants.eq11`, the very class the ``sim``
hardware backend runs) holds the true state in **Cartesian** coordinates
``(x, y, θ)``, so passing through the pole ``r = 0`` is harmless (the polar
model is singular there, the plant is not). The controller sees the polar
pose computed from Cartesian with φ kept continuous about the polar origin
(φ is held where ``r`` is ~0).

Realism switches (`SimOptions`, in ``options.py``): quantized encoders (300
pulses × 4 × gear ratio counts per wheel turn) with dead reckoning of the
quantized angles, DAC resolution, a plant-side voltage clamp, a command
delay of whole samples and a fraction of one (the graph's measured
read-to-write latency: ``SimOptions.delay_s``) or the measured latency of each answer in
order (``SimOptions.latency_trace_s``), constant or bounded-random disturbance, α/β
schedules, and wheel slip (the body moves by a fraction less than the wheels
turn; the encoders do not see it).

The inner loop works on Python floats (numpy on 3-vectors costs more than it
saves); each step is logged as one flat tuple, turned into arrays at the end.
"""

import itertools
import math
import time

import numpy as np

from omni_polar_control.core.kinematics import TWO_PI, unwrap_near
from omni_polar_control.core.odometry import se2_step
from omni_polar_control.core.types import Measurement, ReferenceKind, fast_frozen
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.sim.analysis import SimResult, metrics
from omni_polar_control.sim.options import (
    FROM_SCENARIO,
    OMEGA_BOUND,
    POSITION_BOUND_M,
    Disturbance,
    FromScenario,
    SimOptions,
    make_sim_plant,
)

# The options live in options.py; callers import them from here as before.
__all__ = ["FROM_SCENARIO", "OMEGA_BOUND", "POSITION_BOUND_M", "Disturbance", "FromScenario",
           "SimOptions", "dead_reckon_step", "simulate"]

_SQ3 = 1.0 / math.sqrt(3.0)


def dead_reckon_step(x, y, th, dq, wheel_radius, wheel_base):
    """Integrate one set of wheel-angle increments ``dq`` [rad] exactly on SE(2).

    `odometry.se2_step` (constant body twist over the step, as
    `odometry.DeadReckoning`), without its covariance, for the simulator's inner loop.

    Returns
    -------
    tuple of float
        ``(x, y, theta)`` [m, m, rad].
    """
    v1, v2, v3 = wheel_radius * dq[0], wheel_radius * dq[1], wheel_radius * dq[2]
    # The body displacement P(0)^-1 R dq, written out (its rows: (2/3) s(0), (2/3) c(0), 1/(3L)).
    return se2_step(x, y, th, _SQ3 * (v3 - v2), (2.0 * v1 - v2 - v3) / 3.0,
                    (v1 + v2 + v3) / (3.0 * wheel_base))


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

    # Initial state (wheels at rest) and the plant.
    r0, phi0, th0 = (float(v) for v in scenario.initial_pose)
    x, y, th = r0 * math.cos(phi0), r0 * math.sin(phi0), th0
    sp = make_sim_plant(scenario, opts, geometry, (x, y, th))
    plant, params_at = sp.plant, sp.params_at
    plant_step, plant_state = plant.step, plant.state
    eq11 = sp.kind is PlantKind.EQ11
    _, x, y, th, q1, q2, q3, w1, w2, w3 = plant_state()

    # Limits, disturbance.
    u_lim = scenario.voltage_limit if opts.plant_voltage_limit is FROM_SCENARIO \
        else opts.plant_voltage_limit
    u_lim = math.inf if u_lim is None else float(u_lim)
    f_table = None
    if opts.disturbance is Disturbance.RANDOM and eq11:
        rng = np.random.default_rng(opts.seed)  # only here: creating one costs ms
        f_table = rng.uniform(-sp.f_value, sp.f_value, size=(n_steps, 3)).tolist()
    f_c = sp.f_constant
    dac_lsb = None
    if opts.dac_bits is not None:
        dac_lsb = 2.0 * opts.dac_range_v / 2**opts.dac_bits
    encoders = opts.real_encoders
    count_rad = TWO_PI / opts.counts_per_rev
    phase = float(opts.encoder_phase)  # the counters read 0 at the start: phase < 1
    # Off the Eq. 11 plant the wheels slip by the contact model: odometry is not the truth.
    dead_reckoning = encoders or opts.slip_fraction > 0.0 or not eq11

    phi_true = phi_meas = phi0
    xm, ym, thm = x, y, th
    qm_prev = (q1, q2, q3)  # the first reading dead-reckons no motion
    if encoders:
        qm_prev = tuple(math.floor(q / count_rad + phase) * count_rad for q in qm_prev)

    reference = scenario.make_reference()
    if opts.start_ramp_s > 0.0:
        from omni_polar_control.core.reference.start_ramp import StartRamp

        reference = StartRamp(reference, opts.start_ramp_s)
    path_following = scenario.kind is ReferenceKind.PATH_FOLLOWING

    rows, estimates = [], []
    log_append, log_estimates = rows.append, estimates.append
    # Command delay D = delay_steps periods + delay_s: m whole periods in a queue, and the
    # rest, frac, inside each period: the previous command holds over [t, t + frac).
    whole, frac = opts.delay_split(dt)
    pending = [(0.0, 0.0, 0.0)] * whole
    replay = None  # or a graph's measured sample instants and answer latencies
    if opts.latency_trace_s is not None:
        from omni_polar_control.sim.replayed_timing import ReplayedTiming

        replay = ReplayedTiming(opts.latency_trace_s, dt, opts.interval_trace_s)
    t_next, step_dt, span = 0.0, dt, dt
    u_held = (0.0, 0.0, 0.0)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_steps, unit="step", desc=scenario.name, leave=False)
    stride = max(1, n_steps // 100)
    wall0 = time.perf_counter()
    stopped = False
    k = 0
    for k in range(n_steps):
        if replay is None:
            t = k * dt
        else:  # the law's dt from the stamps, capped as the controller node caps it
            t, span = t_next, replay.interval(k)
            t_next = t + span
            step_dt = min(replay.interval(k - 1), 3.0 * dt) if k else dt
        # --- measurement -------------------------------------------------
        rt = math.hypot(x, y)
        if rt > 1e-12:
            phi_true = unwrap_near(math.atan2(y, x), phi_true)
        if dead_reckoning:
            if encoders:
                qm = (math.floor(q1 / count_rad + phase) * count_rad,
                      math.floor(q2 / count_rad + phase) * count_rad,
                      math.floor(q3 / count_rad + phase) * count_rad)
                wm = ((qm[0] - qm_prev[0]) / step_dt, (qm[1] - qm_prev[1]) / step_dt,
                      (qm[2] - qm_prev[2]) / step_dt) if k else (0.0, 0.0, 0.0)
            else:
                qm = (q1, q2, q3)
                wm = (w1, w2, w3)
            xm, ym, thm = dead_reckon_step(xm, ym, thm, (qm[0] - qm_prev[0], qm[1] - qm_prev[1],
                                           qm[2] - qm_prev[2]), big_r, big_l)
            qm_prev = qm
            rm = math.hypot(xm, ym)
            if rm > 1e-12:
                phi_meas = unwrap_near(math.atan2(ym, xm), phi_meas)
            z_meas = (rm, phi_meas, thm)
        else:
            wm = (w1, w2, w3)
            z_meas = (rt, phi_true, th)
        meas = fast_frozen(Measurement, t=t, z=np.array(z_meas), omega=np.array(wm))
        ref = reference.sample(t)
        if k == 0:
            controller.reset(meas)
        out = controller.step(meas, ref, step_dt)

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
        if replay is not None:  # logged: what the DAC holds at the period's end
            replay.offer(k, t, u)
            segments = replay.segments(k, t)
            u = segments[-1][0]
        alpha, beta = params_at(t)
        if f_table is not None:
            f = f_table[k]
            plant.set_disturbance(f)
        else:
            f = f_c

        # --- log row k: one flat tuple of floats (numpy row writes cost more than the law)
        log_append((t, rt, phi_true, th, x, y, *z_meas, *_seq(ref.z_d), *_seq(ref.z_d_dot),
                    w1, w2, w3, *wm, *u, *_seq(u_cmd), *_seq(out.omega_star), *_seq(out.eta),
                    *_seq(out.pose_error), int(out.flags), out.speed_scale, ref.path_parameter,
                    getattr(controller, "last_fault", None) is not None, alpha, beta, *f))
        log_estimates(out.estimates)

        # --- plant over [t, t + span) --------------------------------------
        if replay is not None:
            for u_seg, seconds in segments:
                plant_step(u_seg, seconds)
        elif frac > 0.0:
            plant_step(u_held, frac)
            plant_step(u, dt - frac)
            u_held = u
        else:
            plant_step(u, dt)
        _, x, y, th, q1, q2, q3, w1, w2, w3 = plant_state()
        if path_following:
            reference.advance(span, out.speed_scale)
        if opts.stop_on_divergence and not (
            abs(x) < POSITION_BOUND_M and abs(y) < POSITION_BOUND_M
            and abs(th) < POSITION_BOUND_M and abs(w1) < OMEGA_BOUND
            and abs(w2) < OMEGA_BOUND and abs(w3) < OMEGA_BOUND
        ):  # NaN fails every comparison: a non-finite state stops the run too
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

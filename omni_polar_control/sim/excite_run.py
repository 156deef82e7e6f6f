"""An excitation run offline: the excitation controller on a plant, recorded like a bag.

What ``bringup --sim --excite --record`` does, without the graph: each period
the encoders are read (quantised like the counters: ``floor(q / count +
phase)`` counts), the pose is dead-reckoned from the counted angles (as the
odometry node does), the `ExcitationController` answers the reading, and
the plant runs the answer until the next reading (zero-order hold, no
latency; or a graph's timing, ``timing``: each answer's latency and each
reading's interval, replayed as the offline simulator replays them,
`omni_polar_control.sim.replayed_timing`). The result is the `Recording` a
bag of that run gives: ``volts[k]`` is the voltage over the interval ending
at reading ``k`` (the ``applied_voltage`` of ``wheel_states`` on the
sample-triggered graph), ``latency[k]`` how long the previous one still held
in it.
"""

import math

import numpy as np

from omni_polar_control.core.identification.body import MotorConstants
from omni_polar_control.core.identification.excitation import ExcitationController
from omni_polar_control.core.identification.fit import Recording
from omni_polar_control.core.kinematics import cartesian_to_polar, p_matrix
from omni_polar_control.core.types import Measurement
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_control.sim.replayed_timing import ReplayedTiming
from omni_polar_control.sim.simulate import dead_reckon_step

COUNTS_PER_REV = 24000  # 300 lines x 4 x gear 20: the robot's encoders
PRELUDE_MAX_S = 120.0   # [s] the staircase and the probes end before this (else: cut)


def run_excitation(plant, config, geometry, duration_s=None, rate_hz=100.0,
                   counts_per_rev=COUNTS_PER_REV, encoder_phase=0.5, trace=None,
                   controller=None, timing=None):
    """Drive ``plant`` with the excitation and return the `Recording`.

    Parameters
    ----------
    plant : omni_polar_control.plants.base.Plant
        At rest at its start pose.
    config : omni_polar_control.core.identification.excitation.ExcitationConfig
    geometry : Geometry
        The robot description's L, R (odometry and the hold use them).
    duration_s : float or None
        Length of the run [s]; None = the staircase and probes (if adaptive)
        and then the signal's duration.
    rate_hz : float
        Reading rate [Hz].
    counts_per_rev : float
        Encoder counts per wheel turn.
    encoder_phase : float
        Where each wheel starts within its first count, in [0, 1).
    trace : list or None
        If a list, the plant's true pose and wheel speeds at each reading are
        appended to it (``numpy`` arrays of shape (6,)): what a test checks the
        bounds on.
    controller : ExcitationController or None
        The controller to run (None: a new one of ``config``); a test reads its
        search (`ExcitationController.plan`) afterwards.
    timing : tuple or None
        ``(latencies [s], intervals [s])`` of each reading, as
        `omni_polar_control.plants.family.Timing.traces` gives them (answers
        by the hardware node's rule, `ReplayedTiming`); None: every answer
        at its reading, every interval one period.

    Returns
    -------
    Recording
        With ``injected``; ``latency`` with ``timing`` (else None).
    """
    ctl = ExcitationController(config, geometry) if controller is None else controller
    dt = 1.0 / rate_hz
    signal_n = int(round(config.duration_s * rate_hz))
    prelude = PRELUDE_MAX_S if ctl.search is not None else 0.0
    n = int(round((prelude + config.duration_s if duration_s is None else duration_s)
                  * rate_hz)) + 1
    rad = 2.0 * math.pi / counts_per_rev
    t = np.arange(n) * dt
    replay = None if timing is None else ReplayedTiming(timing[0], dt, timing[1])
    latency = None if replay is None else np.zeros(n)
    angle = np.empty((n, 3))
    volts = np.zeros((n, 3))
    injected = np.zeros((n, 3))
    x, y, th = (float(v) for v in plant.pose())
    prev = None
    phi = None
    for k in range(n):
        search = ctl.search
        if duration_s is None and search is not None and search.done and \
                k > int(round(search.finished_at * rate_hz)) + signal_n:
            n = k
            break
        q = np.floor(plant.wheel_angles() / rad + encoder_phase) * rad
        angle[k] = q
        if trace is not None:
            trace.append(np.concatenate([plant.pose(), plant.wheel_speeds()]))
        # The law's dt from the stamps, capped as the controller node caps it.
        step_dt = dt if replay is None or k == 0 else min(replay.interval(k - 1), 3.0 * dt)
        omega = np.zeros(3) if prev is None else (q - prev) / step_dt
        if prev is not None:
            x, y, th = dead_reckon_step(x, y, th, (q - prev).tolist(), geometry.R, geometry.L)
        prev = q
        r, phi = cartesian_to_polar(x, y, (0.0, 0.0), phi)
        out = ctl.step(Measurement(t[k], np.array([r, phi, th]), omega), None, step_dt)
        if k + 1 < n and replay is None:
            volts[k + 1] = out.voltage
            injected[k + 1] = ctl.injected
            plant.step(out.voltage, dt)
        elif k + 1 < n:
            _replayed_step(plant, replay, k, t, out.voltage, ctl.injected, volts, injected,
                           latency)
    part = None if latency is None else latency[:n]
    return Recording(t[:n], angle[:n], volts[:n], injected=injected[:n], latency=part)


def _replayed_step(plant, replay, k, t, voltage, inj, volts, injected, latency):
    """Run the plant from reading ``k`` to the next with the replayed answers; log them.

    The answer carries its injected part along (the same tuple), so
    ``injected[k + 1]`` is that of the voltage ``volts[k + 1]`` ends the
    interval with; ``latency[k + 1]`` is how long the voltages before it held.
    """
    replay.offer(k, t[k], (*(float(v) for v in voltage), *(float(v) for v in inj)))
    segments = replay.segments(k, t[k])
    for u, seconds in segments:
        if seconds > 0.0:
            plant.step(np.array(u[:3]), seconds)
    last = segments[-1][0]
    volts[k + 1] = last[:3]
    injected[k + 1] = last[3:6] if len(last) == 6 else 0.0
    latency[k + 1] = sum(s for _, s in segments[:-1])
    t[k + 1] = t[k] + replay.interval(k)


def away(rng, nominal, low=0.25, high=0.5):
    """Return ``nominal`` moved by a random 25-50 % up or down (a hidden parameter)."""
    return nominal * (1.0 + rng.choice((-1.0, 1.0)) * rng.uniform(low, high))


def hidden_platform(seed):
    """Return a `PlatformParams` drawn from ``seed``, its physical numbers 25-50 % off.

    The lifted wheel's alpha and beta (so the motor constants), the wheel
    inertia, the body mass and yaw inertia, the viscous share of beta and the
    Coulomb torque (as a share of the stall torque) each move 25-50 % up or
    down from the defaults (`PlatformParams.from_free_wheel` turns them into
    motor constants); the wheels spread by up to 4 % (mean 1). The geometry
    and gear ratio stay (so the encoders count 24000 a turn).
    """
    rng = np.random.default_rng(seed)
    spread = 1.0 + rng.uniform(-0.04, 0.04, 3)
    return PlatformParams.from_free_wheel(
        alpha=away(rng, 0.4), beta=away(rng, 0.4), wheel_inertia=away(rng, 0.04),
        viscous_share=away(rng, 0.3), coulomb_share=away(rng, 0.05),
        body_mass=away(rng, 12.0), yaw_inertia=away(rng, 0.47),
        wheel_spread=tuple(spread / spread.mean()))


def stated_constants(params):
    """Return the `MotorConstants` a user would state for ``params`` (the true ones)."""
    return MotorConstants(params.gear_ratio, params.torque_constant, params.armature_resistance,
                          params.wheel_inertia, params.emf_constant)


def lumped_truth(params):
    """Return the true lumped ``(A, B)`` (3x3) of a `PlatformParams`, wheels gripping.

    ``M_w = J I + R^2 P(0)^-T M P(0)^-1`` with the body's ``M`` about
    ``base_link`` (`omni_polar_control.plants.rigid_body`),
    ``B = M_w^-1 diag(N k_t s_i / R_a)``, ``A = -M_w^-1 diag(s_i (N^2 k_t k_e / R_a + b))``:
    what `identify` estimates, so its own-wheel values ``B_ii``, ``-A_ii``
    are the "true" drive parameters of a law with one alpha and one beta.
    """
    m, (rx, ry) = params.body_mass, params.com_offset
    body = np.array([[m, 0.0, -m * ry], [0.0, m, m * rx],
                     [-m * ry, m * rx, params.yaw_inertia + m * (rx * rx + ry * ry)]])
    p_inv = np.linalg.inv(p_matrix(0.0, params.geometry.L))
    m_w = params.wheel_inertia * np.eye(3) + params.geometry.R ** 2 * p_inv.T @ body @ p_inv
    s = np.array(params.wheel_spread)
    n, k_t, r_a = params.gear_ratio, params.torque_constant, params.armature_resistance
    gain = n * k_t / r_a * s
    damping = s * (n * n * k_t * params.emf_constant / r_a + params.viscous_friction)
    return -np.linalg.solve(m_w, np.diag(damping)), np.linalg.solve(m_w, np.diag(gain))

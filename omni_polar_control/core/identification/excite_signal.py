"""The excitation's injected signal: three channels, multisine or prbs, with its envelope.

`ExcitationSignal` is the ``U_inj(t)`` of
`omni_polar_control.core.identification.excitation` (its module docstring
describes the channels, the two shapes and the envelope); it reads the shape
fields of an `ExcitationConfig`.
"""

import bisect
import math

import numpy as np

from omni_polar_control.core.kinematics import sc_vectors

_HARMONICS = {"rotation": range(1, 7), "x": range(7, 40, 2), "y": range(8, 41, 2)}


def _unit_patterns():
    """Return the wheel patterns of the channels: rotation, x, y (largest entry 1), (3, 3)."""
    s, c = sc_vectors(0.0)
    s = np.array(s) / max(abs(v) for v in s)
    c = np.array(c) / max(abs(v) for v in c)
    return np.stack([np.ones(3), s, c])


class ExcitationSignal:
    """The injected wheel voltages over time (see the module docstring).

    Parameters
    ----------
    config : ExcitationConfig
    """

    def __init__(self, config):
        self.config = c = config
        self.patterns = _unit_patterns()
        rng = np.random.default_rng(c.seed)
        if c.signal == "multisine":
            self._sines = []
            grid = np.linspace(0.0, c.period_s, 4000, endpoint=False)
            for name in ("rotation", "x", "y"):
                k = np.array(list(_HARMONICS[name]), dtype=float)
                w = 2.0 * math.pi * k / c.period_s
                ph = rng.uniform(0.0, 2.0 * math.pi, k.size)
                peak = np.max(np.abs(np.cos(np.outer(grid, w) + ph).sum(axis=1)))
                self._sines.append((w, ph, 1.0 / peak))
        else:
            self._steps = [_reversing_steps(rng, c.duration_s, (1.5, 3.5), (1.0, 0.5)),
                           _reversing_steps(rng, c.duration_s, (0.15, 0.6), (1.0,)),
                           _reversing_steps(rng, c.duration_s, (0.15, 0.6), (1.0,))]

    def envelope(self, t):
        """Return the fade factor in [0, 1] at ``t`` [s] since the start."""
        c = self.config
        if t <= 0.0 or t >= c.duration_s:
            return 0.0
        if c.ramp_s <= 0.0:
            return 1.0
        x = min(t, c.duration_s - t) / c.ramp_s
        return 1.0 if x >= 1.0 else 0.5 - 0.5 * math.cos(math.pi * x)

    def channels(self, t):
        """Return ``(x_rot, x_x, x_y)`` in [-1, 1] at ``t`` [s] (before the envelope)."""
        if self.config.signal == "multisine":
            return tuple(float(np.cos(w * t + ph).sum()) * scale for w, ph, scale in self._sines)
        out = []
        for times, levels in self._steps:
            i = bisect.bisect_right(times, t) - 1
            out.append(levels[max(i, 0)])
        return tuple(out)

    def volts(self, t, gate=1.0):
        """Return the injected wheel voltages [V], shape (3,), at ``t`` with edge ``gate``."""
        c = self.config
        e = self.envelope(t)
        if e == 0.0:
            return np.zeros(3)
        rot, x, y = self.channels(t)
        amp = np.array([c.rotation_amplitude_v * rot, gate * c.translation_amplitude_v * x,
                        gate * c.translation_amplitude_v * y])
        return e * (amp @ self.patterns)


def _reversing_steps(rng, duration, dwell, magnitudes):
    """Return ``(times, levels)`` of random-dwell steps, each one reversing the sign."""
    times, levels = [], []
    t, sign = 0.0, 1.0 if rng.random() < 0.5 else -1.0
    while t < duration:
        times.append(t)
        levels.append(sign * float(rng.choice(magnitudes)))
        t += float(rng.uniform(*dwell))
        sign = -sign
    return times, levels

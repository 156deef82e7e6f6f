"""A plant behind the emulated serial board: its outputs drive it, its counters count it.

`BoardPlant` runs on the board's own clock (``time.monotonic`` in the board's
process), not the host's: the board tells it each change of its outputs
(`BoardPlant.hold`, at the instant the board acted on it) and steps it to now
(`BoardPlant.advance`) after answering a request and on its own timer, in
whole substeps of ``substep_s`` (at most `CHUNK_STEPS` before it looks at the
port again, so a late board catches up without keeping the host waiting),
with the voltages held between changes (the DAC's zero-order hold; a change
acts from the substep boundary nearest its instant). The voltages are those
the written codes represent, decoded by the host's own
`omni_polar_hw.outputs.OutputStage` (so the DAC's resolution is in the loop);
the counts are the plant's wheel angles quantised as the host's
`omni_polar_hw.encoders.EncoderConfig` counts them, carried from the plant's
time to the request's instant by the wheel speeds (at most a timer period and
a substep: the error, acceleration * lead**2 / 2, is 1e-4 rad at 50 rad/s² and
2 ms, under half a count of the default 24000-count encoder).

`BoardPlant.of_family` builds it from a plant family draw
(`omni_polar_control.plants.family`) around the robot description, as the
hardware node's ``sim.family_seed`` / ``sim.family_draw`` do.
"""

import math

from omni_polar_control.core.errors import require_range

SUBSTEP_S = 0.001     # [s] the plant's fixed step (the multibody model's own)
WAKE_S = 0.002        # [s] the board steps its plant at least this often
CHUNK_STEPS = 4       # substeps at most between two looks at the port (~0.5 ms of MuJoCo)
MAX_CATCH_UP_S = 0.25  # [s] longer since the last step (a starved process): the rest is lost


class BoardPlant:
    """A plant on the board's clock (see the module docstring).

    Parameters
    ----------
    plant : omni_polar_control.plants.base.Plant
        At rest where the robot starts.
    stage : omni_polar_hw.outputs.OutputStage
        Decodes the board's codes and direction bits into model volts [V].
    encoder : omni_polar_hw.encoders.EncoderConfig
        Counts per wheel turn and the count signs.
    substep_s : float
        The fixed step [s] > 0.
    encoder_phase : float
        In [0, 1): where each wheel starts within its first count (0.5: mid-count).

    Attributes
    ----------
    lagged_s : float
        Time [s] the plant did not run because the board came back later than
        `MAX_CATCH_UP_S` (0 on a board that kept up).
    steps : int
        Substeps taken.
    """

    def __init__(self, plant, stage, encoder, substep_s=SUBSTEP_S, encoder_phase=0.5):
        self.plant, self.stage = plant, stage
        self.h = require_range("substep_s", substep_s, 0.0, 0.01, low_open=True)
        self.rpc = encoder.rad_per_count
        self.signs = tuple(int(s) for s in encoder.signs)
        self.phase = float(encoder_phase)
        self.u = (0.0, 0.0, 0.0)
        self._t = None      # the board's instant [s] the plant's state is at
        self._held = []     # (instant [s], volts) told since the last advance
        self._offset = [0, 0, 0]
        self.lagged_s = 0.0
        self.steps = 0

    @classmethod
    def of_family(cls, seed, draw, values=None, initial_pose=(0.01, 0.0, 0.0)):
        """Return the board plant of family ``seed``'s draw ``draw``.

        ``values`` are hardware-node parameters (the robot description, the
        output stage, the encoder rows; missing: the table's defaults), read as
        the node reads them (`omni_polar_hw.node_config.build`), so the board
        decodes and counts as the host encodes and expects.
        """
        from omni_polar_hw.node_config import build

        values = dict(values or {})
        cfg = build({**values, "backend": "sim", "sim.plant": "mujoco",
                     "sim.family_seed": int(seed), "sim.family_draw": int(draw)})
        plant = cfg.sim.member.make_plant(initial_pose)
        return cls(plant, cfg.stage, cfg.encoder, encoder_phase=cfg.sim.encoder_phase)

    def volts(self, codes, dirs):
        """Return the model volts [V] of ``codes`` (None: outputs off) and direction bits."""
        if codes is None:
            return (0.0, 0.0, 0.0)
        return tuple(float(self.stage.decode_channel(i, c, bool((dirs >> i) & 1)))
                     for i, c in enumerate(codes))

    def hold(self, now, codes, dirs):
        """Note that the outputs became ``codes`` / ``dirs`` at ``now`` [s] (the board's clock)."""
        if self._t is None:
            self._t = now
        self._held.append((now, self.volts(codes, dirs)))

    def _step_to(self, t, rounding, budget):
        """Step towards ``t`` within ``budget[0]`` substeps; return True once there."""
        n = rounding((t - self._t) / self.h)
        k = min(n, budget[0])
        if k > 0:
            self.plant.step(self.u, k * self.h)
            self._t += k * self.h
            self.steps += k
            budget[0] -= k
        return k >= n

    def advance(self, now, max_steps=None):
        """Step the plant to ``now`` [s] (within a substep), each change from its instant.

        At most ``max_steps`` substeps (None: all); return True if the plant is
        still behind ``now`` (the board answers what came in, then calls again).
        """
        if self._t is None:
            self._t = now
        if now - self._t > MAX_CATCH_UP_S:
            lost = now - self._t - MAX_CATCH_UP_S
            self.lagged_s += lost
            self._t += lost
        budget = [math.inf if max_steps is None else int(max_steps)]
        while self._held:
            t_w, u = self._held[0]
            if not self._step_to(t_w, round, budget):
                return True
            self.u = u
            self._held.pop(0)
        return not self._step_to(now, math.floor, budget)

    def _raw(self, now):
        st = self.plant.state()
        lead = 0.0 if self._t is None else now - self._t
        q = (st.q1 + st.w1 * lead, st.q2 + st.w2 * lead, st.q3 + st.w3 * lead)
        return [math.floor(a / self.rpc + self.phase) * s for a, s in zip(q, self.signs)]

    def counts(self, now):
        """Return the three counters at ``now`` [s] (signed, since the last `zero`)."""
        return [c - o for c, o in zip(self._raw(now), self._offset)]

    def zero(self, now):
        """Clear the counters at ``now`` (a board reset); the robot is where it is."""
        self._offset = self._raw(now)

    def summary(self):
        """Return what the plant did: time [s], true pose, substeps, lagged time [s]."""
        x, y, th = (float(v) for v in self.plant.pose())
        return {"plant_t_s": float(self.plant.t), "pose": [x, y, th], "steps": self.steps,
                "lagged_s": self.lagged_s, "substep_s": self.h}


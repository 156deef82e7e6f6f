"""An emulated serial bridge board on a real pseudo-terminal pair.

The board side of docs/serial_protocol.md, run in a thread on the master
end of ``os.openpty()``; the backend opens the slave's tty path with
pyserial exactly as it opens ``/dev/ttyACM0`` on the robot. Faults can be
injected on the board's transmit side (random garbage bytes, dropped bytes,
flipped bits) and the board can go silent. Its encoders turn in proportion
to the applied codes, so counts move when the outputs do; or, given a
``plant`` (`omni_polar_hw.emulation.board_plant.BoardPlant`, e.g. a plant
family draw), the codes' voltages drive that plant on the board's own clock
and the counters count its wheels.

Board faults, triggered by the test: `BoardEmulator.reset` (the counters go
to 0 and the board answers NOT_CONFIGURED until configured again, its
outputs off as at power-up) and `BoardEmulator.unplug` (the pty goes away and
a new one comes back after a while). With ``link`` the port is a symlink to
the pty, as udev's ``/dev/serial/by-id`` names are, so a replug comes back
under the same path. Unplugged, the board keeps its own supply: its watchdog
zeroes the outputs ``watchdog_ms`` after the last feed (`watchdog_trip_times`).
"""

import contextlib
import os
import random
import select
import threading
import time
import tty

from omni_polar_hw.backends.protocol import FrameParser, MsgType, NackCode, Status, pack
from omni_polar_hw.emulation.board_plant import CHUNK_STEPS, WAKE_S

_WRAP = 1 << 32
_TYPES = {int(t): t for t in MsgType}
_CONFIGURED, _TRIPPED = int(Status.CONFIGURED), int(Status.WATCHDOG_TRIPPED)


class BoardEmulator:
    """The microcontroller bridge, emulated.

    Parameters
    ----------
    counts_per_code_s : float
        Encoder speed [counts/s] per DAC code away from the zero code.
    seed : int
        Seed of the fault injector.
    link : str or path, optional
        If given, ``port`` is this path: a symlink to the pty, remade at a replug.
    plant : BoardPlant or None
        The robot behind the outputs and counters (``counts_per_code_s`` then
        unused); stepped after each answer and every `board_plant.WAKE_S`.
        None (default): the counts follow the codes.

    Attributes
    ----------
    port : str
        TTY path for the host side.
    noise_prob, drop_prob, flip_prob : float
        Per response: probability of prepending 1-20 random bytes; per
        byte: probability of dropping it / flipping one of its bits.
    silent : bool
        When True the board reads but never answers.
    journal : list or None
        When a list, each counter latch and outputs set is noted in it as
        ``(monotonic time [s], type)`` (``MsgType.GET_COUNTS`` / ``SET_OUTPUTS``
        as ints): the instants themselves, on the board's side of the link,
        where the host sees only the round trips. None (default): nothing noted.
    watchdog_trip_times : list of (float, float)
        ``(last feed, trip)`` monotonic instants [s] of each watchdog trip.
    plugged : bool
        False between `unplug` and the replug.
    resets : int
        `reset` calls so far.
    """

    def __init__(self, counts_per_code_s=10.0, seed=1, link=None, plant=None):
        self.plant = plant
        self._behind = False  # the plant is behind the board's clock
        self.link = None if link is None else os.fspath(link)
        self._open_pty()
        self.port = self.link or self.tty
        self.plugged = True
        self._replug_at = None
        self._wake_r, self._wake_w = os.pipe()
        self.watchdog_trip_times = []
        self.resets = 0
        self.counts_per_code_s = counts_per_code_s
        self.rng = random.Random(seed)
        self.noise_prob = 0.0
        self.drop_prob = 0.0
        self.flip_prob = 0.0
        self.silent = False
        self.journal = None
        self.counts = [0.0, 0.0, 0.0]
        self.zero_codes = (0, 0, 0)
        self.zero_dirs = 0
        self.codes = None  # None: outputs at power-up state (off)
        self.dirs = 0
        self.watchdog_s = 0.25
        self.configured = False
        self.tripped = False
        self.watchdog_trips = 0
        self.received = {t: 0 for t in MsgType}
        self._last_feed = time.monotonic()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._parser = FrameParser()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._last_t = self._now = time.monotonic()

    def _open_pty(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line discipline: a plain byte pipe
        self.tty = os.ttyname(self.slave)
        if self.link is not None:
            tmp = f"{self.link}.new"
            if os.path.lexists(tmp):
                os.remove(tmp)
            os.symlink(self.tty, tmp)
            os.replace(tmp, self.link)  # atomic: the path names the old pty or the new one

    def _close_pty(self):
        if self.link is not None and os.path.lexists(self.link):
            os.remove(self.link)
        for fd in (self.master, self.slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.master = self.slave = None

    # -- faults a test triggers ------------------------------------------------
    def reset(self):
        """Reset the board now: counters to 0, unconfigured, outputs off (power-up)."""
        with self._lock:
            self.counts = [0.0, 0.0, 0.0]
            if self.plant is not None:
                self.plant.zero(time.monotonic())
            self.configured = False
            self.tripped = False
            self._set_outputs(None, 0)
            self.resets += 1

    def unplug(self, for_s):
        """Unplug the cable now; the port (and ``link``) comes back after ``for_s`` [s].

        The board stays powered (its watchdog runs on) and configured, its counts
        unchanged by the replug. Returns once the pty is gone.
        """
        with self._lock:
            self._replug_at = time.monotonic() + float(for_s)
            self.plugged = False
        os.write(self._wake_w, b"u")
        deadline = time.monotonic() + 1.0
        while self.master is not None and time.monotonic() < deadline:
            time.sleep(0.001)

    def start(self):
        """Start the board's thread."""
        self._thread.start()
        return self

    def stop(self):
        """Stop the thread and close both pty ends."""
        self._stop.set()
        os.write(self._wake_w, b"s")
        self._thread.join(timeout=1.0)
        self._close_pty()
        for fd in (self._wake_r, self._wake_w):
            os.close(fd)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        return False

    def outputs(self):
        """Return ``(codes, direction bits)`` as applied now."""
        with self._lock:
            return self.codes, self.dirs

    def raw_counts(self):
        """Return the counts as the board would report them (uint32)."""
        with self._lock:
            if self.plant is not None:
                self.counts = self.plant.counts(time.monotonic())
            return tuple(int(c) % _WRAP for c in self.counts)

    # -- the board's main loop -------------------------------------------------
    def _run(self):
        while not self._stop.is_set():
            fds = [self._wake_r] if self.master is None else [self.master, self._wake_r]
            try:
                r, _, _ = select.select(fds, [], [], self._wait_s())
            except (OSError, ValueError):
                return
            now = self._now = time.monotonic()
            with self._lock:
                self._integrate(now)
                if self.configured and now - self._last_feed > self.watchdog_s:
                    if not self.tripped:
                        self.watchdog_trips += 1
                        self.watchdog_trip_times.append((self._last_feed, now))
                    self.tripped = True
                    self._set_outputs(self.zero_codes, self.zero_dirs, now)
                plug = self._replug_at
            if self._wake_r in r:
                os.read(self._wake_r, 64)
            if plug is not None and self.master is not None and not self.plugged:
                self._close_pty()  # unplugged: the host's fd sees the hang-up
            if plug is not None and self.master is None and now >= plug:
                self._open_pty()
                with self._lock:
                    self._replug_at, self.plugged = None, True
                self._parser.reset()
            if self.master is None or self.master not in r:
                self._step_plant()
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for f in self._parser.feed(data):
                reply = self._handle(f)
                if reply is not None and not self.silent:
                    self._send(reply)
            self._step_plant()  # after the answers: off the host's round trip

    def _step_plant(self):
        if self.plant is not None:
            with self._lock:
                self._behind = self.plant.advance(time.monotonic(), CHUNK_STEPS)

    def _wait_s(self):
        """How long to wait for bytes [s]: until the watchdog's deadline, at most 50 ms.

        A board does nothing between requests but watch that deadline; waking
        only for it (not every few ms) keeps this thread off the cores the
        process under test runs on. Counts are integrated at each wake (the
        codes are constant in between, so the counts are the same).
        """
        if self._behind:
            return 0.0  # the plant is behind: look at the port, then step on
        cap = 0.05 if self.plant is None else WAKE_S
        if self._replug_at is not None:
            cap = min(cap, max(self._replug_at - time.monotonic(), 0.0) + 1e-4)
        if not self.configured or self.tripped:
            return cap
        left = self._last_feed + self.watchdog_s - time.monotonic()
        return min(cap, max(left, 0.0) + 1e-4)

    def _set_outputs(self, codes, dirs, now=None):
        changed = (codes, dirs) != (self.codes, self.dirs)
        self.codes, self.dirs = codes, dirs
        if self.plant is not None and changed:  # the plant holds each voltage until changed
            self.plant.hold(time.monotonic() if now is None else now, codes, dirs)

    def _integrate(self, now):
        dt, self._last_t = now - self._last_t, now
        if self.plant is not None:
            return  # counted when latched (GET_COUNTS, raw_counts)
        if self.codes is None:
            return
        for i in range(3):
            sign = -1.0 if (self.dirs >> i) & 1 != (self.zero_dirs >> i) & 1 else 1.0
            self.counts[i] += sign * (self.codes[i] - self.zero_codes[i]) \
                * self.counts_per_code_s * dt

    def _status(self):
        # Plain ints: the board answers each request with it (IntFlag operations are slow).
        return (_CONFIGURED if self.configured else 0) | (_TRIPPED if self.tripped else 0)

    def _handle(self, f):
        t = _TYPES.get(f.type)
        if t is None:
            return pack(MsgType.NACK, f.seq, f.type, NackCode.UNKNOWN_TYPE)
        self.received[t] += 1
        try:
            vals = f.values()
        except Exception:
            return pack(MsgType.NACK, f.seq, f.type, NackCode.BAD_LENGTH)
        with self._lock:
            if t is MsgType.CONFIGURE:
                self.zero_codes, self.zero_dirs = tuple(vals[:3]), vals[3]
                self.watchdog_s = vals[4] / 1000.0
                self.configured = True
                self._set_outputs(self.zero_codes, self.zero_dirs)
                self._last_feed = time.monotonic()
                return pack(MsgType.CONFIGURE_ACK, f.seq, self._status())
            if not self.configured:
                return pack(MsgType.NACK, f.seq, f.type, NackCode.NOT_CONFIGURED)
            if t is MsgType.GET_COUNTS:
                if self.plant is not None:
                    self.counts = self.plant.counts(self._now)
                if self.journal is not None:  # latched when the counts were integrated
                    self.journal.append((self._now, f.type))
                c = [int(x) % _WRAP for x in self.counts]
                return pack(MsgType.COUNTS, f.seq, *c, self._status())
            if t is MsgType.SET_OUTPUTS:
                self._set_outputs(tuple(vals[:3]), vals[3])
                self.tripped = False
                self._last_feed = time.monotonic()
                if self.journal is not None:
                    self.journal.append((self._last_feed, f.type))
                return pack(MsgType.OUTPUTS_ACK, f.seq, self._status())
            if t is MsgType.HEARTBEAT:
                self._last_feed = time.monotonic()
                return pack(MsgType.HEARTBEAT_ACK, f.seq, self._status())
        return pack(MsgType.NACK, f.seq, f.type, NackCode.UNKNOWN_TYPE)

    def _send(self, frame):
        if self.noise_prob or self.drop_prob or self.flip_prob:
            frame = self._corrupt(frame)
        try:
            os.write(self.master, frame)
        except (OSError, TypeError):
            pass

    def _corrupt(self, frame):
        """Return ``frame`` with the injected faults (a pass over its bytes: only then)."""
        out = bytearray()
        if self.noise_prob and self.rng.random() < self.noise_prob:
            out += bytes(self.rng.randrange(256) for _ in range(self.rng.randint(1, 20)))
        for b in frame:
            if self.drop_prob and self.rng.random() < self.drop_prob:
                continue
            if self.flip_prob and self.rng.random() < self.flip_prob:
                b ^= 1 << self.rng.randrange(8)
            out.append(b)
        return bytes(out)

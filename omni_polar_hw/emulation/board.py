"""An emulated serial bridge board on a real pseudo-terminal pair.

The board side of docs/serial_protocol.md, run in a thread on the master
end of ``os.openpty()``; the backend opens the slave's tty path with
pyserial exactly as it opens ``/dev/ttyACM0`` on the robot. Faults can be
injected on the board's transmit side (random garbage bytes, dropped bytes,
flipped bits) and the board can go silent. Its encoders turn in proportion
to the applied codes, so counts move when the outputs do.
"""

import os
import random
import select
import threading
import time
import tty

from omni_polar_hw.backends.protocol import FrameParser, MsgType, NackCode, Status, pack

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
    """

    def __init__(self, counts_per_code_s=10.0, seed=1):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line discipline: a plain byte pipe
        self.port = os.ttyname(self.slave)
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

    def start(self):
        """Start the board's thread."""
        self._thread.start()
        return self

    def stop(self):
        """Stop the thread and close both pty ends."""
        self._stop.set()
        self._thread.join(timeout=1.0)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass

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
            return tuple(int(c) % _WRAP for c in self.counts)

    # -- the board's main loop -------------------------------------------------
    def _run(self):
        while not self._stop.is_set():
            try:
                r, _, _ = select.select([self.master], [], [], self._wait_s())
            except (OSError, ValueError):
                return
            now = self._now = time.monotonic()
            with self._lock:
                self._integrate(now)
                if self.configured and now - self._last_feed > self.watchdog_s:
                    if not self.tripped:
                        self.watchdog_trips += 1
                    self.tripped = True
                    self.codes, self.dirs = self.zero_codes, self.zero_dirs
            if not r:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for f in self._parser.feed(data):
                reply = self._handle(f)
                if reply is not None and not self.silent:
                    self._send(reply)

    def _wait_s(self):
        """How long to wait for bytes [s]: until the watchdog's deadline, at most 50 ms.

        A board does nothing between requests but watch that deadline; waking
        only for it (not every few ms) keeps this thread off the cores the
        process under test runs on. Counts are integrated at each wake (the
        codes are constant in between, so the counts are the same).
        """
        if not self.configured or self.tripped:
            return 0.05
        left = self._last_feed + self.watchdog_s - time.monotonic()
        return min(0.05, max(left, 0.0) + 1e-4)

    def _integrate(self, now):
        dt, self._last_t = now - self._last_t, now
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
                self.codes, self.dirs = self.zero_codes, self.zero_dirs
                self._last_feed = time.monotonic()
                return pack(MsgType.CONFIGURE_ACK, f.seq, self._status())
            if not self.configured:
                return pack(MsgType.NACK, f.seq, f.type, NackCode.NOT_CONFIGURED)
            if t is MsgType.GET_COUNTS:
                if self.journal is not None:  # latched when the counts were integrated
                    self.journal.append((self._now, f.type))
                c = [int(x) % _WRAP for x in self.counts]
                return pack(MsgType.COUNTS, f.seq, *c, self._status())
            if t is MsgType.SET_OUTPUTS:
                self.codes, self.dirs = tuple(vals[:3]), vals[3]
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
        except OSError:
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

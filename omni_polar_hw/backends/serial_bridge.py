"""The ``serial`` backend: a microcontroller board that owns counters and outputs.

Request/response over a tty opened by pyserial, with the framing of `protocol`
(docs/serial_protocol.md). Every request gets a fresh sequence number and
only a response with that number (and the matching type) is accepted, so a
late answer to an earlier attempt can never be mistaken for the current
one. A request is retried ``retries`` times after ``timeout_s`` each; after
that the backend raises `BackendError` and the node stops the robot.

Board faults a reopen mends are `RecoverableError`: a board that answers
unconfigured (NACK NOT_CONFIGURED, or a status without CONFIGURED: it was
reset) is ``BoardFault.RESET``; a port that fails or hangs up (unplugged) or
a board that no longer answers is ``BoardFault.LINK_LOST``.
"""

import os
import select
import time
from dataclasses import dataclass

from omni_polar_hw.backends.base import (
    Backend,
    BackendError,
    BackendHealth,
    BackendStatus,
    BoardFault,
    RecoverableError,
)
from omni_polar_hw.backends.protocol import FrameParser, MsgType, NackCode, Status, pack


@dataclass(frozen=True)
class SerialConfig:
    """Serial link settings.

    Attributes
    ----------
    port : str
        TTY path (``/dev/ttyACM0`` on the robot).
    baudrate : int
    timeout_s : float
        Wait for one response [s] before retrying.
    retries : int
        Extra attempts per request.
    watchdog_ms : int
        Board-side watchdog sent at open: no SET_OUTPUTS or HEARTBEAT for
        this long and the board applies the zero codes by itself.
    heartbeat_s : float
        The backend sends a HEARTBEAT when nothing fed the watchdog for this long.
    """

    port: str = "/dev/ttyACM0"
    baudrate: int = 115200
    timeout_s: float = 0.02
    retries: int = 2
    watchdog_ms: int = 250
    heartbeat_s: float = 0.1


class SerialBackend(Backend):
    """Counts and outputs through the serial bridge.

    Parameters
    ----------
    config : SerialConfig
    zero : omni_polar_hw.outputs.DacCommand
        The 0 V command; sent at open so the board's watchdog knows what
        "stop" means for this map.
    """

    name = "serial"
    latch_fraction = 0.5  # the board latches on the request: half the round trip in
    apply_fraction = 0.5  # and sets its outputs on SET_OUTPUTS's arrival, then acknowledges

    def __init__(self, config, zero):
        self.config = config
        self.zero = zero
        self._ser = None
        self._fd = None
        self._poll = None
        self._parser = FrameParser()
        self._seq = 0
        self._last_feed = -1e9
        self.stats = {"requests": 0, "retries": 0, "nacks": 0, "timeouts": 0,
                      "watchdog_trips": 0, "opens": 0}
        self._configured = False  # the board acknowledged our CONFIGURE since the open
        self._status = BackendStatus.CLOSED
        self._message = "not opened"
        self.board_status = Status.NONE
        self._status_raw = None  # the status byte of the last answer

    def open(self):
        """Open the tty and configure the board (zero codes, watchdog)."""
        import serial  # hardware import stays inside the backend

        c = self.config
        self._configured = False
        self._status_raw = None
        self.board_status = Status.NONE
        self._parser.reset()
        try:
            self._ser = serial.Serial(c.port, c.baudrate, timeout=0.002, write_timeout=0.1)
        except (serial.SerialException, OSError) as e:
            raise BackendError(f"cannot open serial port {c.port}: {e}") from e
        self._ser.reset_input_buffer()
        # pyserial opens and configures the tty; a request's bytes go through its file
        # descriptor directly (non-blocking, as pyserial leaves it): its read and write
        # loops cost several times the system calls when a sample starts with cold caches.
        self._fd = self._ser.fileno()
        self._poll = select.poll()
        self._poll.register(self._fd, select.POLLIN)
        z = self.zero
        self._request(MsgType.CONFIGURE, *z.codes, _bits(z.directions), int(c.watchdog_ms))
        self._configured = True
        self.stats["opens"] += 1
        self._last_feed = time.monotonic()
        self._status = BackendStatus.OK
        self._message = f"{c.port} at {c.baudrate} Bd"

    def _request(self, msg_type, *values):
        if self._ser is None:
            raise BackendError("serial backend not open")
        want = int(msg_type) | 0x80
        c = self.config
        self.stats["requests"] += 1
        for attempt in range(c.retries + 1):
            if attempt:
                self.stats["retries"] += 1
            self._seq = (self._seq + 1) & 0xFF
            frame = pack(msg_type, self._seq, *values)
            try:
                n = os.write(self._fd, frame)
                if n < len(frame):  # the output queue is full: pyserial waits it out
                    self._ser.write(frame[n:])
            except Exception as e:  # serial.SerialTimeoutException, OSError
                raise RecoverableError(BoardFault.LINK_LOST,
                                       f"write to {c.port} failed: {e}") from e
            deadline = time.monotonic() + c.timeout_s
            while True:
                left = deadline - time.monotonic()
                if left <= 0.0:
                    break
                try:
                    if not self._poll.poll(left * 1e3):
                        break
                    data = os.read(self._fd, 512)
                except BlockingIOError:
                    continue  # woken without data
                except OSError as e:
                    raise RecoverableError(BoardFault.LINK_LOST,
                                           f"read from {c.port} failed: {e}") from e
                if not data:
                    raise RecoverableError(BoardFault.LINK_LOST,
                                           f"read from {c.port} failed: the port closed")
                for f in self._parser.feed(data):
                    if f.seq != self._seq:
                        continue  # stale answer to an earlier attempt
                    if f.type == MsgType.NACK:
                        self.stats["nacks"] += 1
                        code = f.values()[1]
                        if code == NackCode.NOT_CONFIGURED and msg_type != MsgType.CONFIGURE:
                            raise RecoverableError(BoardFault.RESET, "board answers "
                                                   f"NOT_CONFIGURED to {MsgType(msg_type).name}:"
                                                   " it was reset")
                        raise BackendError(
                            f"board refused {MsgType(msg_type).name}: "
                            f"{NackCode(code).name if code in iter(NackCode) else code}")
                    if f.type == want:
                        try:
                            vals = f.values()
                        except Exception:
                            continue  # well framed but wrong size: treat as lost
                        self._note_status(vals[-1])
                        return vals
        self.stats["timeouts"] += 1
        self._status = BackendStatus.FAILED
        self._message = f"no answer to {MsgType(msg_type).name} after {c.retries + 1} attempts"
        raise RecoverableError(BoardFault.LINK_LOST, f"serial board on {c.port}: {self._message}")

    def _note_status(self, status):
        if status == self._status_raw:  # the same bits as the last answer (nearly always)
            return
        self._status_raw = status
        st = Status(status & 0x03)
        if self._configured and not st & Status.CONFIGURED:
            self.board_status = st
            raise RecoverableError(BoardFault.RESET, "board reports itself unconfigured: "
                                   "it was reset")
        if st & Status.WATCHDOG_TRIPPED and not self.board_status & Status.WATCHDOG_TRIPPED:
            self.stats["watchdog_trips"] += 1
        self.board_status = st

    def read_counts(self):
        """Return the three counts (the board's raw 32-bit values)."""
        if time.monotonic() - self._last_feed > self.config.heartbeat_s:
            self.heartbeat()
        return self._request(MsgType.GET_COUNTS)[:3]  # ints (struct's)

    def write_outputs(self, command):
        """Send the codes and direction bits (this also feeds the board's watchdog)."""
        self._request(MsgType.SET_OUTPUTS, *command.codes, _bits(command.directions))
        self._last_feed = time.monotonic()

    def heartbeat(self):
        """Feed the board's watchdog without changing the outputs."""
        self._request(MsgType.HEARTBEAT)
        self._last_feed = time.monotonic()

    def health(self):
        """OK, DEGRADED (retries or CRC errors seen), or FAILED."""
        errors = self.stats["retries"] + self._parser.crc_errors + self.stats["nacks"]
        st = self._status
        if st is BackendStatus.OK and errors:
            st = BackendStatus.DEGRADED
        details = {k: str(v) for k, v in self.stats.items()}
        details["crc_errors"] = str(self._parser.crc_errors)
        details["bytes_discarded"] = str(self._parser.discarded)
        return BackendHealth(st, self._message, errors, details)

    def close(self):
        """Close the tty (the node has written 0 V before)."""
        if self._ser is not None:
            try:
                self._ser.close()
            finally:
                self._ser = self._fd = self._poll = None
        self._status = BackendStatus.CLOSED


def _bits(flags):
    v = 0
    for i, d in enumerate(flags):
        if d:
            v |= 1 << i
    return v

"""Framing of the serial bridge protocol (docs/serial_protocol.md).

A frame is ``A5 5A type seq len payload[len] crc_hi crc_lo``; the CRC is
CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR;
check value 0x29B1 for ``b"123456789"``) over ``type seq len payload``.
`FrameParser` finds frames in a byte stream and resynchronises after
garbage: on a bad length or CRC it drops one byte and searches for the next
sync pair, so a corrupted length cannot swallow the following good frame.
"""

import binascii
import enum
import struct
from dataclasses import dataclass

SYNC = b"\xa5\x5a"
MAX_PAYLOAD = 32
HEADER = 5  # sync (2) + type + seq + len
OVERHEAD = HEADER + 2


class MsgType(enum.IntEnum):
    """Message types; a response is the request's type | 0x80."""

    CONFIGURE = 0x01  # host: 3 x u16 zero codes, u8 zero direction bits, u16 watchdog ms
    GET_COUNTS = 0x02  # host: empty
    SET_OUTPUTS = 0x03  # host: 3 x u16 codes, u8 direction bits
    HEARTBEAT = 0x04  # host: empty
    CONFIGURE_ACK = 0x81  # board: u8 status
    COUNTS = 0x82  # board: 3 x u32 counts, u8 status
    OUTPUTS_ACK = 0x83  # board: u8 status
    HEARTBEAT_ACK = 0x84  # board: u8 status
    NACK = 0xFF  # board: u8 rejected type, u8 NackCode


class NackCode(enum.IntEnum):
    """Why the board refused a well-framed request."""

    UNKNOWN_TYPE = 1
    BAD_LENGTH = 2
    NOT_CONFIGURED = 3
    BAD_VALUE = 4


class Status(enum.IntFlag):
    """Board status bits carried by every response."""

    NONE = 0
    CONFIGURED = 1
    WATCHDOG_TRIPPED = 2  # outputs were zeroed by the watchdog since the last SET_OUTPUTS


#: Payload layouts (little-endian) by message type.
LAYOUT = {
    MsgType.CONFIGURE: struct.Struct("<HHHBH"),
    MsgType.GET_COUNTS: struct.Struct("<"),
    MsgType.SET_OUTPUTS: struct.Struct("<HHHB"),
    MsgType.HEARTBEAT: struct.Struct("<"),
    MsgType.CONFIGURE_ACK: struct.Struct("<B"),
    MsgType.COUNTS: struct.Struct("<IIIB"),
    MsgType.OUTPUTS_ACK: struct.Struct("<B"),
    MsgType.HEARTBEAT_ACK: struct.Struct("<B"),
    MsgType.NACK: struct.Struct("<BB"),
}


def crc16_ccitt(data, crc=0xFFFF):
    """Return the CRC-16/CCITT-FALSE of ``data`` (bytes-like).

    ``binascii.crc_hqx`` is this CRC (poly 0x1021, unreflected) from a given
    start value, in C: each frame is checked twice on the sample's path.
    """
    return binascii.crc_hqx(data, crc)


@dataclass(frozen=True)
class Frame:
    """One decoded frame: ``type`` (int), ``seq`` (0-255) and ``payload`` (bytes)."""

    type: int
    seq: int
    payload: bytes

    def values(self):
        """Unpack the payload with the layout of its type (tuple)."""
        return _layout(self.type).unpack(self.payload)


def encode(msg_type, seq, payload=b""):
    """Return the bytes of one frame."""
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes((int(msg_type) & 0xFF, seq & 0xFF, len(payload))) + bytes(payload)
    crc = crc16_ccitt(body)
    return SYNC + body + bytes((crc >> 8, crc & 0xFF))


def pack(msg_type, seq, *values):
    """Encode a frame whose payload is ``values`` in the type's layout."""
    return encode(msg_type, seq, _layout(msg_type).pack(*values))


def _layout(msg_type):
    """Return the payload layout of a type (an int or `MsgType`); ValueError if unknown.

    Looked up by the number (an IntEnum hashes as its int): a frame is packed or
    unpacked twice per sample on each side, and building the enum costs more.
    """
    try:
        return LAYOUT[msg_type]
    except KeyError:
        raise ValueError(f"{msg_type!r} is not a message type") from None


class FrameParser:
    """Incremental frame finder with resynchronisation.

    Attributes
    ----------
    crc_errors : int
        Frames whose CRC did not match.
    discarded : int
        Bytes thrown away while hunting for sync.
    """

    def __init__(self):
        self._buf = bytearray()
        self.crc_errors = 0
        self.discarded = 0

    def reset(self):
        """Drop everything buffered."""
        self.discarded += len(self._buf)
        self._buf.clear()

    def feed(self, data):
        """Add received bytes; return the list of complete, valid `Frame`s."""
        self._buf += data
        out = []
        buf = self._buf
        while True:
            i = buf.find(SYNC)
            if i < 0:
                # Keep a trailing 0xA5: it may be the first half of a sync pair.
                keep = 1 if buf[-1:] == SYNC[:1] else 0
                self.discarded += len(buf) - keep
                del buf[: len(buf) - keep]
                break
            if i:
                self.discarded += i
                del buf[:i]
            if len(buf) < HEADER:
                break
            n = buf[4]
            if n > MAX_PAYLOAD:
                self.discarded += 1
                del buf[:1]
                continue
            if len(buf) < OVERHEAD + n:
                break
            body = bytes(buf[2: HEADER + n])
            crc = (buf[HEADER + n] << 8) | buf[HEADER + n + 1]
            if crc16_ccitt(body) != crc:
                self.crc_errors += 1
                self.discarded += 1
                del buf[:1]
                continue
            out.append(Frame(body[0], body[1], body[3:]))
            del buf[: OVERHEAD + n]
        return out

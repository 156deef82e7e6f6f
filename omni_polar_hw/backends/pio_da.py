"""ICP DAS PIO-DA4/DA8/DA16 analogue outputs by register.

From the ICP DAS ``ixpio`` Linux driver (Reed Lai, GPL, 2002-2011):
``_pioda16.h`` gives the register offsets used as defaults here — reset
control (board enable) +0x00, DAC chip selects +0xE0/+0xE4/+0xE8/+0xEC,
DA low byte +0xF0, DA high byte +0xF4, digital output low/high byte
+0xF8/+0xFC — and ``BOARD_IO_ENABLE = 0x11`` (bit 0 enables the board's
I/O, bit 4 stretches the bus write cycle to 5 clocks "which ensures the DAC
data latching"). Its analogue-out routine writes the low 8 data bits to DAL,
``(channel << 6) | (data >> 8)`` to DAH (14-bit data, so 6 high data bits
and the channel-in-chip in bits 6-7), then a dummy write to
``base + 0xE0 + (channel & 0x0C)`` to strobe the DAC chip of that channel.
"""

from dataclasses import dataclass

from omni_polar_control.core.errors import ParameterError


@dataclass(frozen=True)
class PioDaWiring:
    """Register offsets and channel assignment of the DAC card.

    Attributes
    ----------
    enable_reg, enable_value : int
        Reset-control register and the value that enables the board (0x11).
    dal, dah : int
        DA low-byte and high-byte registers.
    strobe_base : int
        Offset of the first DAC chip select (four channels per chip,
        4 bytes apart).
    dout_low : int
        Digital output low byte (direction bits in magnitude mode).
    channels : tuple of int
        DAC channel of wheels 1, 2, 3.
    direction_bits : tuple of int
        Bit of ``dout_low`` for each wheel's direction input.
    bits : int
        DAC resolution (14).
    """

    enable_reg: int = 0x00
    enable_value: int = 0x11
    dal: int = 0xF0
    dah: int = 0xF4
    strobe_base: int = 0xE0
    dout_low: int = 0xF8
    channels: tuple = (0, 1, 2)
    direction_bits: tuple = (0, 1, 2)
    bits: int = 14

    def __post_init__(self):
        if len(self.channels) != 3 or not all(0 <= c < 16 for c in self.channels):
            raise ParameterError("channels", self.channels, "must be 3 channels in 0..15")
        if len(self.direction_bits) != 3 or not all(0 <= b < 8 for b in self.direction_bits):
            raise ParameterError("direction_bits", self.direction_bits, "must be 3 bits 0..7")


class PioDa:
    """Write DAC codes and direction bits through a port-I/O object.

    Parameters
    ----------
    io : object
        Port I/O seam with ``inb(addr)`` and ``outb(addr, value)``.
    base : int
        I/O base address of the DAC card.
    wiring : PioDaWiring
    """

    def __init__(self, io, base, wiring=None):
        self.io = io
        self.base = int(base)
        self.w = wiring or PioDaWiring()
        self._dout = 0

    def init(self):
        """Enable the board's I/O."""
        self.io.outb(self.base + self.w.enable_reg, self.w.enable_value)

    def write_code(self, channel, code):
        """Write one ``code`` (0 .. 2**bits - 1) to DAC ``channel``."""
        limit = (1 << self.w.bits) - 1
        code = int(code)
        if not 0 <= code <= limit:
            raise ParameterError("code", code, f"must be in [0, {limit}]")
        b = self.base
        self.io.outb(b + self.w.dal, code & 0xFF)
        self.io.outb(b + self.w.dah, ((channel & 0x03) << 6) | ((code >> 8) & 0x3F))
        self.io.outb(b + self.w.strobe_base + (channel & 0x0C), 0)

    def write_directions(self, directions):
        """Set the direction bit of each wheel (other bits of the port unchanged)."""
        v = self._dout
        for bit, d in zip(self.w.direction_bits, directions):
            v = (v | (1 << bit)) if d else (v & ~(1 << bit))
        self._dout = v & 0xFF
        self.io.outb(self.base + self.w.dout_low, self._dout)

    def write(self, command):
        """Write a `omni_polar_hw.outputs.DacCommand` (directions first, then codes)."""
        self.write_directions(command.directions)
        for ch, code in zip(self.w.channels, command.codes):
            self.write_code(ch, code)

"""HCTL-2032 quadrature counters on a parallel DIO card: wiring and read sequence.

Chip behaviour relied on (Avago/Broadcom HCTL-2032 datasheet, as summarised
in docs/hardware_notes.md and used by the robogaia MegaEncoderCounter
driver): each chip has X and Y 32-bit counters and one 8-bit tri-state bus.
X/Y low selects X. OE low (active low) inhibits the output latch of the
selected axis, so the four bytes read belong to one snapshot while the
counter keeps counting; the byte on the bus is chosen by SEL1/SEL2:
(L, H) MSB, (H, H) 2nd, (L, L) 3rd, (H, L) LSB. OE high releases the latch.
RSTX/RSTY are active-low clears. Count mode 4X is EN1 = H, EN2 = L.

The card side (an inference about the robot's wiring, all configurable): an
8255-compatible DIO card such as the ICP DAS PIO-D48, whose first 8255 has
port A at +0xC0, B at +0xC4, C at +0xC8 and the control word at +0xCC, and
whose board I/O is enabled by writing 1 to +0x00 (ICP DAS ixpio driver,
``_piod48.h``). Port A reads the shared data bus; port B drives SEL1, SEL2,
X/Y and the OE of each chip; port C drives the resets and EN1/EN2. The
control word 0x90 sets 8255 mode 0 with A as input, B and C as outputs.
"""

import time
from dataclasses import dataclass

from omni_polar_control.core.errors import ParameterError

#: SEL1, SEL2 levels for the bytes, most significant first (datasheet table).
BYTE_SELECT = ((0, 1), (1, 1), (0, 0), (1, 0))


@dataclass(frozen=True)
class Hctl2032Wiring:
    """Where the chips' pins sit on the DIO card (offsets from the card base).

    Attributes
    ----------
    enable_reg, enable_value : int
        Board-enable register and value (PIO-D48: +0x00, 0x01).
    data_port : int
        Input port wired to D0..D7 of every chip (shared, tri-stated by OE).
    control_port : int
        Output port holding SEL1, SEL2, X/Y and the OE lines.
    aux_port : int
        Output port holding the reset lines and EN1/EN2.
    config_port, config_word : int
        8255 control-word register and the word written at open.
    sel1_bit, sel2_bit, xy_bit : int
        Bits of ``control_port``.
    oe_bits : tuple of int
        Bit of ``control_port`` driving each chip's OE (active low).
    rst_bits : tuple of (int, int)
        Bits of ``aux_port`` driving each chip's RSTX, RSTY (active low).
    en1_bit, en2_bit : int
        Bits of ``aux_port`` for the count mode (-1: hard-wired on the board).
    wheels : tuple of (chip, axis)
        Counter of wheels 1, 2, 3 (axis 0 = X, 1 = Y).
    """

    enable_reg: int = 0x00
    enable_value: int = 0x01
    data_port: int = 0xC0
    control_port: int = 0xC4
    aux_port: int = 0xC8
    config_port: int = 0xCC
    config_word: int = 0x90
    sel1_bit: int = 0
    sel2_bit: int = 1
    xy_bit: int = 2
    oe_bits: tuple = (3, 4)
    rst_bits: tuple = ((0, 1), (2, 3))
    en1_bit: int = 4
    en2_bit: int = 5
    wheels: tuple = ((0, 0), (0, 1), (1, 0))

    def __post_init__(self):
        if len(self.wheels) != 3:
            raise ParameterError("wheels", self.wheels, "must name 3 (chip, axis) pairs")
        for chip, axis in self.wheels:
            if not 0 <= chip < len(self.oe_bits) or axis not in (0, 1):
                raise ParameterError("wheels", self.wheels, "has an unknown chip or axis")
        if len(self.rst_bits) != len(self.oe_bits):
            raise ParameterError("rst_bits", self.rst_bits, "needs one pair per chip")
        bits = [self.sel1_bit, self.sel2_bit, self.xy_bit, *self.oe_bits]
        if len(set(bits)) != len(bits) or not all(0 <= b < 8 for b in bits):
            raise ParameterError("oe_bits", bits, "control bits must be distinct, 0..7")

    @property
    def n_chips(self):
        """Number of chips on the bus."""
        return len(self.oe_bits)


def _spin(seconds):
    # Busy-wait: sleep() cannot do microseconds, and the chip only needs a few
    # of its clock periods per step.
    if seconds > 0:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            pass


class Hctl2032Bus:
    """Drive the chips through a port-I/O object (``inb(addr)``, ``outb(addr, v)``).

    Parameters
    ----------
    io : object
        Port I/O seam: `omni_polar_hw.backends.pio.DevPort` on the robot,
        `omni_polar_hw.emulation.registers.PortBus` in tests.
    base : int
        I/O base address of the DIO card.
    wiring : Hctl2032Wiring
    settle_s : float
        Extra wait after each control change [s]. Each port access is a
        system call of about a microsecond, which already spans many periods
        of the chips' clock (up to 33 MHz); raise this for a slow clock.
    """

    def __init__(self, io, base, wiring=None, settle_s=0.0):
        self.io = io
        self.base = int(base)
        self.w = wiring or Hctl2032Wiring()
        self.settle_s = float(settle_s)
        self._ctl = 0
        self._aux = 0

    def _idle_control(self):
        v = 0
        for b in self.w.oe_bits:
            v |= 1 << b  # every OE high: all buses tri-stated
        return v

    def _write_ctl(self, value):
        self._ctl = value & 0xFF
        self.io.outb(self.base + self.w.control_port, self._ctl)
        _spin(self.settle_s)

    def _write_aux(self, value):
        self._aux = value & 0xFF
        self.io.outb(self.base + self.w.aux_port, self._aux)
        _spin(self.settle_s)

    def init(self, reset=True):
        """Enable the card, set port directions, 4X mode, and (optionally) clear the counters."""
        w = self.w
        self.io.outb(self.base + w.enable_reg, w.enable_value)
        self.io.outb(self.base + w.config_port, w.config_word)
        self._write_ctl(self._idle_control())
        aux = 0
        for rx, ry in w.rst_bits:
            aux |= (1 << rx) | (1 << ry)  # resets released (active low)
        if w.en1_bit >= 0:
            aux |= 1 << w.en1_bit  # EN1 = H, EN2 = L: 4X
        if w.en2_bit >= 0:
            aux &= ~(1 << w.en2_bit)
        self._write_aux(aux)
        if reset:
            self.reset_counters()

    def reset_counters(self):
        """Pulse every RSTX/RSTY low, then high."""
        low = self._aux
        for rx, ry in self.w.rst_bits:
            low &= ~((1 << rx) | (1 << ry))
        high = self._aux
        self._write_aux(low)
        self._write_aux(high)

    def read_axis(self, chip, axis):
        """Return the 32-bit count of ``chip``'s axis (0 = X, 1 = Y) as an unsigned int."""
        w = self.w
        ctl = self._idle_control()
        if axis:
            ctl |= 1 << w.xy_bit
        s1, s2 = BYTE_SELECT[0]
        ctl |= (s1 << w.sel1_bit) | (s2 << w.sel2_bit)
        self._write_ctl(ctl)  # X/Y and SEL settle with OE still high
        ctl &= ~(1 << w.oe_bits[chip])
        self._write_ctl(ctl)  # OE low: the latch holds this axis's count
        value = 0
        data = self.base + w.data_port
        sel_mask = (1 << w.sel1_bit) | (1 << w.sel2_bit)
        for i, (s1, s2) in enumerate(BYTE_SELECT):
            if i:
                self._write_ctl((ctl & ~sel_mask) | (s1 << w.sel1_bit) | (s2 << w.sel2_bit))
            value = (value << 8) | (self.io.inb(data) & 0xFF)
        self._write_ctl(self._idle_control())  # OE high: latch released
        return value

    def read_wheels(self):
        """Return the three wheels' counts (unsigned 32-bit ints) as a tuple."""
        return tuple(self.read_axis(chip, axis) for chip, axis in self.w.wheels)

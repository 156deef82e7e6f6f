"""Register-level emulation of the DIO card with HCTL-2032 chips and of a PIO-DA card.

These behave like the chips, so a driver that gets the sequence wrong reads
wrong numbers: the data bus is tri-stated (reads 0xFF through the pull-ups)
unless a chip's OE is low; SEL1/SEL2 multiplex the bytes; the count is
latched on OE's falling edge while the counter keeps counting; the
counters wrap at 32 bits; RST low clears them; the count mode pins divide
the quadrature edges (4X, 2X, 1X; both low = illegal, no counting); a card
ignores I/O until its board-enable register is written. The wiring is the
one of `Hctl2032Wiring` / `PioDaWiring`, so tests can rewire both sides.
"""

import math

from omni_polar_hw.backends.hctl2032 import Hctl2032Wiring
from omni_polar_hw.backends.pio_da import PioDaWiring

_WRAP = 1 << 32


class Hctl2032Chip:
    """One HCTL-2032: two axes, an output latch per axis, and its pins."""

    def __init__(self):
        self.count = [0, 0]
        self._edges = [0, 0]  # quadrature edges not yet turned into counts
        self.latch = [None, None]
        self.oe = 1
        self.xy = 0
        self.sel = (0, 0)
        self.rst = [1, 1]
        self.en = (1, 0)  # 4X
        self.violations = []

    def edges_per_count(self):
        """Quadrature edges per count in the current mode (None if illegal)."""
        return {(1, 0): 1, (0, 1): 2, (1, 1): 4}.get(self.en)

    def move(self, axis, edges):
        """Turn the encoder of ``axis`` by ``edges`` quadrature edges (signed)."""
        k = self.edges_per_count()
        if k is None or not self.rst[axis]:
            return
        self._edges[axis] += int(edges)
        inc = math.floor(self._edges[axis] / k)
        self._edges[axis] -= inc * k
        self.count[axis] = (self.count[axis] + inc) % _WRAP

    def set_pins(self, oe, xy, sel, rst, en):
        """Apply new pin levels (edges are detected here)."""
        if oe == 0 and self.oe == 1:
            self.latch[xy] = self.count[xy]  # falling OE: inhibit, hold the snapshot
        if oe == 1 and self.oe == 0:
            self.latch = [None, None]
        if oe == 0 and self.oe == 0 and xy != self.xy:
            self.violations.append("X/Y changed while OE low")
        for a in (0, 1):
            if not rst[a]:
                self.count[a] = 0
                self._edges[a] = 0
        if en == (0, 0) and self.en != (0, 0):
            self.violations.append("illegal count mode EN1 = EN2 = L")
        self.oe, self.xy, self.sel, self.rst, self.en = oe, xy, tuple(sel), list(rst), tuple(en)

    def bus(self):
        """Return the byte driven on the bus, or None when tri-stated."""
        if self.oe:
            return None
        value = self.latch[self.xy]
        if value is None:  # only if X/Y moved under OE: the live, torn value
            value = self.count[self.xy]
        shift = {(0, 1): 24, (1, 1): 16, (0, 0): 8, (1, 0): 0}[self.sel]
        return (value >> shift) & 0xFF


class DioCardEmulator:
    """An 8255-based DIO card (PIO-D48 layout by default) with HCTL-2032s on it.

    Parameters
    ----------
    wiring : Hctl2032Wiring
    """

    size = 0x100

    def __init__(self, wiring=None):
        self.w = wiring or Hctl2032Wiring()
        self.chips = [Hctl2032Chip() for _ in range(self.w.n_chips)]
        self.enabled = False
        self.ports = {self.w.control_port: 0xFF, self.w.aux_port: 0xFF}
        self.configured = False
        self.violations = []

    def move_wheel(self, wheel, edges):
        """Turn wheel ``wheel``'s encoder by ``edges`` quadrature edges."""
        chip, axis = self.w.wheels[wheel]
        self.chips[chip].move(axis, edges)

    def wheel_count(self, wheel):
        """Return the live count of a wheel (what the chip holds now)."""
        chip, axis = self.w.wheels[wheel]
        return self.chips[chip].count[axis]

    def _drive(self):
        w = self.w
        if not self.configured:
            return  # 8255 after reset: every port is an input, pins float
        ctl, aux = self.ports[w.control_port], self.ports[w.aux_port]

        def bit(v, b):
            return (v >> b) & 1

        en = (bit(aux, w.en1_bit) if w.en1_bit >= 0 else 1,
              bit(aux, w.en2_bit) if w.en2_bit >= 0 else 0)
        for i, chip in enumerate(self.chips):
            rx, ry = w.rst_bits[i]
            chip.set_pins(
                bit(ctl, w.oe_bits[i]), bit(ctl, w.xy_bit),
                (bit(ctl, w.sel1_bit), bit(ctl, w.sel2_bit)),
                [bit(aux, rx), bit(aux, ry)], en,
            )

    def write(self, offset, value):
        """Handle a port write at ``offset`` from the card base."""
        w = self.w
        if offset == w.enable_reg:
            self.enabled = bool(value & 1)
            return
        if not self.enabled:
            return
        if offset == w.config_port:
            # Mode 0 with port A input and B, C outputs is the only layout wired.
            self.configured = (value & 0x9B) == 0x90
            if not self.configured:
                self.violations.append(f"unsupported 8255 control word {value:#x}")
            self._drive()
        elif offset in self.ports:
            self.ports[offset] = value & 0xFF
            self._drive()

    def read(self, offset):
        """Handle a port read at ``offset`` from the card base."""
        if not self.enabled:
            return 0xFF
        if offset == self.w.data_port and self.configured:
            driven = [b for b in (c.bus() for c in self.chips) if b is not None]
            if len(driven) > 1:
                self.violations.append("bus contention: two chips with OE low")
            value = 0xFF
            for b in driven:
                value &= b  # open-collector-like wired AND: contention garbles
            return value
        return self.ports.get(offset, 0xFF)

    def all_violations(self):
        """Protocol violations seen by the card and its chips."""
        return self.violations + [v for c in self.chips for v in c.violations]


class PioDaEmulator:
    """A PIO-DA card: DAL/DAH latches, strobed DAC chips, a digital output port.

    Parameters
    ----------
    wiring : PioDaWiring
    n_channels : int
        4, 8 or 16.
    """

    size = 0x100

    def __init__(self, wiring=None, n_channels=16):
        self.w = wiring or PioDaWiring()
        self.enabled = False
        self.dal = 0
        self.dah = 0
        self.codes = [None] * n_channels  # None: never written since power-up
        self.dout = 0
        self.strobes = 0

    def write(self, offset, value):
        """Handle a port write at ``offset`` from the card base."""
        w = self.w
        value &= 0xFF
        if offset == w.enable_reg:
            self.enabled = bool(value & 1)
            return
        if not self.enabled:
            return
        if offset == w.dal:
            self.dal = value
        elif offset == w.dah:
            self.dah = value
        elif offset in (w.strobe_base + 4 * k for k in range(4)):
            chip = (offset - w.strobe_base) // 4
            ch = chip * 4 + (self.dah >> 6)
            if ch < len(self.codes):
                self.codes[ch] = ((self.dah & 0x3F) << 8) | self.dal
                self.strobes += 1
        elif offset == w.dout_low:
            self.dout = value

    def read(self, offset):
        """Handle a port read (digital inputs read as 0xFF: nothing wired)."""
        return 0xFF

    def wheel_codes(self):
        """Codes currently output on the wheels' channels."""
        return tuple(self.codes[c] for c in self.w.channels)

    def wheel_directions(self):
        """Direction bits currently output for the wheels."""
        return tuple(bool((self.dout >> b) & 1) for b in self.w.direction_bits)


class PortBus:
    """The I/O address space: cards mapped at their bases (the `DevPort` seam).

    Parameters
    ----------
    on_access : callable or None
        Called before every access with ``(kind, address)``; tests use it to
        move the encoders between the accesses of one read sequence.
    """

    def __init__(self, on_access=None):
        self.devices = []
        self.on_access = on_access
        self.accesses = 0

    def map(self, base, device):
        """Map ``device`` (with ``read``, ``write``, ``size``) at ``base``."""
        self.devices.append((int(base), device))
        return device

    def _find(self, addr):
        for base, dev in self.devices:
            if base <= addr < base + dev.size:
                return dev, addr - base
        return None, 0

    def inb(self, addr):
        """Read one byte (0xFF where nothing is mapped)."""
        self.accesses += 1
        if self.on_access:
            self.on_access("in", addr)
        dev, off = self._find(addr)
        return 0xFF if dev is None else dev.read(off) & 0xFF

    def outb(self, addr, value):
        """Write one byte (ignored where nothing is mapped)."""
        self.accesses += 1
        if self.on_access:
            self.on_access("out", addr)
        dev, off = self._find(addr)
        if dev is not None:
            dev.write(off, value & 0xFF)

    def close(self):
        """Nothing to release (the real seam closes /dev/port)."""

"""The ``pio`` backend: HCTL-2032 counters and a PIO-DA DAC through ``/dev/port``.

Port I/O from user space: ``/dev/port`` maps file offsets to I/O port
addresses, so one byte read/written at offset A is one ``inb``/``outb`` at
port A. Opening it needs root or the CAP_SYS_RAWIO capability
(``sudo setcap cap_sys_rawio+ep`` on the Python interpreter is the narrow
option). The cards' I/O bases come from the configuration or from PCI sysfs
(``/sys/bus/pci/devices/<slot>/resource``: the first region whose flags
have IORESOURCE_IO, 0x100). ICP DAS PIO cards sit behind a TigerJet PCI
bridge: vendor 0xE159, device 0x0002 for both the DIO and the DAC cards,
so give the PCI slot (``lspci -d e159:``) when both are plugged in.
"""

import os
from dataclasses import dataclass, field

from omni_polar_hw.backends.base import Backend, BackendError, BackendHealth, BackendStatus
from omni_polar_hw.backends.hctl2032 import Hctl2032Bus, Hctl2032Wiring
from omni_polar_hw.backends.pio_da import PioDa, PioDaWiring

IORESOURCE_IO = 0x100
TIGERJET_VENDOR = 0xE159
PIO_DEVICE = 0x0002


class DevPort:
    """Byte port I/O through ``/dev/port`` (the real side of the I/O seam).

    Parameters
    ----------
    path : str
        Normally ``/dev/port``.
    """

    def __init__(self, path="/dev/port"):
        self.path = path
        self.fd = None

    def open(self):
        """Open the device; raise `BackendError` explaining permissions if it fails."""
        try:
            self.fd = os.open(self.path, os.O_RDWR | os.O_SYNC)
        except PermissionError as e:
            raise BackendError(
                f"cannot open {self.path} for port I/O: {e.strerror}; the pio backend needs "
                "root or the CAP_SYS_RAWIO capability (e.g. setcap cap_sys_rawio+ep on the "
                "interpreter)"
            ) from e
        except OSError as e:
            raise BackendError(f"cannot open {self.path} for port I/O: {e.strerror}") from e
        return self

    def inb(self, addr):
        """Read one byte from I/O port ``addr``."""
        try:
            data = os.pread(self.fd, 1, addr)
        except OSError as e:
            raise BackendError(f"inb({addr:#x}) on {self.path} failed: {e.strerror}") from e
        if len(data) != 1:
            raise BackendError(f"inb({addr:#x}) on {self.path} returned {len(data)} bytes")
        return data[0]

    def outb(self, addr, value):
        """Write one byte to I/O port ``addr``."""
        try:
            n = os.pwrite(self.fd, bytes((value & 0xFF,)), addr)
        except OSError as e:
            raise BackendError(f"outb({addr:#x}) on {self.path} failed: {e.strerror}") from e
        if n != 1:
            raise BackendError(f"outb({addr:#x}) on {self.path} wrote {n} bytes")

    def close(self):
        """Close the device (twice is fine)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def _read_hex(path):
    with open(path) as f:
        return int(f.read().strip(), 16)


def find_io_base(slot="", index=0, vendor=TIGERJET_VENDOR, device=PIO_DEVICE,
                 sysfs="/sys/bus/pci/devices"):
    """Return the I/O base of a PCI card from sysfs.

    Parameters
    ----------
    slot : str
        PCI address (``0000:03:01.0``); empty: the ``index``-th matching card
        in slot order.
    index : int
        Which of the matching cards.
    vendor, device : int
        PCI IDs to match when ``slot`` is empty.
    sysfs : str
        Root of the PCI device directories (a fake tree in tests).

    Returns
    -------
    int
        Start of the first I/O-port region of the card.
    """
    if slot:
        slots = [slot]
    else:
        try:
            names = sorted(os.listdir(sysfs))
        except OSError as e:
            raise BackendError(f"cannot list {sysfs}: {e.strerror}") from e
        slots = []
        for n in names:
            try:
                if (_read_hex(os.path.join(sysfs, n, "vendor")) == vendor
                        and _read_hex(os.path.join(sysfs, n, "device")) == device):
                    slots.append(n)
            except (OSError, ValueError):
                continue
        if index >= len(slots):
            raise BackendError(
                f"PCI card {vendor:04x}:{device:04x} #{index} not found in {sysfs} "
                f"(found {slots or 'none'}); set the base address or the PCI slot"
            )
        slots = [slots[index]]
    res = os.path.join(sysfs, slots[0], "resource")
    try:
        with open(res) as f:
            for line in f:
                start, _end, flags = (int(x, 16) for x in line.split())
                if flags & IORESOURCE_IO and start:
                    return start
    except (OSError, ValueError) as e:
        raise BackendError(f"cannot read {res}: {e}") from e
    raise BackendError(f"{res} has no I/O-port region")


@dataclass(frozen=True)
class PioConfig:
    """Where the cards are and how they are wired.

    Attributes
    ----------
    device : str
        The port device (``/dev/port``).
    dio_base, da_base : int
        I/O bases; 0 = look them up in PCI sysfs.
    dio_pci_slot, da_pci_slot : str
        PCI slots for the sysfs lookup (empty: first / second TigerJet card).
    settle_s : float
        Extra wait per control step of the counter read [s].
    reset_counters : bool
        Pulse RSTX/RSTY at open.
    counters : Hctl2032Wiring
    dac : PioDaWiring
    sysfs : str
        PCI sysfs root.
    """

    device: str = "/dev/port"
    dio_base: int = 0
    da_base: int = 0
    dio_pci_slot: str = ""
    da_pci_slot: str = ""
    settle_s: float = 0.0
    reset_counters: bool = True
    counters: Hctl2032Wiring = field(default_factory=Hctl2032Wiring)
    dac: PioDaWiring = field(default_factory=PioDaWiring)
    sysfs: str = "/sys/bus/pci/devices"


class PioBackend(Backend):
    """Counters and DAC on the PC's cards by register.

    Parameters
    ----------
    config : PioConfig
    io : object or None
        Port-I/O seam; None opens `DevPort` on ``config.device``. Tests pass
        an `omni_polar_hw.emulation.registers.PortBus`.
    """

    name = "pio"

    def __init__(self, config=None, io=None):
        self.config = config or PioConfig()
        self._io = io
        self._own_io = io is None
        self.counters = None
        self.dac = None
        self._errors = 0
        self._status = BackendStatus.CLOSED
        self._message = "not opened"

    def open(self):
        """Open the port device, find the cards, enable them, set 4X, reset counters."""
        c = self.config
        dio = c.dio_base or find_io_base(c.dio_pci_slot, 0, sysfs=c.sysfs)
        da = c.da_base or find_io_base(c.da_pci_slot, 1 if not c.da_pci_slot else 0,
                                       sysfs=c.sysfs)
        if self._own_io:
            self._io = DevPort(c.device).open()
        self.counters = Hctl2032Bus(self._io, dio, c.counters, c.settle_s)
        self.dac = PioDa(self._io, da, c.dac)
        self.counters.init(reset=c.reset_counters)
        self.dac.init()
        self._status = BackendStatus.OK
        self._message = f"DIO at {dio:#x}, DAC at {da:#x}"

    def read_counts(self):
        """Read the three counters (MSB-first latched sequence per wheel)."""
        if self.counters is None:
            raise BackendError("pio backend not open")
        try:
            return self.counters.read_wheels()
        except BackendError:
            self._fail()
            raise

    def write_outputs(self, command):
        """Write direction bits and DAC codes."""
        if self.dac is None:
            raise BackendError("pio backend not open")
        try:
            self.dac.write(command)
        except BackendError:
            self._fail()
            raise

    def _fail(self):
        self._errors += 1
        self._status = BackendStatus.FAILED

    def health(self):
        """Report the state and error count."""
        return BackendHealth(self._status, self._message, self._errors, {})

    def close(self):
        """Release ``/dev/port`` (the node has written 0 V before)."""
        if self._own_io and self._io is not None:
            self._io.close()
            self._io = None
        self.counters = None
        self.dac = None
        self._status = BackendStatus.CLOSED

"""The pio backend against register-level emulations of the cards and chips."""

import os

import pytest

from omni_polar_hw.backends.base import BackendError
from omni_polar_hw.backends.hctl2032 import Hctl2032Bus, Hctl2032Wiring
from omni_polar_hw.backends.pio import DevPort, PioBackend, PioConfig, find_io_base
from omni_polar_hw.emulation.registers import DioCardEmulator, PioDaEmulator, PortBus
from omni_polar_hw.outputs import ChannelMap, OutputMode, OutputStage

DIO, DA = 0xD000, 0xD100


def rig(on_access=None, wiring=None):
    bus = PortBus(on_access)
    dio = bus.map(DIO, DioCardEmulator(wiring))
    da = bus.map(DA, PioDaEmulator())
    cfg = PioConfig(dio_base=DIO, da_base=DA,
                    counters=wiring or Hctl2032Wiring())
    return bus, dio, da, PioBackend(cfg, io=bus)


def test_reads_counts_per_wheel_and_wraps():
    bus, dio, da, be = rig()
    dio.move_wheel(0, 123)  # before open: the reset pulse clears it
    be.open()
    assert be.read_counts() == (0, 0, 0)
    dio.move_wheel(0, 0x01020304)
    dio.move_wheel(1, -1)  # one edge backwards from 0: 0xFFFFFFFF
    dio.move_wheel(2, 0x7FFFFFFF)
    dio.move_wheel(2, 2)  # past 2**31 and on: 0x80000001
    assert be.read_counts() == (0x01020304, 0xFFFFFFFF, 0x80000001)
    dio.move_wheel(1, 6)
    assert be.read_counts()[1] == 5  # wrapped through zero
    assert dio.all_violations() == []


def test_count_latched_while_counter_keeps_counting():
    # Between every port access the wheel turns by 0x1FF edges, so the bytes of an
    # unlatched read would come from different counts (torn across the carries).
    state = {"on": False}

    def turn(kind, addr):
        if state["on"]:
            dio.move_wheel(0, 0x1FF)

    bus, dio, da, be = rig(on_access=turn)
    be.open()
    dio.move_wheel(0, 0x00FFFF00)
    state["on"] = True
    before = dio.wheel_count(0)
    got = be.read_counts()[0]
    after = dio.wheel_count(0)
    # The result is one snapshot from inside the read: a count the chip actually held,
    # i.e. before + k * 0x1FF for some k, strictly between the two.
    assert before < got < after
    assert (got - before) % 0x1FF == 0
    assert dio.all_violations() == []


def test_4x_mode_is_set():
    bus, dio, da, be = rig()
    be.open()
    dio.move_wheel(0, 400)  # 400 quadrature edges = 100 lines
    assert be.read_counts()[0] == 400  # 4X: one count per edge (2X would give 200)


def test_wrong_select_order_reads_wrong_number():
    # The emulator is not a recorder: a driver that swaps the SEL meaning gets a
    # different (wrong) value, which is what makes the read test above meaningful.
    bus, dio, da, be = rig()
    be.open()
    dio.move_wheel(0, 0x11223344)
    swapped = Hctl2032Wiring(sel1_bit=1, sel2_bit=0)
    wrong = Hctl2032Bus(bus, DIO, swapped)
    assert wrong.read_axis(0, 0) != 0x11223344
    assert be.read_counts()[0] == 0x11223344


def test_card_ignores_io_until_enabled():
    bus, dio, da, be = rig()
    dio.move_wheel(0, 5)
    bus_only = Hctl2032Bus(bus, DIO)
    assert bus_only.read_axis(0, 0) == 0xFFFFFFFF  # no enable: floating bus


def test_dac_codes_and_direction_bits():
    bus, dio, da, be = rig()
    be.open()
    st = OutputStage()
    be.write_outputs(st.encode([0.0, 12.0, -24.0]))
    # +12 V of 24 -> +5 V on +-10 V: (5 + 10) / 20 * 16384 = 12288; -24 V -> code 0.
    assert da.wheel_codes() == (8192, 12288, 0)
    m = ChannelMap(mode=OutputMode.MAGNITUDE_DIRECTION, card_min=0.0, card_max=10.0)
    st2 = OutputStage([m] * 3)
    be.write_outputs(st2.encode([6.0, -6.0, 0.0]))
    # |6| of 24 -> 2.5 V on 0-10 V: 4096; wheel 2 negative -> its direction bit set.
    assert da.wheel_codes() == (4096, 4096, 0)
    assert da.wheel_directions() == (False, True, False)


def test_dac_channels_on_second_chip():
    bus = PortBus()
    da = bus.map(DA, PioDaEmulator())
    from omni_polar_hw.backends.pio_da import PioDa, PioDaWiring

    d = PioDa(bus, DA, PioDaWiring(channels=(5, 6, 9)))
    d.init()
    d.write(OutputStage().encode([24.0, 0.0, -24.0]))
    assert (da.codes[5], da.codes[6], da.codes[9]) == (16383, 8192, 0)
    assert da.codes[1] is None and da.codes[2] is None


def test_sysfs_lookup(tmp_path):
    for slot, dev, res in [
        ("0000:03:00.0", "0x0002", "0x00000000fe000000 0x00000000fe0000ff 0x0000000000040200\n"
                                   "0x000000000000d000 0x000000000000d0ff 0x0000000000040101\n"),
        ("0000:04:00.0", "0x0002", "0x000000000000e000 0x000000000000e0ff 0x0000000000040101\n"),
        ("0000:05:00.0", "0x1234", "0x000000000000f000 0x000000000000f0ff 0x0000000000040101\n"),
    ]:
        d = tmp_path / slot
        d.mkdir()
        (d / "vendor").write_text("0xe159\n")
        (d / "device").write_text(dev + "\n")
        (d / "resource").write_text(res)
    assert find_io_base(sysfs=str(tmp_path)) == 0xD000  # skips the memory BAR
    assert find_io_base(index=1, sysfs=str(tmp_path)) == 0xE000
    assert find_io_base("0000:05:00.0", sysfs=str(tmp_path)) == 0xF000
    with pytest.raises(BackendError, match="not found"):
        find_io_base(index=2, sysfs=str(tmp_path))


def test_dev_port_error_names_device_and_capability(tmp_path):
    p = tmp_path / "port"
    p.write_bytes(b"\0")
    os.chmod(p, 0)
    if os.geteuid() == 0:
        # root ignores file modes; a missing device is the error we can provoke here.
        with pytest.raises(BackendError, match=str(tmp_path / "missing")):
            DevPort(str(tmp_path / "missing")).open()
    else:
        with pytest.raises(BackendError, match="CAP_SYS_RAWIO"):
            DevPort(str(p)).open()


def test_dev_port_bytes_on_a_file(tmp_path):
    # /dev/port semantics on a plain file: offset = port address.
    p = tmp_path / "port"
    p.write_bytes(bytes(256))
    io = DevPort(str(p)).open()
    io.outb(0x42, 0x1AB)  # only the low byte goes out
    assert io.inb(0x42) == 0xAB
    io.close()
    with pytest.raises(BackendError, match="returned 0 bytes"):
        DevPort(str(p)).open().inb(0x1000)


def test_backend_error_when_not_open():
    be = PioBackend(PioConfig(dio_base=DIO, da_base=DA), io=PortBus())
    with pytest.raises(BackendError, match="not open"):
        be.read_counts()

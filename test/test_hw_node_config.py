"""The hardware node's parameter table and the objects built from it (no ROS)."""

import pathlib

import pytest
import yaml

from omni_polar_control.core.errors import ParameterError
from omni_polar_hw.node_config import DEFAULTS, PARAMETERS, BackendKind, build, parse_schedule
from omni_polar_hw.outputs import OutputMode

REPO = pathlib.Path(__file__).resolve().parent.parent


def test_defaults_build():
    cfg = build({})
    assert cfg.backend is BackendKind.SIM and cfg.rate_hz == 100.0
    assert cfg.safety.command_timeout_s == 0.2
    assert cfg.encoder.counts_per_rev == 24000
    assert cfg.stage.zero().codes == (8192, 8192, 8192)
    assert cfg.pio.counters.data_port == 0xC0 and cfg.pio.dac.dal == 0xF0


@pytest.mark.ros  # builds rcl_interfaces descriptors
def test_every_parameter_documented_with_unit_default_and_range():
    names = [p.name for p in PARAMETERS]
    assert len(names) == len(set(names))
    assert all(p.description and p.unit for p in PARAMETERS)
    for p in PARAMETERS:  # what `ros2 param describe hardware_node <name>` shows
        d = p.descriptor()
        assert f"[{p.unit}]" in d.description and f"default {p.default!r}" in d.description
        if p.low is not None and not isinstance(p.default, list):
            assert f"range [{p.low}, {p.high}]" in d.description
            assert d.floating_point_range or d.integer_range


def test_run_time_changes_are_checked_by_the_table():
    rows = {p.name: p for p in PARAMETERS}
    assert rows["rate_hz"].check(float("nan")) == "rate_hz must be finite, got nan"
    assert "command_timeout_s must be <= 10.0 s" in rows["command_timeout_s"].check(11.0)
    assert "must be one of sim, pio, serial" in rows["backend"].check("can")
    assert rows["output.bits"].check(14.5).startswith("output.bits must be of the type")
    assert rows["rate_hz"].check(200) is None and rows["backend"].check("pio") is None


@pytest.mark.parametrize("name", ["sim.yaml", "robot.yaml"])
def test_config_files_use_known_parameters(name):
    params = yaml.safe_load((REPO / "config" / name).read_text())["hardware_node"][
        "ros__parameters"]
    unknown = set(params) - set(DEFAULTS)
    assert not unknown
    build(params)  # and they build


def test_errors_name_the_parameter():
    with pytest.raises(ParameterError, match="backend"):
        build({"backend": "usb"})
    with pytest.raises(ParameterError, match="rate_hz"):
        build({"rate_hz": 0.0})
    with pytest.raises(ParameterError, match="encoder.signs"):
        build({"encoder.signs": [1, 2, 1]})
    with pytest.raises(ParameterError, match=r"sim.schedule\[1\]"):
        parse_schedule("30 35 0.41 0.41; 40 x")


def test_int_for_float_and_modes():
    cfg = build({"rate_hz": 200, "output.mode": "magnitude_direction", "output.card_min_v": 0})
    assert cfg.rate_hz == 200.0 and cfg.stage.maps[0].mode is OutputMode.MAGNITUDE_DIRECTION
    assert parse_schedule("30 35 0.41 0.41") == ((30.0, 35.0, 0.41, 0.41),)


@pytest.mark.parametrize("name, value", [
    ("encoder.signs", [2**62] * 3), ("encoder.signs", [1, 1]), ("output.signs", [1] * 53),
    ("output.signs", [-2, 1, 1]), ("sim.initial_pose", [0.0, 0.0]),
    ("sim.slip", [0.0] * 4),
])
def test_a_wrong_length_or_out_of_range_array_is_refused_when_set_with_a_reason(name, value):
    # These were taken at run time (the graph fuzzer, benchmarks/fuzz_runs.py) and refused
    # only at the next configure, which then failed.
    from omni_polar_hw.node_params import PARAMETERS

    row = {p.name: p for p in PARAMETERS}[name]
    reason = row.check(value)
    assert reason and reason.startswith(name), reason
    assert row.check(list(row.default)) is None

"""The parameter schema: every declared row has an effect, a row that does not apply is refused.

ROS-free: the nodes' tables (`controller_params`, `omni_polar_hw.node_params`)
and their one mapping (`build`). For every `ControllerKind` and every plant
(and backend), each row the node would declare, set to another valid value,
changes the configuration it builds; for the controller the field it sets is
also one the law reads while it runs (its attribute reads are traced, outside
``validate``). The robot description (``robot.*``) and the fixed rows (rates,
sync, frames, real-time) are the exceptions. A value for a row the law,
backend or plant does not read is refused, naming it.
"""

import dataclasses
import math
import pathlib
import sys

import pytest

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, make_controller
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.params.param_table import UNLIMITED, Param
from omni_polar_control.core.platform.config import PlatformLawConfig
from omni_polar_control.core.types import Measurement, ReferenceKind, ReferenceSample
from omni_polar_control.nodes import controller_params as cp
from omni_polar_control.nodes import realtime
from omni_polar_control.plants.base import PlantKind
from omni_polar_hw import node_params as hp
from omni_polar_hw.node_config import build as build_hw

CORE = pathlib.Path(cp.__file__).resolve().parents[1] / "core"
FIXED = {"controller", "rate_hz", "sync", "frame_id", "base_frame", "odom_frame", "backend",
         "sim.plant", realtime.EXECUTOR.name, *realtime.NAMES}
# Values a perturbation of a free string row takes (valid for the row, unlike the default).
STRINGS = {"sim.schedule": "0 1 0.5 0.5", "write_log_path": "writes.log",
           "pio.device": "/dev/null", "pio.dio_pci_slot": "0000:03:01.0",
           "pio.da_pci_slot": "0000:03:02.0", "serial.port": "/dev/ttyUSB0",
           "sim.mocap.frame": "mocap"}
# ... and of rows whose valid values depend on another row's.
OTHER = {"pio.dio.wheels": [1, 0, 0, 1, 1, 0], "pio.da.channels": [2, 1, 0],
         "pio.da.direction_bits": [2, 1, 0], "output.card_full_scale_v": 5.0,
         "output.card_min_v": -11.0, "output.card_max_v": 11.0,
         # plant truth other than the description's (its default, -1)
         "sim.alpha": 0.5, "sim.beta": 0.5, "sim.wheel_radius": 0.05, "sim.wheel_base": 0.25,
         # the target band stays a band (low < high)
         "excite.target_share_low": 0.3, "excite.target_share_high": 0.8}


def exempt(row):
    return row.name.startswith("robot.") or row.name in FIXED


def _number(row, value):
    """Another valid value of a numeric row than ``value`` (within its range)."""
    lo = row.low if row.low is not None else -1e9
    hi = row.high if row.high is not None else 1e9
    if isinstance(value, bool):
        return not value
    if value == UNLIMITED:
        return float(min(hi, max(lo, 1.0)))
    if isinstance(value, int):
        return value + 1 if value + 1 <= hi else value - 1
    for x in (value * 1.5, value * 0.5, value + 0.1, (lo + hi) / 2.0):
        if lo <= x <= hi and x != value:
            return float(x)
    raise AssertionError(row.name)


def other_value(row):
    """Return a valid value of ``row`` other than its default."""
    d = row.default
    if row.choices:
        return next(c for c in row.choices if c != d)
    if isinstance(d, str):
        return STRINGS[row.name]
    if row.name in OTHER:
        return OTHER[row.name]
    if isinstance(d, list) and row.name.endswith("_bounds"):  # a box around the nominal
        return [d[0], _number(row, d[1])]
    if isinstance(d, list):
        if row.name.endswith("signs"):
            return [-d[0], *d[1:]]
        return [_number(row, v) for v in d]
    return _number(row, d)


# ------------------------------------------------------------------ controller_node


def _traced(obj, reads, prefix=""):
    """``obj`` (a frozen dataclass) as a subclass that records the fields the core reads.

    A read counts when it comes from a function of the core that is not
    ``validate`` (which reads every field) nor a dataclass method.
    """
    cls = type(obj)
    names = {f.name for f in dataclasses.fields(cls)}

    def getattribute(self, name):
        if name in names:
            caller = sys._getframe(1)
            where = pathlib.Path(caller.f_code.co_filename)
            if CORE in where.parents and caller.f_code.co_name not in ("validate", "__eq__"):
                reads.add(prefix + name)
        return object.__getattribute__(self, name)

    sub = type(f"Traced{cls.__name__}", (cls,), {"__getattribute__": getattribute})
    return sub(**{f.name: object.__getattribute__(obj, f.name) for f in dataclasses.fields(cls)})


def law_reads(kind, config):
    """Return the `ControllerConfig` fields (``platform.<field>`` too) the law of ``kind`` reads.

    The law is made, reset and stepped a few periods on a path-following
    reference it does not meet (so saturation, guards and adaptation all run).
    """
    reads = set()
    if config.platform is not None:
        config = dataclasses.replace(config, platform=_traced(config.platform, reads,
                                                              "platform."))
    config = _traced(config, reads)
    law = make_controller(kind, config)
    z = (0.03, 0.1, 0.2)
    law.reset(Measurement(0.0, z, (0.0, 0.0, 0.0)), keep_estimates=True)
    omega = (1.0, -2.0, 0.5)
    for i in range(30):
        t = 0.01 * (i + 1)
        ref = ReferenceSample(t=t, z_d=(0.3, 0.5 + t, 1.0), z_d_dot=(0.2, 2.0, 0.5),
                              z_d_ddot=(0.0, 0.1, 0.0), kind=ReferenceKind.PATH_FOLLOWING,
                              path_parameter=t, feasible=True)
        law.step(Measurement(t, z, omega), ref, 0.01)
    return reads


def mapped_field(row):
    """Return the `ControllerConfig` field (``platform.<field>``) a gain row sets, or None."""
    if row.name.startswith("platform.adapt_"):
        return "platform.adapt"
    if row.name.startswith("platform.") or row.name.startswith("excite."):
        return row.name
    inverse = {v: k for k, v in cp.FIELD_OF.items()}
    name = inverse.get(row.name, row.name)
    return name if name in {f.name for f in dataclasses.fields(ControllerConfig)} else None


@pytest.mark.parametrize("law", cp.LAWS)
def test_every_declared_controller_row_changes_the_configuration(law):
    base = {"controller": law}
    rows = [p for p in cp.table_for(base) if not exempt(p)]
    assert rows
    ref = cp.build(base)
    for row in rows:
        changed = cp.build({**base, row.name: other_value(row)})
        assert changed != ref, f"{law}: {row.name} changes nothing"


@pytest.mark.parametrize("kind", list(ControllerKind))
def test_every_declared_gain_is_a_field_the_law_reads(kind):
    built = cp.build({"controller": kind.value})
    reads = law_reads(kind, built.control)
    for row in cp.law_rows({"controller": kind.value}):
        field = mapped_field(row)
        assert field is not None, row.name
        assert field in reads, f"{kind.value} declares {row.name} but never reads {field}"


def test_the_paper_gains_are_not_declared_for_the_platform_law():
    names = {p.name for p in cp.table_for({"controller": "platform"})}
    paper = {"kp", "k1", "k2", "lambda_alpha", "lambda_beta", "boundary_layer",
             "alpha_nominal", "beta_nominal"}
    assert not names & paper
    assert {p.name for p in cp.table_for({"controller": "adaptive"})} >= paper
    # Every law declares the whole robot description.
    for law in cp.LAWS:
        assert {p.name for p in cp.table_for({"controller": law})} >= {
            p.name for p in cp.FIXED if p.name.startswith("robot.")}


@pytest.mark.parametrize("name, value", [("kp", [1.0, 2.0, 3.0]), ("k1", 4.0),
                                         ("lambda_alpha", 1.0), ("alpha_nominal", 0.31),
                                         ("excite.radius_m", 0.2)])
def test_a_row_the_law_does_not_read_is_refused_naming_the_law(name, value):
    with pytest.raises(ParameterError) as err:
        cp.build({"controller": "platform", name: value})
    text = str(err.value)
    assert text.startswith(f"{name} is not read by controller platform") and repr(value) in text
    with pytest.raises(ParameterError, match=r"platform\.k1 is not read by controller adaptive"):
        cp.build({"controller": "adaptive", "platform.k1": 2.0})


def test_unlimited_is_inf_in_the_rows_and_the_core():
    rows = {p.name: p for p in cp.table_for({"controller": "adaptive", "preset": "paper"})}
    assert rows["voltage_limit_v"].default == math.inf == UNLIMITED
    assert rows["voltage_limit_v"].check(math.inf) is None
    assert rows["voltage_limit_v"].check(0.0) is not None  # 0 is no longer "unlimited"
    assert cp.build({"controller": "adaptive", "preset": "paper"}).control.voltage_limit == \
        math.inf
    assert ControllerConfig().voltage_limit == math.inf
    assert cp.build({"controller": "adaptive", "voltage_limit_v": math.inf}).control \
        .voltage_limit_value == math.inf
    assert Param("x", 1.0, "-", low=0.0, high=2.0).check(math.inf) is not None


def test_the_node_builds_the_platform_law_the_offline_runs_use():
    # delay_periods has one meaning: the sync mode's (sample-triggered 0, free-running 1);
    # the table has no row for it and PlatformLawConfig's default is the free-running one.
    assert "platform.delay_periods" not in {p.name for p in cp.table_for({})}
    assert PlatformLawConfig().delay_periods == 1
    assert cp.build({}).control.platform.delay_periods == 0
    assert cp.build({"sync": "free_running"}).control.platform.delay_periods == 1


# ------------------------------------------------------------------ hardware_node

SELECTIONS = [{"backend": "sim", "sim.plant": k.value} for k in PlantKind] + [
    {"backend": "pio"}, {"backend": "serial"}]


@pytest.mark.parametrize("sel", SELECTIONS, ids=lambda s: "-".join(s.values()))
def test_every_declared_hardware_row_changes_the_configuration(sel):
    rows = [p for p in hp.declared(sel) if not exempt(p)]
    ref = build_hw(sel)
    for row in rows:
        assert build_hw({**sel, row.name: other_value(row)}) != ref, \
            f"{sel}: {row.name} changes nothing"


def test_rows_a_plant_or_backend_does_not_read_are_refused_naming_it():
    eq11_only = {"sim.alpha", "sim.beta", "sim.f", "sim.schedule", "sim.coulomb_friction",
                 "sim.slip", "sim.accel_noise"}
    for plant in (PlantKind.RIGID_BODY, PlantKind.MUJOCO):
        names = {p.name for p in hp.declared({"sim.plant": plant.value})}
        assert not names & eq11_only
        with pytest.raises(ParameterError) as err:
            build_hw({"sim.plant": plant.value, "sim.alpha": 0.31})
        assert str(err.value).startswith(f"sim.alpha is not read by sim.plant {plant.value}")
        assert "0.31" in str(err.value)
    assert {p.name for p in hp.declared({"sim.plant": "eq11"})} >= eq11_only
    for backend in ("pio", "serial"):
        assert not [p for p in hp.declared({"backend": backend}) if p.name.startswith("sim.")]
        with pytest.raises(ParameterError, match=rf"sim.seed is not read by backend {backend}"):
            build_hw({"backend": backend, "sim.seed": 3})
    with pytest.raises(ParameterError, match="serial.port is not read by backend sim"):
        build_hw({"serial.port": "/dev/ttyUSB0"})
    # The description stays declared whatever the backend.
    for sel in SELECTIONS:
        assert {p.name for p in hp.declared(sel)} >= {
            p.name for p in hp.PARAMETERS if p.name.startswith("robot.")}

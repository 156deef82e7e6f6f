"""The plant family: seeded draws are reproducible, the nominal member is today's plant."""

import math
import pathlib
import sys

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))

from plant_runs import arrays_hash, controller_config, nominal_platform, options  # noqa: E402

from omni_polar_control.core.controllers import ControllerKind, make_controller  # noqa: E402
from omni_polar_control.core.errors import ParameterError  # noqa: E402
from omni_polar_control.core.platform.description import RollerShape  # noqa: E402
from omni_polar_control.plants.base import PlantKind  # noqa: E402
from omni_polar_control.plants.drivetrain import DriveTrain  # noqa: E402
from omni_polar_control.plants.family import RANGES, PlantFamily  # noqa: E402
from omni_polar_control.sim.options import family_options  # noqa: E402
from omni_polar_control.sim.scenarios import SCENARIOS  # noqa: E402
from omni_polar_control.sim.simulate import simulate  # noqa: E402


def _run(member, opts, seconds=3.0):
    sc = SCENARIOS["ellipse-robot"].with_changes(duration_s=seconds, plant_kind=member.kind)
    cfg = controller_config("practical")
    kind = ControllerKind.PLATFORM
    return simulate(sc, kind, cfg, opts, controller=make_controller(kind, cfg))


def test_draw_i_of_seed_s_is_the_same_plant_every_time():
    a, b = PlantFamily(11).draw(3), PlantFamily(11).draw(3)
    assert a == b and a.factors == b.factors
    assert a.timing.traces(100.0, 5.0) == b.timing.traces(100.0, 5.0)
    assert PlantFamily(11).draw(4).platform != a.platform
    assert PlantFamily(12).draw(3).platform != a.platform
    # The same plant: the same run, to the bit.
    m = PlantFamily(11).draw(2)
    opts = family_options(m, 100.0, 2.0)
    assert arrays_hash(_run(m, opts, 2.0)) == arrays_hash(_run(PlantFamily(11).draw(2),
                                                               opts, 2.0))


def test_draws_lie_in_their_ranges():
    for i in range(6):
        f = PlantFamily(3).draw(i).factors
        assert RANGES["mass"][0] <= f["mass"] <= RANGES["mass"][1]
        assert math.hypot(*f["com_offset"]) <= 0.03
        assert all(0.5 <= c <= 4.0 for c in f["coulomb"])
        assert all(0.0 <= b <= 0.5 for b in f["backlash_deg"])
        assert f["rollers"] % 2 == 0 and 8 <= f["rollers"] <= 24
        assert 0.0 <= f["delay"] <= 1.0


def test_the_nominal_member_is_todays_plant_bit_for_bit():
    family = PlantFamily(0, base=nominal_platform())
    member = family.nominal()
    assert member.platform == nominal_platform() and member.timing is None
    ours = _run(member, family_options(member, 100.0, 3.0))
    today = _run(member, options(nominal_platform()))
    assert arrays_hash(ours) == arrays_hash(today)
    assert np.array_equal(ours.z, today.z)
    assert not isinstance(member.make_plant(), DriveTrain)


def test_a_chosen_member_has_the_chosen_factors():
    base = nominal_platform()
    m = PlantFamily(base=base).member(PlantKind.MUJOCO, coulomb=4.0, roller="gapped",
                                      backlash_deg=(0.1, 0.2, 0.3), mass=20.0, delay=0.5)
    p = m.platform
    assert m.kind is PlantKind.MUJOCO
    assert p.coulomb_factors == (4.0, 4.0, 4.0) and p.roller_shape is RollerShape.GAPPED
    assert p.backlash == pytest.approx(tuple(math.radians(x) for x in (0.1, 0.2, 0.3)))
    assert p.body_mass == 20.0 and p.gain_factors == (1.0, 1.0, 1.0)
    assert m.timing.delay == 0.5
    with pytest.raises(ParameterError, match="friction_typo"):
        PlantFamily().member(friction_typo=1.0)


def test_backlash_and_offset_show_at_the_encoder_and_the_wheel():
    m = PlantFamily(base=nominal_platform()).member(backlash_deg=0.5, dac_offset=0.2)
    plant = m.make_plant()
    assert isinstance(plant, DriveTrain)
    for _ in range(50):
        plant.step((3.0, 3.0, 3.0), 0.01)
    assert np.allclose(plant.gaps(), math.radians(0.5) / 2)  # pressed forward
    for _ in range(100):
        plant.step((-3.0, -3.0, -3.0), 0.01)
    gaps = plant.gaps()
    assert np.allclose(gaps, -math.radians(0.5) / 2)  # crossed to the other side
    assert np.allclose(plant.wheel_angles() - plant.inner.wheel_angles(), gaps)

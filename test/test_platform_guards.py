"""The platform law's guards against a plant it cannot describe.

The estimates' trust band and the path speed scale's ramp.
"""

import math

from omni_polar_control.core.platform.adaptation import ParameterEstimator
from omni_polar_control.core.platform.speed import PathSpeed

NOMINAL = (12.0, 0.47, 0.0048, 0.0192)
BOUNDS = ((-15.0, 80.0), (-1.5, 6.0), (-0.015, 0.05), (0.0, 0.1))
# A regressor that excites the mass only, and a torque error that keeps asking for more mass:
# what a model that reads rollers and friction as mass sees, period after period.
REGRESSOR = ((0.01, 0.0, 0.0, 0.0),) * 3
ERROR = (0.05, 0.05, 0.05)


def _run(band, band_leakage, seconds=200.0, dt=0.01):
    est = ParameterEstimator(NOMINAL, BOUNDS, 0.5, 2e-3, 2e-3, 0.0, (True,) * 4,
                             band, band_leakage)
    for _ in range(int(seconds / dt)):
        est.update(REGRESSOR, ERROR, dt)
    return est


def test_without_band_a_persistent_error_drives_the_mass_to_its_bound():
    est = _run(math.inf, 0.0)
    assert est.value[0] == BOUNDS[0][1]
    assert est.at_bound[0]


def test_trust_band_stops_the_drift_short_of_the_bound():
    est = _run(1.0, 1.0)
    # Past the band (24 kg) only as far as the gradient outweighs the leak, far from 80 kg.
    assert 24.0 < est.value[0] < 30.0
    assert not any(est.at_bound)
    # And it stays there: another 100 s move it by less than 0.1 kg.
    before = est.value[0]
    for _ in range(10000):
        est.update(REGRESSOR, ERROR, 0.01)
    assert abs(est.value[0] - before) < 0.1


def test_inside_the_band_the_estimate_is_not_biased():
    est = ParameterEstimator(NOMINAL, BOUNDS, 0.5, 2e-3, 0.0, 0.0, (True,) * 4, 1.0, 1.0)
    est.value = [20.0, 0.47, 0.0048, 0.0192]  # 20 kg: inside the band (0-24 kg)
    for _ in range(1000):
        est.update(REGRESSOR, (0.0, 0.0, 0.0), 0.01)
    assert est.value[0] == 20.0


def test_path_scale_starts_from_rest_and_rises_at_its_rate():
    speed = PathSpeed(18.0, 0.1, 0.3, 0.01, max_increase=0.3)
    values = [speed.update(True, 1.0, 1.0, 1.0, 0.0, 0.01) for _ in range(200)]
    assert values[0] <= 0.003 + 1e-12
    assert max(b - a for a, b in zip(values, values[1:])) <= 0.003 + 1e-12
    assert abs(values[-1] - 0.6) < 0.01  # 2 s at 0.3/s


def test_outside_path_following_the_scale_is_the_limits_factor():
    speed = PathSpeed(18.0, 0.0, 0.3, 0.01, max_increase=0.3)
    assert speed.update(False, 30.0, 1.0, 1.0, 0.0, 0.01) == 1.0

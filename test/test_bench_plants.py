"""The plant benchmark's bookkeeping (benchmarks/plant_runs.py): sweep draws, parked estimates."""

import numpy as np
import pytest

from benchmarks.plant_runs import estimate_changes, parked, sweep_platforms
from omni_polar_control.core.controllers import ControllerConfig, Preset
from omni_polar_control.plants.platform import PlatformParams


def test_sweep_platforms_stay_in_the_stated_ranges_and_repeat():
    plats = sweep_platforms(50, seed=3)
    assert plats == sweep_platforms(50, seed=3)  # the same draws for every controller
    for p in plats:
        assert 6.0 <= p.body_mass <= 25.0 and 0.02 <= p.wheel_inertia <= 0.08
        # Yaw inertia keeps the 12 kg disc's shape: 0.47 / 12 per kg.
        assert p.yaw_inertia == pytest.approx(0.47 * p.body_mass / 12.0)
        assert all(0.9 <= s <= 1.1 for s in p.wheel_spread)
        # The gearmotor whose lifted wheel answers alpha = beta = 0.4, then +-30 % / +-50 %.
        base = PlatformParams.from_free_wheel(0.4, 0.4, wheel_inertia=p.wheel_inertia)
        assert 0.7 <= p.torque_constant / base.torque_constant <= 1.3
        assert 0.7 <= p.emf_constant / base.emf_constant <= 1.3
        assert 0.7 <= p.armature_resistance / base.armature_resistance <= 1.3
        assert 0.5 <= p.viscous_friction / base.viscous_friction <= 1.5
        assert 0.5 <= p.coulomb_friction / base.coulomb_friction <= 1.5
    assert len({p.body_mass for p in plats}) == 50


def test_parked_counts_time_at_a_projection_bound():
    cfg = ControllerConfig.preset(Preset.PRACTICAL)  # alpha in [0.05, 4], f in [-3, 3]
    alpha = np.array([0.3, 0.05, 0.05, 0.05, 0.2, 0.05, 0.05])
    f = np.array([0.0, 1.0, 3.0, 2.0, 3.0, 3.0, 3.0])
    out = parked({"alpha_hat": alpha, "f_hat": f, "other": alpha}, cfg, 0.01)
    # alpha at the floor in samples 1-3 and 5-6: longest 3 samples, 5 in all, there at the end.
    assert out["alpha_hat"] == (True, True, pytest.approx(0.03), pytest.approx(0.05))
    assert out["f_hat"] == (True, True, pytest.approx(0.03), pytest.approx(0.04))
    assert "other" not in out  # no known bounds
    # Without projection alpha has no bounds; f_hat is always kept in its box.
    loose = parked({"alpha_hat": alpha, "f_hat": f}, ControllerConfig(), 0.01)
    assert set(loose) == {"f_hat"}


def test_estimate_changes_over_the_last_window():
    t = np.arange(100) * 0.1  # 10 s; the last 2 s start at t = 8.0 (sample 80)
    est = {"alpha_hat": 0.4 + 0.01 * t}
    final, change = estimate_changes(t, est, 2.0)["alpha_hat"]
    assert final == pytest.approx(0.4 + 0.099)
    assert change == pytest.approx(0.01 * (9.9 - 8.0))


def test_parked_uses_the_bounds_a_controller_states():
    # The platform law's mass estimate: box [-15, 80] kg from its estimate_bounds(), which
    # the ControllerConfig fields know nothing of. At the ceiling in samples 2-4 (3 of 5).
    from omni_polar_control.core.controllers import ControllerKind, make_controller

    law = make_controller(ControllerKind.PLATFORM, ControllerConfig.preset(Preset.PRACTICAL))
    bounds = law.estimate_bounds()
    lo, hi = bounds["mass_hat"]
    mass = np.array([12.0, 20.0, hi, hi, hi])
    cfg = ControllerConfig.preset(Preset.PRACTICAL)
    assert "mass_hat" not in parked({"mass_hat": mass}, cfg, 0.01)  # unknown without them
    out = parked({"mass_hat": mass, "coulomb_hat": np.full(5, 0.02)}, cfg, 0.01, bounds)
    assert out["mass_hat"] == (True, True, pytest.approx(0.03), pytest.approx(0.03))
    assert out["coulomb_hat"] == (False, False, 0.0, 0.0)  # inside its box throughout
    assert lo < 12.0 < hi

"""The emulated motion capture's own clock over the hardware loop's truth (no ROS).

`MocapFeed` gets the plant's true pose at the loop's reads (100 Hz here) and
captures at 120 Hz on a grid of its own, published ``latency_s`` later, with
noise, dropouts and outliers counted from its first capture.
"""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.fusion import se2
from omni_polar_control.sim.mocap import MocapFeed, MocapOptions

T0 = 1.7e9  # the stamps' clock is ROS time: epoch seconds
QUIET = {"position_noise_m": 0.0, "heading_noise_rad": 0.0, "world_from_odom": (0.5, -0.3, 0.3)}


def truth(t):
    """Return the true pose: rolling along x at 0.2 m/s, turning at 0.5 rad/s from T0."""
    return (0.2 * (t - T0), 0.0, 0.5 * (t - T0))


def feed_run(options, duration_s=2.0, loop_hz=100.0):
    """Feed the truth at the loop's reads; return [(publish time, stamp, pos, quat)]."""
    feed = MocapFeed(options)
    out = []
    for k in range(int(duration_s * loop_hz) + 1):
        t = T0 + k / loop_hz
        feed.add_truth(t, truth(t))
        out += [(t, *s) for s in feed.due(t)]
    return feed, out


def yaw(q):
    return 2.0 * math.atan2(q[2], q[3])


def test_captures_run_on_their_own_grid_and_go_out_latency_later():
    feed, out = feed_run(MocapOptions(rate_hz=120.0, latency_s=0.02, **QUIET))
    stamps = [s for _, s, _, _ in out]
    # 2 s at 120 Hz from the first read: 241 captures; those of the last 20 ms still queued.
    assert feed.emulator.captured == 241
    assert len(stamps) == 241 - 3
    assert np.allclose(np.diff(stamps), 1.0 / 120.0, atol=1e-6)
    lateness = [pub - s for pub, s, _, _ in out]
    # Epoch seconds in a float resolve 0.24 us: the tolerance.
    assert min(lateness) >= 0.02 - 1e-6 and max(lateness) < 0.02 + 0.01 + 1e-6  # a loop period


def test_each_capture_sees_the_pose_of_its_own_instant():
    opts = MocapOptions(latency_s=0.0, marker_height_m=0.25, **QUIET)
    _, out = feed_run(opts)
    for _, s, pos, quat in out:
        want = se2.compose(opts.world_from_odom, truth(s))
        # Linear in between reads: the interpolation is exact up to the arc's chord.
        assert math.hypot(pos[0] - want[0], pos[1] - want[1]) < 2e-6
        assert abs(se2.wrap(yaw(quat) - want[2])) < 1e-9
        assert pos[2] == 0.25


def test_noise_has_the_configured_sigma():
    opts = MocapOptions(latency_s=0.0, position_noise_m=0.001, heading_noise_rad=0.004,
                        world_from_odom=(0.0, 0.0, 0.0), seed=5)
    _, out = feed_run(opts, duration_s=5.0)
    ex = [pos[0] - truth(s)[0] for _, s, pos, _ in out]
    eh = [se2.wrap(yaw(q) - truth(s)[2]) for _, s, _, q in out]
    assert 0.0009 < np.std(ex) < 0.0011 and abs(np.mean(ex)) < 2e-4
    assert 0.0036 < np.std(eh) < 0.0044


def test_dropout_window_and_outlier_count_from_the_first_capture():
    opts = MocapOptions(latency_s=0.0, dropouts=((0.5, 0.75),), outlier_times=(1.2,),
                        outlier_m=0.5, **QUIET)
    feed, out = feed_run(opts)
    rel = [s - T0 for _, s, _, _ in out]
    assert not [r for r in rel if 0.5 - 1e-9 <= r < 0.75 - 1e-9]
    assert feed.emulator.dropped == 30  # a quarter second at 120 Hz
    off = [(s - T0, math.hypot(p[0] - w[0], p[1] - w[1])) for _, s, p, _ in out
           for w in [se2.compose(opts.world_from_odom, truth(s))]]
    far = [(r, d) for r, d in off if d > 1e-3]
    assert len(far) == 1 and far[0][0] == pytest.approx(1.2, abs=1.0 / 120.0)
    assert far[0][1] == pytest.approx(0.5, abs=1e-5)


def test_a_stall_starts_the_grid_again_instead_of_a_burst():
    feed = MocapFeed(MocapOptions(latency_s=0.0, **QUIET))
    feed.add_truth(T0, truth(T0))
    feed.add_truth(T0 + 2.0, truth(T0 + 2.0))  # two seconds without a read
    assert feed.emulator.captured == 2
    feed.add_truth(T0 + 1.0, truth(T0 + 1.0))  # back in time: ignored
    assert feed.emulator.captured == 2
    assert feed.due(T0) != [] and MocapFeed().due(T0) == []


def test_options_name_a_bad_value():
    with pytest.raises(ParameterError, match="rate_hz"):
        MocapOptions(rate_hz=0.0)
    with pytest.raises(ParameterError, match="dropout_probability"):
        MocapOptions(dropout_probability=1.5)


def test_the_hardware_node_table_builds_it_for_the_sim_backend_only():
    from omni_polar_hw.node_config import build

    on = {"sim.mocap.enabled": True, "sim.mocap.world_offset": [0.5, -0.3, 0.3],
          "sim.mocap.outlier_at_s": 2.0, "sim.mocap.dropout_s": [1.0, 0.5]}
    cfg = build(on)
    assert cfg.mocap.world_from_odom == (0.5, -0.3, 0.3) and cfg.mocap_frame == "world"
    assert cfg.mocap.outlier_times == (2.0,) and cfg.mocap.dropouts == ((1.0, 1.5),)
    assert cfg.mocap.rate_hz == 120.0 and cfg.mocap.latency_s == 0.02
    assert cfg.mocap_enabled and not build({}).mocap_enabled
    assert build({"backend": "serial"}).mocap is None
    with pytest.raises(ParameterError, match="sim.mocap.enabled"):
        build({"backend": "serial", "sim.mocap.enabled": True})

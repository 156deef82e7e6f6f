"""Pose fusion without ROS: SE(2) algebra, planar samples, alignment, the filter.

The filter is checked on a synthetic run: a robot on a 0.5 m circle whose
odometry over-reads its steps by 2 % and its turns by 1 % (so it drifts by
centimetres in 20 s), seen by a 120 Hz capture with 0.5 mm noise delivered
20 ms late, in a ``world`` offset from ``odom`` by (0.3 m, -0.2 m, 0.4 rad).
"""

import functools
import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.fusion import se2
from omni_polar_control.core.fusion.filter import FusionConfig, PoseFusion
from omni_polar_control.core.fusion.mocap import (
    SampleVerdict,
    WorldAlignment,
    base_from_marker,
    planar,
)

WORLD_FROM_ODOM = (0.3, -0.2, 0.4)


def random_poses(n, seed=1):
    rng = np.random.default_rng(seed)
    return [(float(x), float(y), float(t)) for x, y, t in
            zip(rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-math.pi, math.pi, n))]


def close(a, b, tol=1e-12):
    return (abs(a[0] - b[0]) < tol and abs(a[1] - b[1]) < tol
            and abs(se2.wrap(a[2] - b[2])) < tol)


def test_compose_between_inverse_agree():
    poses = random_poses(40)
    for a, b in zip(poses, poses[1:]):
        assert close(se2.compose(a, se2.between(a, b)), b)
        assert close(se2.compose(a, se2.inverse(a)), (0.0, 0.0, 0.0))
    # A quarter turn then one metre ahead lands at (0, 1): derived by hand.
    assert close(se2.compose((0.0, 0.0, math.pi / 2), (1.0, 0.0, 0.0)), (0.0, 1.0, math.pi / 2))


def test_jacobians_match_finite_differences():
    a, b = (0.4, -1.1, 2.0), (0.3, 0.7, -0.5)
    f, g = (np.array(m) for m in se2.jacobians(a, b))
    h = 1e-7
    for i in range(3):
        da = list(a)
        da[i] += h
        db = list(b)
        db[i] += h
        for jac, plus in ((f, se2.compose(da, b)), (g, se2.compose(a, db))):
            base = se2.compose(a, b)
            col = [(plus[0] - base[0]) / h, (plus[1] - base[1]) / h,
                   se2.wrap(plus[2] - base[2]) / h]
            assert np.allclose(jac[:, i], col, atol=1e-6)


def quat_rpy(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def test_planar_keeps_yaw_and_refuses_a_tilt_a_lift_and_nan():
    kw = {"max_tilt_rad": math.radians(5), "floor_z_m": 0.10, "max_dz_m": 0.03}
    pose, v = planar((1.0, 2.0, 0.11), quat_rpy(0.01, -0.02, 1.2), **kw)
    assert v is SampleVerdict.ACCEPTED and pose[:2] == (1.0, 2.0)
    assert abs(pose[2] - 1.2) < 1e-3  # a small tilt changes the yaw read by ~roll*pitch
    assert planar((1.0, 2.0, 0.1), quat_rpy(math.radians(8), 0, 0), **kw)[1] is \
        SampleVerdict.TILTED
    assert planar((1.0, 2.0, 0.2), quat_rpy(0, 0, 0), **kw)[1] is SampleVerdict.OFF_FLOOR
    assert planar((math.nan, 2.0, 0.1), quat_rpy(0, 0, 0), **kw)[1] is SampleVerdict.NON_FINITE
    assert planar((1.0, 2.0, 0.1), (0, 0, 0, 0), **kw)[1] is SampleVerdict.NON_FINITE


def test_marker_offset_is_removed():
    # The marker 0.1 m ahead of the base; the base at (1, 2) facing +y: the marker
    # sits at (1, 2.1) facing +y, and base_from_marker takes it back.
    base = (1.0, 2.0, math.pi / 2)
    offset = (0.1, 0.0, 0.0)
    marker = se2.compose(base, offset)
    assert close(marker, (1.0, 2.1, math.pi / 2))
    assert close(base_from_marker(marker, offset), base)


def test_alignment_averages_readings_and_restarts_when_one_is_off():
    al = WorldAlignment(count=5, tolerance_m=0.005)
    odom = (0.02, 0.0, 0.1)
    world = se2.compose(WORLD_FROM_ODOM, odom)
    assert not any(al.add(world, odom) for _ in range(3))
    al.add(se2.compose((0.35, -0.2, 0.4), odom), odom)  # 5 cm off: restarts
    assert al.restarts == 1 and not al.done
    done = [al.add(world, odom) for _ in range(5)]
    assert done[-1] and close(al.transform, WORLD_FROM_ODOM, 1e-9)


def test_config_names_a_bad_value():
    with pytest.raises(ParameterError, match="max_step_m"):
        FusionConfig(max_step_m=0.0)
    with pytest.raises(ParameterError, match="drift_m_per_sqrt_m"):
        FusionConfig(drift_m_per_sqrt_m=-1.0)


@functools.lru_cache(maxsize=8)
def run(latency_s=0.02, duration_s=12.0, config=None, dropout=None, outlier_at=None, seed=3):
    """Simulate the circle run; return per odometry tick (t, true, odom, fused_in_odom)."""
    rng = np.random.default_rng(seed)
    fusion = PoseFusion(config or FusionConfig(), WorldAlignment(count=30))
    dt, rest_s = 0.01, 1.0
    true, odom = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    pending, out = [], []
    next_capture, n = 0.0, int(duration_s / dt)
    for k in range(1, n + 1):
        t = k * dt
        before = true
        if t > rest_s:  # body twist: 0.2 m/s forward-left, turning 0.4 rad/s
            step = (0.2 * dt, 0.05 * dt, 0.4 * dt)
            true = se2.compose(true, step)
            odom = se2.compose(odom, (step[0] * 1.02, step[1] * 1.02, step[2] * 1.01))
        while next_capture <= t:
            # The pose at the capture instant itself, between the two ticks.
            at = se2.interpolate(before, true, (next_capture - (t - dt)) / dt)
            seen = se2.compose(WORLD_FROM_ODOM, at)
            noisy = (seen[0] + rng.normal(0, 5e-4), seen[1] + rng.normal(0, 5e-4),
                     seen[2] + rng.normal(0, 2e-3))
            if outlier_at is not None and abs(next_capture - outlier_at) < 1e-9:
                noisy = (noisy[0] + 0.5, noisy[1], noisy[2])
            if dropout is None or not dropout[0] <= next_capture < dropout[1]:
                pending.append((next_capture + latency_s, next_capture, noisy))
            next_capture = round(next_capture + 1.0 / 120.0, 12)
        fusion.add_odometry(t, odom)
        while pending and pending[0][0] <= t + 1e-12:
            _, stamp, z = pending.pop(0)
            fusion.add_sample(stamp, z)
        out.append((t, true, odom, fusion.fused_in_odom()))
    return fusion, out


def position_rms(out, t_from):
    errs = [math.hypot(f[0] - tr[0], f[1] - tr[1]) for t, tr, _, f in out
            if t >= t_from and f is not None]
    return float(np.sqrt(np.mean(np.square(errs))))


def test_fusion_removes_the_odometry_drift():
    fusion, out = run()
    odo = [math.hypot(o[0] - tr[0], o[1] - tr[1]) for t, tr, o, _ in out if t >= 5.0]
    fused = position_rms(out, 5.0)
    assert fusion.aligned and fusion.counts[SampleVerdict.ACCEPTED] > 1300
    assert float(np.sqrt(np.mean(np.square(odo)))) > 0.01  # a centimetre and more of drift
    assert fused < 1e-3, fused


def test_latency_is_compensated_and_not_compensating_costs():
    fast = position_rms(run(latency_s=0.0)[1], 5.0)
    late = position_rms(run()[1], 5.0)
    naive = position_rms(run(latency_s=0.02, config=FusionConfig(compensate_latency=False))[1],
                         5.0)
    assert late < 1.2 * fast + 1e-4, (late, fast)
    assert naive > 2.0 * late, (naive, late)


def steps_beyond_odometry(out):
    """Largest per-tick move of the fused pose beyond the odometry's own increment [m]."""
    worst = 0.0
    for (_, _, o0, f0), (_, _, o1, f1) in zip(out, out[1:]):
        if f0 is None or f1 is None:
            continue
        carried = se2.compose(f0, se2.between(o0, o1))
        worst = max(worst, math.hypot(f1[0] - carried[0], f1[1] - carried[1]))
    return worst


def test_an_outlier_is_refused_and_moves_nothing():
    fusion, out = run(outlier_at=round(600 / 120.0, 12))
    clean_fusion, clean = run()
    assert fusion.counts[SampleVerdict.OUTLIER] == 1
    assert clean_fusion.counts[SampleVerdict.OUTLIER] == 0
    # Everything after the outlier matches the run without it, but for the one sample.
    assert abs(position_rms(out, 5.5) - position_rms(clean, 5.5)) < 5e-5


def test_a_dropout_falls_back_to_odometry_and_rejoins_without_a_step():
    fusion, out = run(dropout=(5.0, 7.0))
    _, clean = run()
    cfg = FusionConfig()
    assert steps_beyond_odometry(out) <= cfg.max_step_m + 1e-9
    # Within 1 s of the feed's return the error is back within 1 mm of the clean run's.
    for (t, tr, _, f), (_, _, _, fc) in zip(out, clean):
        if t >= 8.0:
            e = math.hypot(f[0] - tr[0], f[1] - tr[1])
            ec = math.hypot(fc[0] - tr[0], fc[1] - tr[1])
            assert e < ec + 1e-3, t


def test_stale_and_future_samples_are_refused():
    fusion = PoseFusion(FusionConfig(), WorldAlignment(count=1))
    for k in range(300):
        fusion.add_odometry(k * 0.01, (0.001 * k, 0.0, 0.0))
    last_t = 2.99
    assert fusion.add_sample(last_t - 0.5, (0.3, 0.0, 0.0)) is SampleVerdict.ALIGNING
    # The odometry rolled 10 mm in those 0.1 s: the sample sees the same.
    assert fusion.add_sample(last_t - 0.4, (0.3101, 0.0, 0.0)) is SampleVerdict.ACCEPTED
    assert fusion.add_sample(last_t - 0.45, (0.3, 0.0, 0.0)) is SampleVerdict.STALE  # reordered
    assert fusion.add_sample(last_t + 0.5, (0.0, 0.0, 0.0)) is SampleVerdict.FUTURE
    assert fusion.add_sample(last_t - 2.5, (0.0, 0.0, 0.0)) is SampleVerdict.STALE
    assert fusion.add_sample(last_t, (math.inf, 0.0, 0.0)) is SampleVerdict.NON_FINITE


def test_the_emulated_capture_through_the_source_finds_the_alignment_and_refuses_junk():
    # The emulator publishes the marker 0.1 m ahead of the base, 0.3 m up, in a world
    # offset from odom; the source takes it back to base_link in map.
    from omni_polar_control.core.fusion.source import MocapSource
    from omni_polar_control.sim.mocap import MocapEmulator, MocapOptions

    opts = MocapOptions(marker_offset=(0.1, 0.0, 0.0), latency_s=0.02, position_noise_m=0.0,
                        heading_noise_rad=0.0, outlier_times=(0.8,))
    emu = MocapEmulator(opts)
    fusion = PoseFusion(FusionConfig(), WorldAlignment(count=20))
    src = MocapSource(fusion, frame="world", marker_offset=opts.marker_offset)
    for k in range(1, 121):  # 1.2 s at rest at (0.2, 0.1, 0.3) in odom
        t = k * 0.01
        fusion.add_odometry(t, (0.2, 0.1, 0.3))
        emu.capture(t, (0.2, 0.1, 0.3))
        for stamp, pos, quat in emu.due(t):
            src.add(stamp, "world", pos, quat)
    assert emu.outliers == 1 and src.counts[SampleVerdict.OUTLIER] == 1
    assert close(fusion.alignment.transform, opts.world_from_odom, 1e-9)
    assert close(fusion.fused_in_odom(), (0.2, 0.1, 0.3), 1e-9)
    assert src.add(1.19, "map", (0, 0, 0.3), (0, 0, 0, 1)) is SampleVerdict.WRONG_FRAME
    tilted = (math.sin(0.2), 0.0, 0.0, math.cos(0.2))  # 0.4 rad of roll
    assert src.add(1.19, "world", (0.5, 0.0, 0.3), tilted) is SampleVerdict.TILTED
    assert src.add(1.19, "world", (0.5, 0.0, 0.9), (0, 0, 0, 1)) is SampleVerdict.OFF_FLOOR


def test_a_given_alignment_starts_the_filter_at_the_first_odometry():
    fusion = PoseFusion(FusionConfig(), WorldAlignment(given=WORLD_FROM_ODOM))
    odom = (0.2, 0.1, 0.3)
    fusion.add_odometry(0.01, odom)
    assert fusion.aligned and close(fusion.fused(), se2.compose(WORLD_FROM_ODOM, odom), 1e-12)
    # The world 4 mm off the given transform: the samples are taken, not gated, and the
    # fused pose goes there (in steps of at most max_step_m).
    seen = se2.compose((WORLD_FROM_ODOM[0] + 0.004, WORLD_FROM_ODOM[1], WORLD_FROM_ODOM[2]),
                       odom)
    verdicts = set()
    for k in range(2, 200):
        fusion.add_odometry(k * 0.01, odom)
        verdicts.add(fusion.add_sample(k * 0.01 - 0.005, seen))
    assert verdicts == {SampleVerdict.ACCEPTED}
    assert math.hypot(fusion.fused()[0] - seen[0], fusion.fused()[1] - seen[1]) < 2e-4


def test_a_jump_of_the_odometry_keeps_the_map_estimate_and_the_feed_accepted():
    fusion = PoseFusion(FusionConfig(), WorldAlignment(count=5))
    odom = (0.2, 0.1, 0.3)
    seen = se2.compose(WORLD_FROM_ODOM, odom)
    for k in range(1, 60):
        fusion.add_odometry(k * 0.01, odom)
        fusion.add_sample(k * 0.01 - 0.005, seen)
    before = fusion.fused()
    fusion.rebase((1.0, -2.0, 1.5))  # set_pose: odom says something else now
    assert close(fusion.fused(), before, 1e-12)
    assert fusion.add_sample(0.585, seen) is SampleVerdict.STALE  # of the old odometry
    out = set()
    for k in range(60, 120):
        fusion.add_odometry(k * 0.01, (1.0, -2.0, 1.5))
        out.add(fusion.add_sample(k * 0.01 - 0.005, seen))
    assert out == {SampleVerdict.ACCEPTED} and close(fusion.fused(), seen, 1e-4)

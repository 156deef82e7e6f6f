"""`PoseFusion`: wheel odometry and late, noisy external poses on SE(2).

The estimate is the pose of ``base_link`` in ``map`` (the motion-capture
``world``). Its process model is the odometry itself: between two instants
the robot moved by the odometry's relative pose ``u = odom_a^-1 ⊕ odom_b``,
so ``p_b = p_a ⊕ u`` with the Jacobians of `se2.jacobians`. Its noise grows
with what the wheels did in between: position variance ``s_m^2`` per metre
rolled and ``s_t^2`` per second (standing still), heading variance
``s_r^2`` per radian turned plus ``s_rm^2`` per metre: a random walk, as
roller slip is.

Latency. A sample is stamped with its capture instant and arrives 5-30 ms
later. The filter keeps the odometry's recent poses (``history_s``) and its
state at the last applied sample (the *anchor*). A new sample is applied at
its own stamp: the anchor is carried to that instant by the odometry
(interpolated between its samples), updated, and becomes the new anchor.
Carrying it on to now is the same composition, so the "replay" of the
increments since the stamp costs nothing: between samples the ``map ->
odom`` correction ``p_a ⊕ odom_a^-1`` is constant. A sample older than the
anchor (reordered) or than the history is refused as stale.

Gate. The innovation ``nu`` (heading wrapped) with ``S = P + R`` is refused
when ``nu^T S^-1 nu`` exceeds ``gate_chi2`` (16.27: 3 degrees of freedom at
99.9 %); it then moves nothing and is counted.

Dropouts need nothing special: without samples the anchor stays, the
odometry carries the pose and the covariance grows with the path.

Continuity. The correction the filter wants can step at an update (after a
dropout, by the drift accumulated meanwhile). The published correction
follows it so that the fused base pose moves by at most ``max_step_m`` and
``max_step_rad`` per odometry sample beyond the odometry's own increment:
what the controller sees never jumps.
"""

import collections
import dataclasses
import math

import numpy as np

from omni_polar_control.core.errors import require_range
from omni_polar_control.core.fusion import se2
from omni_polar_control.core.fusion.mocap import SampleVerdict, WorldAlignment

IDENTITY = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class FusionConfig:
    """Settings of `PoseFusion` (units in each name; all finite, >= 0 unless said).

    Attributes
    ----------
    position_sigma_m, heading_sigma_rad : float
        Sample noise (1 sigma) when the sample carries no covariance (> 0).
    drift_m_per_sqrt_m, drift_m_per_sqrt_s : float
        Odometry position drift, 1 sigma after 1 m rolled / 1 s elapsed.
    drift_rad_per_sqrt_rad, drift_rad_per_sqrt_m : float
        Odometry heading drift, 1 sigma after 1 rad turned / 1 m rolled.
    gate_chi2 : float
        Mahalanobis gate on the 3-D innovation (> 0; 1e9 all but switches it off).
    history_s : float
        Odometry kept for late samples [s] (> 0).
    future_tolerance_s : float
        A sample stamped up to this much after the newest odometry is applied
        there; later ones are refused [s].
    max_step_m, max_step_rad : float
        Largest move of the published correction per odometry sample (> 0).
    compensate_latency : bool
        Apply each sample at its stamp (True), or as if it were captured at
        the newest odometry sample (False: what a filter without a history
        does; kept to measure what the compensation is worth).
    given_sigma_m, given_sigma_rad : float
        1-sigma uncertainty of a given alignment, the filter's start (> 0).
    """

    position_sigma_m: float = 0.0005
    heading_sigma_rad: float = 0.002
    drift_m_per_sqrt_m: float = 0.01
    drift_m_per_sqrt_s: float = 0.0002
    drift_rad_per_sqrt_rad: float = 0.01
    drift_rad_per_sqrt_m: float = 0.005
    gate_chi2: float = 16.27
    history_s: float = 1.0
    future_tolerance_s: float = 0.02
    max_step_m: float = 0.0005
    max_step_rad: float = 0.001
    compensate_latency: bool = True
    given_sigma_m: float = 0.01
    given_sigma_rad: float = 0.01

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if f.name == "compensate_latency":
                continue
            positive = f.name in {"position_sigma_m", "heading_sigma_rad", "gate_chi2",
                                  "history_s", "max_step_m", "max_step_rad", "given_sigma_m",
                                  "given_sigma_rad"}
            require_range(f.name, getattr(self, f.name), 0.0, low_open=positive)


class PoseFusion:
    """Fuse odometry poses (in ``odom``) with external base poses (in ``map``).

    Call `add_odometry` with every odometry sample and `add_sample` with every
    external one; read `correction` (``map -> odom``), `fused` (``base_link``
    in ``map``) and `fused_in_odom`.

    Parameters
    ----------
    config : FusionConfig
    alignment : WorldAlignment
        Gives ``map -> odom`` at the start (given, or from the first samples).
    """

    def __init__(self, config=None, alignment=None):
        self.config = config or FusionConfig()
        self.alignment = alignment or WorldAlignment()
        self.counts = collections.Counter()
        self.last_innovation = None
        self.last_distance2 = math.nan
        self._history = collections.deque()  # (t, pose, metres rolled, radians turned)
        # (t, odom pose, map pose, covariance 3x3, metres rolled, radians turned)
        self._anchor = None
        self._published = None

    # -- odometry ---------------------------------------------------------
    def add_odometry(self, t, pose):
        """Add the odometry's pose ``(x, y, theta)`` in ``odom`` at time ``t`` [s].

        Times must not go back; a sample at the same time replaces nothing and
        is ignored.
        """
        pose = (float(pose[0]), float(pose[1]), float(pose[2]))
        if self._history:
            t0, p0, m0, r0 = self._history[-1]
            if t <= t0:
                return
            u = se2.between(p0, pose)
            m0, r0 = m0 + math.hypot(u[0], u[1]), r0 + abs(u[2])
        else:
            m0 = r0 = 0.0
        self._history.append((float(t), pose, m0, r0))
        keep_from = float(t) - self.config.history_s
        while len(self._history) > 2 and self._history[1][0] <= keep_from:
            self._history.popleft()
        if self._anchor is None and self.alignment.done:  # given: the start is the first pose
            cfg = self.config
            cov = np.diag([cfg.given_sigma_m ** 2, cfg.given_sigma_m ** 2,
                           cfg.given_sigma_rad ** 2])
            self._anchor = (float(t), pose, se2.compose(self.alignment.transform, pose), cov,
                            m0, r0)
            self._published = self.alignment.transform
        self._slew()

    def rebase(self, pose):
        """Take a jump of the odometry to ``pose`` at its newest instant (set from outside).

        The estimate in ``map`` and the published fused pose stay where they
        were; ``map -> odom`` takes the jump. The odometry kept before is
        dropped, so a late sample of the old odometry is refused as stale.

        Parameters
        ----------
        pose : sequence of 3 float
            The odometry's new ``(x, y, theta)`` in ``odom`` [m, m, rad].
        """
        if not self._history:
            return
        pose = tuple(float(v) for v in pose)
        t, old, m, r = self._history[-1]
        self._history.clear()
        self._history.append((t, pose, m, r))
        if self._anchor is not None:
            p_map, cov = self._carry(t, old, (old, m, r))
            self._anchor = (t, pose, p_map, cov, m, r)
            self._published = se2.compose(se2.compose(self._published, old), se2.inverse(pose))

    def _odometry_at(self, t):
        """Return ``(pose, metres, radians)`` of the odometry at ``t``, or None outside."""
        h = self._history
        if not h or t < h[0][0] or t > h[-1][0]:
            return None
        lo, hi = 0, len(h) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if h[mid][0] <= t:
                lo = mid
            else:
                hi = mid
        (ta, pa, ma, ra), (tb, pb, mb, rb) = h[lo], h[hi]
        w = 0.0 if tb == ta else (t - ta) / (tb - ta)
        return se2.interpolate(pa, pb, w), ma + w * (mb - ma), ra + w * (rb - ra)

    # -- samples ----------------------------------------------------------
    def add_sample(self, t, base_in_map, covariance=None):
        """Apply an external pose of ``base_link`` in ``map`` captured at ``t``.

        Parameters
        ----------
        t : float
            Capture instant [s], on the odometry's clock.
        base_in_map : tuple of 3 float
            ``(x, y, theta)`` [m, m, rad].
        covariance : array_like, shape (3, 3), or None
            The sample's covariance; None uses the configured sigmas.

        Returns
        -------
        SampleVerdict
        """
        verdict = self._apply(float(t), tuple(float(v) for v in base_in_map), covariance)
        self.counts[verdict] += 1
        return verdict

    def _apply(self, t, z, covariance):
        if not (math.isfinite(t) and all(map(math.isfinite, z))):
            return SampleVerdict.NON_FINITE
        if not self._history:
            return SampleVerdict.STALE
        newest = self._history[-1][0]
        if t > newest + self.config.future_tolerance_s:
            return SampleVerdict.FUTURE
        if not self.config.compensate_latency:
            t = max(t, newest)
        at = self._odometry_at(min(t, newest))
        if at is None:
            return SampleVerdict.STALE
        odom_m = at[0]
        if not self.alignment.done:
            if self.alignment.add(z, odom_m):
                r = self._sample_covariance(covariance) / self.alignment.count
                self._anchor = (t, odom_m, se2.compose(self.alignment.transform, odom_m), r,
                                at[1], at[2])
                self._published = self.alignment.transform
            return SampleVerdict.ALIGNING
        if t < self._anchor[0]:
            return SampleVerdict.STALE
        prior, p_cov = self._carry(t, odom_m, at)
        r = self._sample_covariance(covariance)
        nu = np.array([z[0] - prior[0], z[1] - prior[1], se2.wrap(z[2] - prior[2])])
        s = p_cov + r
        d2 = float(nu @ np.linalg.solve(s, nu))
        self.last_distance2 = d2
        if not d2 <= self.config.gate_chi2:
            return SampleVerdict.OUTLIER
        self.last_innovation = (t, tuple(float(v) for v in nu))
        k = np.linalg.solve(s.T, p_cov.T).T  # P S^-1 (S symmetric)
        dx = k @ nu
        post = (prior[0] + dx[0], prior[1] + dx[1], se2.wrap(prior[2] + dx[2]))
        ik = np.eye(3) - k
        cov = ik @ p_cov @ ik.T + k @ r @ k.T  # Joseph form: stays symmetric, positive
        self._anchor = (t, odom_m, post, cov, at[1], at[2])
        return SampleVerdict.ACCEPTED

    def _sample_covariance(self, covariance):
        if covariance is not None:
            c = np.asarray(covariance, dtype=float).reshape(3, 3)
            if np.all(np.isfinite(c)) and np.all(np.linalg.eigvalsh(0.5 * (c + c.T)) > 0.0):
                return 0.5 * (c + c.T)
        cfg = self.config
        return np.diag([cfg.position_sigma_m ** 2, cfg.position_sigma_m ** 2,
                        cfg.heading_sigma_rad ** 2])

    def _carry(self, t, odom_t, at):
        """Return the anchor carried by the odometry to ``t``: pose and covariance."""
        ta, odom_a, p_a, cov_a, m_a, r_a = self._anchor
        u = se2.between(odom_a, odom_t)
        f, g = (np.array(m) for m in se2.jacobians(p_a, u))
        metres, radians = max(0.0, at[1] - m_a), max(0.0, at[2] - r_a)
        cfg = self.config
        pos = cfg.drift_m_per_sqrt_m ** 2 * metres + cfg.drift_m_per_sqrt_s ** 2 * (t - ta)
        head = cfg.drift_rad_per_sqrt_rad ** 2 * radians + cfg.drift_rad_per_sqrt_m ** 2 * metres
        q = np.diag([pos, pos, head])
        return se2.compose(p_a, u), f @ cov_a @ f.T + g @ q @ g.T

    # -- outputs ----------------------------------------------------------
    @property
    def aligned(self):
        """True once ``map -> odom`` is known and fusing has begun."""
        return self._anchor is not None

    def target_correction(self):
        """Return the ``map -> odom`` the filter holds now (it steps at updates)."""
        if self._anchor is None:
            return None
        odom_a, p_a = self._anchor[1], self._anchor[2]
        return se2.compose(p_a, se2.inverse(odom_a))

    def correction(self):
        """Return the published ``map -> odom`` (moves by bounded steps), or None."""
        return self._published

    def _slew(self):
        target = self.target_correction()
        if target is None or self._published is None:
            return
        odom_now = self._history[-1][1]
        now = se2.compose(self._published, odom_now)
        e = se2.between(now, se2.compose(target, odom_now))
        d = math.hypot(e[0], e[1])
        scale = min(1.0, self.config.max_step_m / d) if d > 0.0 else 1.0
        step = (e[0] * scale, e[1] * scale,
                max(-self.config.max_step_rad, min(self.config.max_step_rad, e[2])))
        self._published = se2.compose(se2.compose(now, step), se2.inverse(odom_now))

    def fused(self):
        """Return ``base_link`` in ``map`` as published (None before the alignment)."""
        if self._published is None or not self._history:
            return None
        return se2.compose(self._published, self._history[-1][1])

    def fused_in_odom(self):
        """Return the fused pose in ``odom``'s coordinates, as the controller uses them.

        The alignment maps ``odom`` into ``map`` once; the fused pose brought
        back through it equals the odometry at the start and departs from it
        only by the corrections: the law keeps its references in ``odom``.
        """
        fused = self.fused()
        if fused is None:
            return None
        return se2.compose(se2.inverse(self.alignment.transform), fused)

    def covariance(self):
        """Return the covariance of the filter's pose now, shape (3, 3), or None."""
        if self._anchor is None or not self._history:
            return None
        t, pose, _, _ = self._history[-1]
        return self._carry(t, pose, self._odometry_at(t))[1]

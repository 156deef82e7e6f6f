"""The named scenarios of docs/theory.md, so every part of the project means the same by them.

Paper simulations ("The paper's scenarios", Section 5): 1 kHz, no voltage
limit on the plant, ``f = 0.3`` on every wheel, ``α = β = 0.4``, start
``[1 m, 0, 0]``. Robot experiments (Section 6): start ``[0.01 m, 0, 0]``,
24 V, 100 Hz. "Added here" rows (payload, limaçon ×10): as tabled there.

Durations and settle times that the paper does not fix are chosen here
(one lap or the paper's 80 s, settle a quarter of that or so) and listed in
``Scenario.notes``.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.reference.curves import curve_from_text, ellipse, limacon, rose
from omni_polar_control.core.reference.references import (
    PathFollowingReference,
    ThetaMode,
    TrackingReference,
)
from omni_polar_control.core.types import ReferenceKind
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.motor import MotorParams, ParamSchedule

#: Disturbance of every paper run [rad/s²] per wheel.
PAPER_F = 0.3
#: Plant voltage limit of the robot [V].
ROBOT_VOLTAGE = 24.0
#: The paper's true drive parameters.
PAPER_PLANT = MotorParams(0.4, 0.4)
#: The payload's true drive parameters (controllers keep their nominal 0.4, 0.4).
PAYLOAD_PLANT = MotorParams(0.25, 0.3)


@dataclass(frozen=True)
class Scenario:
    """A named simulation set-up.

    Attributes
    ----------
    name : str
    kind : ReferenceKind
        Tracking or path following.
    make_reference : callable
        ``make_reference()`` returns a fresh reference (path following is
        stateful, so each run needs its own).
    curve : Curve
        The curve ``r = f(φ)`` (for path-error metrics and figures).
    initial_pose : numpy.ndarray, shape (3,)
        ``[r, φ, θ]`` [m, rad, rad] of the robot at t = 0 (wheels at rest).
    plant : MotorParams
        True α, β of the drives.
    schedule : ParamSchedule or None
        Time-varying true α, β (overrides ``plant`` where given).
    disturbance : float
        ``f`` [rad/s²] on each wheel (Eq. 11).
    rate_hz : float
        Control rate [Hz].
    duration_s : float
        Run length [s].
    settle_time_s : float
        Errors are measured from this time on [s].
    voltage_limit : float or None
        Plant-side clamp of ``|U_i|`` [V]; None = unlimited (the paper's sims).
    description, notes : str
    plant_kind : PlantKind or None
        The plant model this scenario runs on; None (every named scenario) =
        the simulator's ``SimOptions.plant_kind``. (``plant`` above is the
        drives' true alpha, beta, whatever the model.)
    """

    name: str
    kind: ReferenceKind
    make_reference: object = field(repr=False)
    curve: object = field(repr=False)
    initial_pose: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    plant: MotorParams = PAPER_PLANT
    schedule: ParamSchedule | None = None
    disturbance: float = PAPER_F
    rate_hz: float = 1000.0
    duration_s: float = 80.0
    settle_time_s: float = 20.0
    voltage_limit: float | None = None
    description: str = ""
    notes: str = ""
    plant_kind: PlantKind | None = None

    def params_at(self, t):
        """Return the true ``(alpha, beta)`` at time ``t`` [s]."""
        if self.schedule is not None:
            return self.schedule.at(t)
        return self.plant.alpha, self.plant.beta

    def with_changes(self, **changes):
        """Return a copy with some fields replaced (e.g. a shorter ``duration_s``)."""
        from dataclasses import replace

        out = replace(self, **changes)
        require_range("duration_s", out.duration_s, 0.0, low_open=True)
        require_range("rate_hz", out.rate_hz, 0.0, low_open=True)
        require_range("settle_time_s", out.settle_time_s, 0.0)
        if out.plant_kind is not None and not isinstance(out.plant_kind, PlantKind):
            raise ParameterError("plant_kind", out.plant_kind, "must be a PlantKind or None")
        return out


def _tracking(curve, omega, **kw):
    return lambda: TrackingReference(curve, phi0=0.0, omega=omega, **kw)


def _path(curve, phi_dot, **kw):
    return lambda: PathFollowingReference(curve, phi_dot=phi_dot, **kw)


def _build():
    rose13 = rose(5.0, 6.0, 1.0 / 3.0)
    rose4 = rose(5.0, 8.0, 4.0)
    lim_paper = limacon(15.0, 10.0)
    lim_robot = limacon(0.20, 0.15)
    ell = ellipse(0.20, 0.30)
    start_paper = np.array([1.0, 0.0, 0.0])
    start_robot = np.array([0.01, 0.0, 0.0])
    T = ReferenceKind.TRACKING  # noqa: N806 - short names keep the table readable
    P = ReferenceKind.PATH_FOLLOWING  # noqa: N806
    jump = ParamSchedule(PAPER_PLANT, [(30.0, 35.0, MotorParams(0.41, 0.41))])
    out = [
        Scenario("rose-1/3", T, _tracking(rose13, 0.05), rose13, start_paper,
                 duration_s=80.0, settle_time_s=20.0,
                 description="r_d = 5 cos(phi_d/3) + 6 m, phi_d' = 0.05 rad/s (Fig. 2a)",
                 notes="80 s as the jump run; settle 20 s"),
        Scenario("rose-4", T, _tracking(rose4, 0.02), rose4, start_paper,
                 duration_s=80.0, settle_time_s=20.0,
                 description="r_d = 5 cos(4 phi_d) + 8 m, phi_d' = 0.02 rad/s (Fig. 2b)",
                 notes="80 s (two petals); settle 20 s"),
        Scenario("rose-1/3-jump", T, _tracking(rose13, 0.05), rose13, start_paper,
                 schedule=jump, duration_s=80.0, settle_time_s=20.0,
                 description="rose-1/3 with true alpha = beta = 0.41 for 30 <= t < 35 s (Fig. 4)",
                 notes="settle 20 s, so the 30-35 s jump is inside the window"),
        Scenario("limacon", P, _path(lim_paper, 0.3), lim_paper, start_paper,
                 duration_s=30.0, settle_time_s=10.0,
                 description="r_d = 15 + 10 cos phi_d m, phi_d' = 0.3 rad/s (Fig. 5); "
                             "v_d up to 7.5 m/s, beyond 24 V",
                 notes="30 s (one lap is 21 s); settle 10 s"),
        Scenario("limacon-24v", P, _path(lim_paper, 0.3), lim_paper, start_paper,
                 rate_hz=100.0, duration_s=120.0, settle_time_s=60.0,
                 voltage_limit=ROBOT_VOLTAGE,
                 description="the paper's limacon (Fig. 5) on the robot's drives: 100 Hz, 24 V; "
                             "the practical preset slows the path to what 24 V allows",
                 notes="120 s (about one lap at the reduced speed); settle 60 s"),
        Scenario("ellipse-robot", T, _tracking(ell, 0.2), ell, start_robot,
                 rate_hz=100.0, duration_s=40.0, settle_time_s=10.0,
                 voltage_limit=ROBOT_VOLTAGE,
                 description="ellipse r1 = 0.20 m, r2 = 0.30 m, phi_d = 0.2 t (Fig. 8)",
                 notes="robot: 100 Hz, 24 V; 40 s (one lap is 31 s); settle 10 s"),
        Scenario("limacon-robot", P, _path(lim_robot, 0.1), lim_robot, start_robot,
                 rate_hz=100.0, duration_s=70.0, settle_time_s=10.0,
                 voltage_limit=ROBOT_VOLTAGE,
                 description="r_d = 0.20 + 0.15 cos phi_d m, phi_d' = 0.1 rad/s (Fig. 9)",
                 notes="robot: 100 Hz, 24 V; 70 s (one lap is 63 s); settle 10 s"),
        Scenario("payload", T, _tracking(rose13, 0.05), rose13,
                 np.array([11.0, 0.0, math.pi / 2]), plant=PAYLOAD_PLANT,
                 rate_hz=100.0, duration_s=100.0, settle_time_s=20.0,
                 voltage_limit=ROBOT_VOLTAGE,
                 description="rose-1/3 from on the reference; true alpha = 0.25, beta = 0.3",
                 notes="added by this project (docs/theory.md)"),
        Scenario("limacon-x10", P, _path(lim_robot, 1.0), lim_robot,
                 np.array([0.35, 0.0, math.pi / 2]), rate_hz=100.0, duration_s=30.0,
                 settle_time_s=10.0, voltage_limit=ROBOT_VOLTAGE,
                 description="robot limacon at phi_d' = 1 rad/s (up to 0.35 m/s), on the path",
                 notes="added by this project (docs/theory.md); path error over 10-30 s"),
        Scenario("limacon-x10-payload", P, _path(lim_robot, 1.0), lim_robot,
                 np.array([0.35, 0.0, math.pi / 2]), plant=PAYLOAD_PLANT, rate_hz=100.0,
                 duration_s=30.0, settle_time_s=10.0, voltage_limit=ROBOT_VOLTAGE,
                 description="limacon-x10 with true alpha = 0.25, beta = 0.3",
                 notes="added by this project (docs/theory.md)"),
    ]
    return {s.name: s for s in out}


#: The named scenarios, by name.
SCENARIOS = _build()


def get_scenario(name):
    """Return the scenario ``name``, or raise `ParameterError` listing the names."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ParameterError(
            "scenario", name, f"is not one of {', '.join(SCENARIOS)}"
        ) from None


def scenario_from_curve(text, *, kind=ReferenceKind.TRACKING, omega=None, v_d=None,
                        theta_mode=ThetaMode.FIXED, theta_d=math.pi / 2, initial_pose=None,
                        rate_hz=100.0, duration_s=None, settle_time_s=None,
                        voltage_limit=ROBOT_VOLTAGE, plant=PAPER_PLANT, disturbance=PAPER_F,
                        name=None):
    """Build a scenario from a user curve ``r = f(φ)``.

    Parameters
    ----------
    text : str
        The curve (see `expression.parse_curve`).
    kind : ReferenceKind
        ``TRACKING`` (``φ_d = ω t``) or ``PATH_FOLLOWING``.
    omega : float or None
        ``φ̇_d`` [rad/s] (tracking, or constant-rate path following); default 0.1.
    v_d : float or None
        Constant path speed [m/s] (path following only; replaces ``omega``).
    theta_mode, theta_d
        Heading (see `references.ThetaMode`).
    initial_pose : array_like, shape (3,), or None
        Default: on the curve at φ = 0 with the reference's heading.
    rate_hz, duration_s, settle_time_s, voltage_limit, plant, disturbance
        As for `Scenario`; the duration defaults to one lap (``2π/ω``, at most
        120 s) and the settle time to a quarter of it.
    name : str or None
        Default: the curve text.

    Raises
    ------
    ExpressionError
        For a bad curve.
    ParameterError
        For a bad number, or a curve with ``f(0) <= 0``.
    """
    curve = curve_from_text(text)
    if not isinstance(kind, ReferenceKind) or kind is ReferenceKind.REGULATION:
        raise ParameterError("kind", kind, "must be TRACKING or PATH_FOLLOWING")
    if v_d is not None and kind is not ReferenceKind.PATH_FOLLOWING:
        raise ParameterError("v_d", v_d, "is for path following only")
    r0 = curve.f(0.0)
    if not r0 > 0.0:
        raise ParameterError("curve", text, f"must have f(0) > 0 (f(0) = {r0:g})")
    rate = 0.1 if omega is None else require_range("omega", omega, 0.0, low_open=True)
    if kind is ReferenceKind.TRACKING:
        def make():
            return TrackingReference(curve, 0.0, rate, theta_mode, theta_d)
    elif v_d is not None:
        require_range("v_d", v_d, 0.0, low_open=True)

        def make():
            return PathFollowingReference(curve, v_d=v_d, theta_mode=theta_mode,
                                          theta_d=theta_d)
    else:
        def make():
            return PathFollowingReference(curve, phi_dot=rate, theta_mode=theta_mode,
                                          theta_d=theta_d)
    if duration_s is None:
        duration_s = min(120.0, 2.0 * math.pi / rate) if v_d is None else 60.0
    if settle_time_s is None:
        settle_time_s = 0.25 * duration_s
    if initial_pose is None:
        initial_pose = make().sample(0.0).z_d
    pose = np.asarray(initial_pose, dtype=float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)) or pose[0] < 0:
        raise ParameterError("initial_pose", initial_pose, "must be [r >= 0, phi, theta]")
    return Scenario(name or text, kind, make, curve, pose, plant=plant,
                    disturbance=disturbance, rate_hz=rate_hz, duration_s=duration_s,
                    settle_time_s=settle_time_s, voltage_limit=voltage_limit,
                    description=f"user curve {text}").with_changes()
